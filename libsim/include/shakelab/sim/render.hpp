#pragma once
// Synthetic camera frames from a simulation: what the high-speed camera would see
// of the simulated cell, so that the same analysis (binarize, profile, PIV, ...)
// runs on simulation and experiment alike.
//
// Model (no more than the analysis needs): an orthographic camera looks at the
// front face of the cell (the x-z plane) along +y. Spheres are disks of the particle
// diameter, drawn far to near (largest y first, so the nearest sphere is on top):
// steel dark, glass light. The side walls, the base and the lid are opaque bars drawn
// where the box is at that instant (the base at z = box_z_m). Optional: a soft disk
// edge (linear ramp over edge_px), a linear lighting gradient, and seeded Gaussian-
// sensor noise. No perspective, no refraction, no shading of the spheres.
//
// Image coordinates as everywhere in shakelab: column x grows to the right, row y
// grows downward; lab z grows upward, so row = base_row_px - z * px_per_m.
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "shakelab/sim/sim_file.hpp"
#include "shakelab/vision/frame_source.hpp"
#include "shakelab/vision/image.hpp"
#include "shakelab/vision/synthetic.hpp"

namespace shakelab::sim {

struct RenderOptions {
  // Frame width in px. Default 1016: with the 8 px margins, 1000 px across the
  // cell, i.e. 10 px per diameter for the study's 100 d long cell.
  int width_px = 1016;
  // Frame height in px; 0 = from the box height (lid at its highest and base plate at
  // its lowest both in the frame, plus margins).
  int height_px = 0;
  // Scale in px per particle diameter; 0 = (width_px - 2 margin_px) across the cell
  // length L.
  double px_per_diameter = 0;
  // Columns between the frame's left edge and the left wall's inner face (x = 0);
  // also the top margin when the height is computed.
  int margin_px = 8;
  // Row of the base's top surface at rest (z = 0); NaN = as low as leaves the base
  // plate and the bottom margin in the frame at the lowest base position.
  double base_row_px = std::nan("");
  int base_thickness_px = 12;  // base plate, drawn below the base surface
  int wall_px = 3;             // side walls (outside 0 <= x <= L) and lid (above z = H)
  // Grey levels 0..255.
  int background = 90;
  int glass = 220;
  int steel = 35;
  int container = 150;
  double edge_px = 1.0;      // width of the soft disk/plate edge ramp in px (0 = hard)
  double noise_sigma = 2.0;  // sensor noise, standard deviation in grey levels (0 = none)
  // Lighting gradient: relative brightness change from the frame's left to right edge
  // (gradient_x) and bottom to top edge (gradient_z); 0.1 = 10 % brighter. 0 = flat.
  double gradient_x = 0.0;
  double gradient_z = 0.0;
  std::uint64_t seed = 1;  // noise seed; frame f uses a stream derived from (seed, f)
  // Exact binary frames for tests: particles and container 255, background 0, a pixel
  // is set when its centre lies inside (no edge ramp, gradient or noise).
  bool binary = false;
  bool draw_container = true;
  // Throws shakelab::Error naming the option (CLI spelling --render-...) and the rule.
  void validate() const;
};

// Lab (metres) to image (px) for one box and one set of options.
struct Camera {
  int width_px = 0;
  int height_px = 0;
  double px_per_m = 0;
  double diameter_px = 0;
  double x0_px = 0;        // column (continuous, px) of x = 0
  double base_row_px = 0;  // row (continuous, px) of z = 0: the base surface at rest
  double column(double x_m) const { return x0_px + x_m * px_per_m; }
  double row(double z_m) const { return base_row_px - z_m * px_per_m; }
};

// Throws shakelab::Error naming the option if the cell does not fit the frame.
Camera make_camera(const SimHeader& header, const RenderOptions& options);

// Draws frames from positions. Not thread-safe (keeps scratch buffers).
class Renderer {
 public:
  Renderer(const SimHeader& header, std::vector<std::uint8_t> species, const RenderOptions& options);
  const Camera& camera() const { return camera_; }
  const RenderOptions& options() const { return opt_; }
  // One frame: xyz holds N x 3 lab positions (m), box_z_m the base height; `frame`
  // selects the noise stream, so any frame can be redrawn identically.
  void render(const float* xyz, double box_z_m, std::int64_t frame, vision::Image<std::uint8_t>& out);

 private:
  void draw_container(double box_z_m, vision::Image<std::uint8_t>& out) const;
  void finish(std::int64_t frame, vision::Image<std::uint8_t>& out) const;
  SimHeader header_;
  std::vector<std::uint8_t> species_;
  RenderOptions opt_;
  Camera camera_;
  std::vector<std::uint32_t> order_;
  std::vector<vision::Disk> disks_;
  std::vector<float> col_gain_, row_gain_;
  std::vector<float> noise_;  // table of normal samples, sigma = noise_sigma
};

// Frames of a simulation file, rendered one at a time in any order.
class SimRenderer {
 public:
  // Throws shakelab::Error if the file is not a simulation file, has no snapshots,
  // or the options are invalid.
  SimRenderer(const std::string& path, const RenderOptions& options);
  const SimFile& file() const { return file_; }
  const Camera& camera() const { return renderer_.camera(); }
  std::int64_t frame_count() const { return file_.frame_count(); }
  double fps() const { return file_.fps(); }
  void render(std::int64_t frame, vision::Image<std::uint8_t>& out);

 private:
  SimFile file_;
  Renderer renderer_;
  std::vector<float> xyz_;
};

// A vision::FrameSource over a simulation file: every analysis that reads frames
// reads the rendered frames, with no movie written. Frames are 8-bit; the frame rate
// is the snapshot rate (or SourceOptions::fps); time stamps are the snapshots'
// time_s (or index / fps when fps is given). Range and ROI work as for movies.
class RenderedSource : public vision::FrameSource {
 public:
  RenderedSource(const std::string& path, const vision::SourceOptions& source, const RenderOptions& render);
  const vision::MovieInfo& info() const override { return info_; }
  bool next(vision::Frame& out) override;
  std::int64_t selected_count() const override { return selected_; }
  double fps() const override { return fps_; }
  int width() const override { return opt_.roi ? opt_.roi->width : info_.width; }
  int height() const override { return opt_.roi ? opt_.roi->height : info_.height; }
  const SimRenderer& renderer() const { return *renderer_; }

 private:
  std::unique_ptr<SimRenderer> renderer_;
  vision::MovieInfo info_;
  vision::SourceOptions opt_;
  std::int64_t next_ = 0, stop_ = 0, selected_ = 0;
  double fps_ = 0;
  vision::Image<std::uint8_t> image_;
};

}  // namespace shakelab::sim
