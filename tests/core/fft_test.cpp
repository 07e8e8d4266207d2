// The core FFTW wrapper: plans transform correctly, and planning takes the single
// process-wide planner lock.
#include "shakelab/core/fft.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <numbers>
#include <thread>

namespace shakelab::core {
namespace {

TEST(Fft, RealToComplexOfACosineIsOneLine) {
  const int n = 64;
  RealBuffer in(n);
  ComplexBuffer out(n / 2 + 1);
  const FftwPlan plan = FftwPlan::r2c_1d(n, in.data(), out.data(), FFTW_ESTIMATE);
  ASSERT_TRUE(plan);
  for (int i = 0; i < n; ++i) in.data()[i] = static_cast<float>(std::cos(2 * std::numbers::pi * 5 * i / n));
  fftwf_execute(plan.get());
  // cos(2 pi 5 i / n) has X_5 = n / 2 and nothing else (to float rounding: 1e-4 n).
  for (int k = 0; k <= n / 2; ++k) {
    const double mag = std::hypot(out.data()[k][0], out.data()[k][1]);
    EXPECT_NEAR(mag, k == 5 ? n / 2.0 : 0.0, 1e-4 * n) << "bin " << k;
  }
}

TEST(Fft, PlansAreMadeUnderThePlannerLock) {
  std::unique_lock<std::mutex> held(fftw_planner_mutex());
  std::atomic<bool> done{false};
  std::thread t([&] {
    RealBuffer in(32);
    ComplexBuffer out(17);
    const FftwPlan p = FftwPlan::r2c_1d(32, in.data(), out.data(), FFTW_ESTIMATE);
    done = true;
  });
  // A 32-point FFTW_ESTIMATE plan takes microseconds; 200 ms without it means the
  // thread waits for the lock this test holds.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_FALSE(done.load());
  held.unlock();
  t.join();
  EXPECT_TRUE(done.load());
}

TEST(Fft, MovedPlanIsDestroyedOnce) {
  RealBuffer in(16);
  ComplexBuffer out(9);
  FftwPlan a = FftwPlan::r2c_1d(16, in.data(), out.data(), FFTW_ESTIMATE);
  const fftwf_plan raw = a.get();
  FftwPlan b = std::move(a);
  EXPECT_FALSE(a);
  EXPECT_EQ(b.get(), raw);
  b = FftwPlan::r2c_1d(16, in.data(), out.data(), FFTW_ESTIMATE);  // the old one destroyed here
  EXPECT_TRUE(b);
}

}  // namespace
}  // namespace shakelab::core
