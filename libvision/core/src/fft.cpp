#include "shakelab/core/fft.hpp"

#include <atomic>

#include "shakelab/core/error.hpp"

namespace shakelab::core {

namespace {
std::atomic<long> g_plans{0};

fftwf_plan checked(fftwf_plan p, const char* what) {
  if (!p) throw Error(std::string("FFTW could not make a plan (") + what + ")");
  g_plans.fetch_add(1, std::memory_order_relaxed);
  return p;
}
}  // namespace

std::mutex& fftw_planner_mutex() {
  static std::mutex m;
  return m;
}

long fftw_plans_made() { return g_plans.load(std::memory_order_relaxed); }

FftwPlan FftwPlan::r2c_1d(int n, float* in, fftwf_complex* out, unsigned flags) {
  std::lock_guard<std::mutex> lock(fftw_planner_mutex());
  return FftwPlan(checked(fftwf_plan_dft_r2c_1d(n, in, out, flags), "real-to-complex 1-D"));
}

FftwPlan FftwPlan::r2c_2d(int n0, int n1, float* in, fftwf_complex* out, unsigned flags) {
  std::lock_guard<std::mutex> lock(fftw_planner_mutex());
  return FftwPlan(checked(fftwf_plan_dft_r2c_2d(n0, n1, in, out, flags), "real-to-complex 2-D"));
}

FftwPlan FftwPlan::c2r_2d(int n0, int n1, fftwf_complex* in, float* out, unsigned flags) {
  std::lock_guard<std::mutex> lock(fftw_planner_mutex());
  return FftwPlan(checked(fftwf_plan_dft_c2r_2d(n0, n1, in, out, flags), "complex-to-real 2-D"));
}

void FftwPlan::reset() {
  if (!plan_) return;
  std::lock_guard<std::mutex> lock(fftw_planner_mutex());
  fftwf_destroy_plan(plan_);
  plan_ = nullptr;
}

FftwPlan::~FftwPlan() { reset(); }

FftwPlan& FftwPlan::operator=(FftwPlan&& o) noexcept {
  if (this != &o) {
    reset();
    plan_ = o.plan_;
    o.plan_ = nullptr;
  }
  return *this;
}

}  // namespace shakelab::core
