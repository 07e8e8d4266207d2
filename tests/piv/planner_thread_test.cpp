// PIV and the temporal-symmetry analysis plan FFTs on two threads at once: both go
// through the core's single FFTW planner lock (FFTW's planner is not thread-safe),
// so neither plans while the other does, and both give the single-thread results.
// Run under the asan preset too (ASan+UBSan).
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "moving_base.hpp"
#include "shakelab/core/fft.hpp"
#include "shakelab/piv/correlator.hpp"
#include "shakelab/vision/symmetry.hpp"
#include "test_support.hpp"

namespace shakelab {
namespace {

vision::SymmetryOptions symmetry_options() {
  vision::SymmetryOptions so;
  so.fps = 1000;
  so.shake_hz = 27.3;
  so.column_px = 8;
  return so;
}

// A symmetry analysis whose finish() plans one FFT per signal length.
vision::SymmetryResult analyse(const std::vector<vision::Frame>& frames) {
  vision::SymmetryAnalyzer a(symmetry_options(), frames.front().width(), frames.front().height());
  for (const auto& f : frames) a.add(f.pixels.view(), f.bit_depth);
  return a.finish();
}

TEST(FftPlanner, PivAndSymmetryWaitForTheOneLock) {
  const auto frames = test::moving_base(300, 1000, 27.3, 3.0, 0.0, 32, 80);
  std::unique_lock<std::mutex> held(core::fftw_planner_mutex());
  std::atomic<bool> piv_done{false}, sym_done{false};
  std::thread piv_thread([&] {
    piv::FftPlans plans(16);
    piv_done = true;
  });
  std::thread sym_thread([&] {
    analyse(frames);
    sym_done = true;
  });
  // Both plan within milliseconds; after 300 ms they are still waiting only if they
  // take the lock this test holds.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_FALSE(piv_done.load()) << "PIV planned without the core planner lock";
  EXPECT_FALSE(sym_done.load()) << "the symmetry analysis planned without the core planner lock";
  held.unlock();
  piv_thread.join();
  sym_thread.join();
  EXPECT_TRUE(piv_done && sym_done);
}

TEST(FftPlanner, ConcurrentPlanningGivesTheSingleThreadResults) {
  const auto frames = test::moving_base(300, 1000, 27.3, 3.0, 0.0, 32, 80);
  const vision::SymmetryResult ref = analyse(frames);
  const int rounds = std::max(4, static_cast<int>(20 * test::test_scale()));
  std::atomic<int> piv_bad{0}, sym_bad{0};
  std::thread piv_thread([&] {
    for (int k = 0; k < rounds; ++k) {
      // A fresh plan set each round (FFTW_MEASURE: the planner's slow path), then a
      // correlation of a window with itself shifted by (1, 2): peak at that shift.
      auto plans = std::make_shared<const piv::FftPlans>(16);
      piv::FftCorrelator c(plans);
      std::vector<float> a(256), b(256), plane(256);
      for (int i = 0; i < 256; ++i) a[static_cast<std::size_t>(i)] = static_cast<float>((i * 7919) % 97) / 97.0f;
      for (int y = 0; y < 16; ++y)
        for (int x = 0; x < 16; ++x)
          b[static_cast<std::size_t>(((y + 2) % 16) * 16 + (x + 1) % 16)] = a[static_cast<std::size_t>(y * 16 + x)];
      c.correlate(a.data(), b.data(), plane.data());
      const auto best = std::max_element(plane.begin(), plane.end()) - plane.begin();
      if (best != 2 * 16 + 1) ++piv_bad;
    }
  });
  std::thread sym_thread([&] {
    for (int k = 0; k < rounds; ++k) {
      const auto r = analyse(frames);
      if (r.columns.size() != ref.columns.size() || r.spectrum != ref.spectrum) ++sym_bad;
    }
  });
  piv_thread.join();
  sym_thread.join();
  EXPECT_EQ(piv_bad.load(), 0);
  EXPECT_EQ(sym_bad.load(), 0);
}

}  // namespace
}  // namespace shakelab
