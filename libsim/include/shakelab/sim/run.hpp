#pragma once
// A protocol run of a scene: fixed Gamma (or a frequency sweep) for a number of
// periods, with observers at the output clock: time series once per period (at
// drive phase 0) and at a chosen rate, coarse-grained fields 20 times per period,
// snapshots at the camera rate; checkpoints that continue bit-identically.
//
// Observers read free-flight states without touching the simulation, so the
// trajectory does not depend on which outputs are requested.
#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "shakelab/sim/observables.hpp"
#include "shakelab/sim/scene.hpp"
#include "shakelab/sim/simulation.hpp"

namespace shakelab::sim {

// Columns of a time-series row (docs/formats.md gives units).
// energy_ratio is E_s/E_g at the row's instant (drive phase 0 for the per-period
// rows); energy_ratio_cycle (per-period rows only, NaN in sampled rows) is the ratio of
// the cycle means of <m C^2> over the 20 field phases of that period.
inline constexpr std::array<const char*, 21> kSeriesColumns = {
    "time_s", "period", "shake_hz", "gamma", "box_z_m", "delta_x", "delta_z", "energy_ratio",
    "ke_trans_glass_J", "ke_trans_steel_J", "ke_rot_glass_J", "ke_rot_steel_J", "com_z_glass_m",
    "com_z_steel_m", "granular_temperature_m2_s2", "events", "collisions", "tc_fraction",
    "box_work_J", "loss_J", "energy_ratio_cycle"};
using SeriesRow = std::array<double, kSeriesColumns.size()>;

class Runner {
 public:
  // A fresh run from a settled fill.
  Runner(const Scene& scene, std::string canonical_scene, const FillResult& fill);
  // Continues from a checkpoint written by write_checkpoint(); throws shakelab::Error
  // if the checkpoint was made from another scene (naming the first differing key).
  static std::unique_ptr<Runner> resume(const std::string& checkpoint_path, const Scene& scene,
                                        std::string canonical_scene);

  struct Callbacks {
    std::function<void(const Simulation&, double t_s)> frame;  // at k / frames_fps
    std::function<void()> checkpoint;                          // every checkpoint_every periods
    std::function<void(std::int64_t periods_done)> progress;   // after each period
    std::function<bool()> stop;                                // polled after each period
  };
  // Runs until periods_done() == target_periods (true) or stop() (false).
  bool run(std::int64_t target_periods, const Callbacks& cb);
  void write_checkpoint(const std::string& path) const;
  // True when run() returned because stop() was true in the middle of a period: the
  // state is then not at a period end, and no checkpoint should be written from it.
  bool stopped_mid_period() const { return stopped_mid_period_; }

  Simulation& sim() { return *sim_; }
  const Simulation& sim() const { return *sim_; }
  const Scene& scene() const { return scene_; }
  const std::string& canonical_scene() const { return canonical_; }
  std::int64_t periods_done() const { return periods_done_; }
  std::int64_t frames_done() const { return frame_index_; }
  const std::vector<SeriesRow>& period_rows() const { return period_rows_; }
  const std::vector<SeriesRow>& sampled_rows() const { return sampled_rows_; }
  const FieldAverager& fields() const { return fields_; }
  double rest_height_m() const { return rest_height_m_; }
  double rest_packing_fraction() const { return rest_phi_; }
  std::int64_t settle_events() const { return settle_events_; }
  static constexpr int kFieldSamplesPerPeriod = 20;

 private:
  Runner(const Scene& scene, std::string canonical_scene);
  SeriesRow row(double t, Stats& last, double cycle_ratio) const;

  Scene scene_;
  std::string canonical_;
  std::unique_ptr<Simulation> sim_;
  FieldAverager fields_;
  std::int64_t periods_done_ = 0, frame_index_ = 0, sample_index_ = 0, field_index_ = 0;
  std::vector<SeriesRow> period_rows_, sampled_rows_;
  Stats last_period_stats_, last_sample_stats_;
  double rest_height_m_ = 0, rest_phi_ = 0;
  std::int64_t settle_events_ = 0;
  std::array<double, 2> cycle_mc2_{0, 0};  // sums of <m C^2> per species over this period's field phases
  bool stopped_mid_period_ = false;
};

}  // namespace shakelab::sim
