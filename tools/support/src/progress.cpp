#include "shakelab/tools/progress.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>

namespace shakelab::tools {

bool stderr_is_terminal() { return isatty(STDERR_FILENO) == 1; }

Progress::Progress(std::string label, std::int64_t total, std::string unit, bool quiet)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total),
      enabled_(!quiet && stderr_is_terminal()), start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

Progress::~Progress() { finish(); }

void Progress::update(std::int64_t done) {
  done_ = done;
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (now - last_draw_ < std::chrono::milliseconds(100)) return;
  last_draw_ = now;
  draw(false);
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  if (enabled_) {
    draw(true);
    std::fputc('\n', stderr);
  }
}

namespace {
std::string clock_text(double s) {
  if (!std::isfinite(s) || s < 0) return "--:--";
  const long t = std::lround(s);
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  else
    std::snprintf(buf, sizeof buf, "%ld:%02ld", t / 60, t % 60);
  return buf;
}
}  // namespace

void Progress::draw(bool final) {
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = elapsed > 0 ? static_cast<double>(done_) / elapsed : 0.0;
  std::string bar;
  if (total_ > 0) {
    constexpr int kWidth = 28;
    const double frac = std::min(1.0, static_cast<double>(done_) / static_cast<double>(total_));
    const int filled = static_cast<int>(frac * kWidth);
    bar = "[" + std::string(filled, '#') + std::string(kWidth - filled, ' ') + "] ";
  }
  const double left = (total_ > 0 && rate > 0) ? (total_ - done_) / rate : NAN;
  std::fprintf(stderr, "\r%s %s%lld", label_.c_str(), bar.c_str(), static_cast<long long>(done_));
  if (total_ > 0) std::fprintf(stderr, "/%lld", static_cast<long long>(total_));
  std::fprintf(stderr, " %s  %.1f %s/s", unit_.c_str(), rate, unit_.c_str());
  if (!detail_.empty()) std::fprintf(stderr, "  %s", detail_.c_str());
  std::fprintf(stderr, "  %s %s   ", final ? "elapsed" : "left",
               clock_text(final ? elapsed : left).c_str());
  std::fflush(stderr);
}

}  // namespace shakelab::tools
