#pragma once
// Streaming frame sources: video files (OpenCV/FFmpeg), image sequences and HDF5
// frame stacks behind one interface. Frames are produced one at a time, so memory
// does not grow with movie length.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "shakelab/vision/frame.hpp"
#include "shakelab/vision/parse.hpp"

namespace shakelab::vision {

// What a source says about itself, before range and ROI are applied.
struct MovieInfo {
  std::string path;
  std::string kind;         // "video", "image-sequence", "hdf5" or "simulation"
  std::string codec;        // FourCC for videos, file format otherwise
  std::int64_t frame_count = 0;  // frames in the file (as stored / counted)
  int width = 0;
  int height = 0;
  int bit_depth = 8;
  double stored_fps = 0.0;  // rate stored in the file (often a playback rate); 0 if none
  double drive_hz = 0.0;    // shaking frequency recorded in the file (simulations); 0 if unknown
  std::string warning;      // for the user, e.g. a numbering gap that ended an image sequence; empty if none
};

// Which part of a colour frame becomes the grey frame: ITU-R BT.601 luma (OpenCV's
// grey conversion, the default) or one colour channel (yellow rods on a dark
// background stand out in red or green far more than in luma). Grey input ignores it.
enum class Channel { kLuma, kRed, kGreen, kBlue };
// "luma", "r", "g", "b"; throws Error naming `option`.
Channel parse_channel(const std::string& text, const std::string& option);

struct SourceOptions {
  Channel channel = Channel::kLuma;  // colour input: luma or one channel
  FrameRange range;               // which frames to deliver
  std::optional<Rect> roi;        // crop, in pixels of the full frame
  double fps = 0.0;               // recording rate; 0 = use the stored rate
  bool allow_truncated = false;   // a video that ends early: warn instead of failing
  // Validate against a source's geometry; throws naming the option.
  void validate(const MovieInfo& info) const;
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // Information about the file (full frame size, stored rate).
  virtual const MovieInfo& info() const = 0;
  // Next frame of the selected range into `out` (ROI applied); false at the end.
  // Throws shakelab::Error on a read failure.
  virtual bool next(Frame& out) = 0;
  // Frames the range selects (known before reading; the range is clipped to the file).
  virtual std::int64_t selected_count() const = 0;
  // Frames that should have been read but could not (truncated files).
  virtual std::int64_t frames_lost() const { return 0; }
  // Recording frame rate actually used for time stamps (option, else stored, else 0).
  virtual double fps() const = 0;
  // Width/height of delivered frames (after ROI).
  virtual int width() const = 0;
  virtual int height() const = 0;
};

// Open a video file, an image sequence (directory or printf pattern such as
// frames/img_%05d.tif) or an HDF5 stack ("file.h5" or "file.h5:/dataset").
// Throws shakelab::Error naming the path when it cannot be read or has no frames.
std::unique_ptr<FrameSource> open_movie(const std::string& path,
                                        const SourceOptions& options = {});

// Information only (cheap; does not decode all frames unless a video lacks a count).
MovieInfo probe_movie(const std::string& path);

// Wrap a source so that frames are decoded on a background thread, `depth` frames
// ahead. The analysis then overlaps with decoding on a second core; memory stays
// bounded by `depth` frames.
std::unique_ptr<FrameSource> prefetch(std::unique_ptr<FrameSource> source, int depth = 8);

// True if the path names an HDF5 file (by signature, not extension).
bool is_hdf5_file(const std::string& path);
// An HDF5 input "file.h5:/dataset" split into its file and dataset ("/dataset"); a
// path with no ":/" (or that exists as named) is all file, with an empty dataset.
void split_hdf5_path(const std::string& path, std::string& file, std::string& dataset);

}  // namespace shakelab::vision
