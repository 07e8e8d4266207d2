#pragma once
// A progress bar on stderr: items done, rate and time left. It draws only when
// stderr is a terminal and the user did not ask for --quiet, and redraws at most
// ten times a second, so it costs nothing measurable in a loop.
#include <chrono>
#include <cstdint>
#include <string>

namespace shakelab::tools {

class Progress {
 public:
  // total <= 0: unknown length (no bar, no time left). unit: "frames", "periods"...
  Progress(std::string label, std::int64_t total, std::string unit = "frames",
           bool quiet = false);
  ~Progress();
  void update(std::int64_t done);
  // Optional extra text after the rate (e.g. "events/s 1.2e6").
  void set_detail(std::string detail) { detail_ = std::move(detail); }
  void finish();
  bool enabled() const { return enabled_; }

 private:
  void draw(bool final);
  std::string label_, unit_, detail_;
  std::int64_t total_, done_ = 0;
  bool enabled_, finished_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

// Whether a progress bar would draw for this process (stderr is a terminal).
bool stderr_is_terminal();

}  // namespace shakelab::tools
