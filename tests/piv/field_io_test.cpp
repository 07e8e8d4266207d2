// The PIV file's streaming writer (PivFileWriter), mean field (FieldMean) and
// readers, without the CLI; the pair stream over a FrameSource.
#include "shakelab/piv/field_io.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include <cmath>

#include "memory_source.hpp"
#include "shakelab/piv/pair_stream.hpp"
#include "test_support.hpp"

namespace shakelab::piv {
namespace {

VectorField grid_field(int nx, int ny, float u, float v) {
  VectorField f;
  f.resize(nx, ny);
  f.window_px = 16;
  f.step_px = 8;
  f.x_px.resize(static_cast<std::size_t>(nx));
  f.y_px.resize(static_cast<std::size_t>(ny));
  for (int i = 0; i < nx; ++i) f.x_px[static_cast<std::size_t>(i)] = 8.0 + 8.0 * i;
  for (int i = 0; i < ny; ++i) f.y_px[static_cast<std::size_t>(i)] = 8.0 + 8.0 * i;
  for (std::size_t i = 0; i < f.size(); ++i) f.u[i] = u, f.v[i] = v, f.peak_ratio[i] = 2.0f;
  return f;
}

TEST(FieldMean, AveragesValidAndReplacedOnlyAndKeepsMasks) {
  FieldMean m;
  VectorField a = grid_field(3, 2, 1.0f, -2.0f), b = grid_field(3, 2, 3.0f, 0.0f);
  a.flag[0] = Flag::kInvalid;   // not counted
  b.flag[1] = Flag::kReplaced;  // counted
  b.flag[2] = Flag::kMasked;    // counted nowhere; the last pair's mask stays
  a.flag[3] = b.flag[3] = Flag::kInvalid;
  m.add(a);
  m.add(b);
  const VectorField r = m.mean();
  EXPECT_EQ(m.pairs(), 2);
  EXPECT_FLOAT_EQ(r.u[0], 3.0f);  // only b
  EXPECT_FLOAT_EQ(r.u[1], 2.0f);  // (1 + 3) / 2
  EXPECT_FLOAT_EQ(r.v[1], -1.0f);
  EXPECT_EQ(r.flag[2], Flag::kMasked);
  EXPECT_EQ(r.flag[3], Flag::kInvalid);  // no pair had a vector
  EXPECT_EQ(m.count()[3], 0);
}

TEST(PivFileWriter, RoundTripsPairsMeanAndUnits) {
  const auto dir = test::scratch_dir();
  const std::string path = (dir / "f.h5").string();
  PivUnits units;
  units.fps = 1000;
  units.m_per_px = 1e-4;
  units.particle_diameter_px = 5;
  units.shake_hz = 25;
  {
    vision::H5Writer h5(path);
    h5.write_provenance({"test", "", 1000});
    PivFileWriter w(h5, units, {DerivedQuantity::kSpeed, DerivedQuantity::kVorticity});
    w.append(grid_field(4, 3, 1.0f, 0.5f), 10, 11);
    w.append(grid_field(4, 3, 3.0f, 0.5f), 11, 12);
    EXPECT_EQ(w.pairs(), 2u);
    w.finish();
    PivOptions p;
    h5.set_attrs("/piv", piv_attributes(p, {"none", 1, false}, units));
    h5.close();
  }
  EXPECT_EQ(field_pairs(path), 2);
  const VectorField second = read_field(path, 1);
  EXPECT_FLOAT_EQ(second.u[5], 3.0f);
  EXPECT_DOUBLE_EQ(second.x_px[1], 16.0);
  const VectorField mean = read_mean_field(path);
  EXPECT_FLOAT_EQ(mean.u[0], 2.0f);
  EXPECT_EQ(mean.flag[0], Flag::kValid);
  vision::H5Reader r(path);
  // 1 px/frame x 1e-4 m/px x 1000 frames/s = 0.1 m/s; d/tau: 1 x 1000 / (5 x 25) = 8.
  EXPECT_NEAR(r.read<float>("/piv/u_m_per_s")[0], 0.1, 1e-7);
  EXPECT_NEAR(r.read<float>("/piv/u_d_per_tau")[0], 8.0, 1e-6);
  EXPECT_NEAR(r.read<float>("/piv/speed")[0], std::hypot(1.0, 0.5), 1e-6);
  EXPECT_EQ(r.read<double>("/piv/time_s")[1], 0.0115);  // mid-time of frames 11 and 12
  EXPECT_EQ(r.read<std::int64_t>("/piv/frame_b")[0], 11);
  EXPECT_EQ(r.attr_double("/piv", "m_per_px"), 1e-4);
  const auto missing = test::undocumented_datasets(path);
  EXPECT_TRUE(missing.empty()) << "not in docs/formats.md: " << ::testing::PrintToString(missing);
}

TEST(PivFileWriter, NoCalibrationNoScaledDatasets) {
  const auto dir = test::scratch_dir();
  const std::string path = (dir / "f.h5").string();
  {
    vision::H5Writer h5(path);
    PivFileWriter w(h5, PivUnits{});
    w.append(grid_field(2, 2, 1.0f, 1.0f), 0, 1);
    w.finish();
    h5.close();
  }
  vision::H5Reader r(path);
  EXPECT_FALSE(r.exists("/piv/u_m_per_s"));
  EXPECT_FALSE(r.exists("/piv/u_d_per_tau"));
  EXPECT_FALSE(r.exists("/piv/time_s"));  // no frame rate
  EXPECT_TRUE(r.exists("/piv/mean_count"));
}

std::vector<vision::Frame> ramp_frames(int n) {
  std::vector<vision::Frame> frames(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    auto& f = frames[static_cast<std::size_t>(k)];
    f.index = 100 + k;
    f.bit_depth = 8;
    f.pixels = vision::Image<std::uint16_t>(8, 4, static_cast<std::uint16_t>(10 * k));
  }
  return frames;
}

TEST(PairStream, PairsFramesGapApartInOrder) {
  int opens = 0;
  PairStream s(
      [&] {
        ++opens;
        return std::make_unique<test::MemorySource>(ramp_frames(5), 100.0);
      },
      2);
  EXPECT_EQ(s.expected_pairs(), 3);
  std::vector<std::pair<std::int64_t, std::int64_t>> got;
  while (s.next()) {
    got.emplace_back(s.frame_a(), s.frame_b());
    // to_float scales to [0, 1] of full scale: frame k holds 10 k / 255.
    EXPECT_FLOAT_EQ(s.b()(0, 0) - s.a()(0, 0), 20.0f / 255.0f);
  }
  EXPECT_EQ(got, (std::vector<std::pair<std::int64_t, std::int64_t>>{{100, 102}, {101, 103}, {102, 104}}));
  EXPECT_EQ(opens, 1);
  s.rewind();  // no cache: opens the source again
  ASSERT_TRUE(s.next());
  EXPECT_EQ(s.frame_a(), 100);
  EXPECT_EQ(opens, 2);
}

TEST(PairStream, EnsemblePassesReplayTheCacheInsteadOfReopening) {
  int opens = 0;
  PairStream s(
      [&] {
        ++opens;
        return std::make_unique<test::MemorySource>(ramp_frames(4), 100.0);
      },
      1, PairStream::kDefaultCacheBytes);
  const auto source = s.pair_source();
  FloatImage a, b;
  for (int pass = 0; pass < 3; ++pass) {
    std::int64_t k = 0;
    while (source(k, a, b)) ++k;
    EXPECT_EQ(k, 3) << "pass " << pass;
    EXPECT_FLOAT_EQ(a(0, 0), 20.0f / 255.0f);  // last pair: frames 2, 3
  }
  EXPECT_EQ(opens, 1);  // the frames were read (rendered, decoded) once
}


// A frame handed out shared (as PairPipeline holds it on another thread) keeps its
// pixels while the stream moves on, and its buffer is converted into again only
// after the last holder let go (one pool, no copies).
TEST(PairStream, SharedFramesStayIntactWhileHeldAndTheirBuffersAreReused) {
  PairStream s([] { return std::make_unique<test::MemorySource>(ramp_frames(6), 100.0); }, 1);
  ASSERT_TRUE(s.next());
  const auto held_a = s.a_shared(), held_b = s.b_shared();
  EXPECT_EQ(held_a.get(), &s.a());  // the ring's own image, not a copy
  EXPECT_EQ(held_b.get(), &s.b());
  std::vector<const FloatImage*> seen{held_a.get(), held_b.get()};
  for (int k = 1; k < 5; ++k) {
    ASSERT_TRUE(s.next());
    EXPECT_FLOAT_EQ(s.b()(0, 0), 10.0f * static_cast<float>(k + 1) / 255.0f);
    // Held buffers are never converted into while held.
    for (const FloatImage* p : {held_a.get(), held_b.get()}) EXPECT_NE(&s.b(), p) << "frame " << k + 1;
    seen.push_back(&s.b());
  }
  EXPECT_FLOAT_EQ((*held_a)(0, 0), 0.0f);  // frames 0 and 1, unchanged
  EXPECT_FLOAT_EQ((*held_b)(0, 0), 10.0f / 255.0f);
  EXPECT_FALSE(s.next());
  // The two held frames and the ring's two: 4 distinct buffers for 6 frames (the
  // ring's released frames are converted into again).
  std::sort(seen.begin(), seen.end());
  EXPECT_EQ(std::unique(seen.begin(), seen.end()) - seen.begin(), 4);
}

}  // namespace
}  // namespace shakelab::piv
