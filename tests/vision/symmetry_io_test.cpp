// The temporal-symmetry file's writer and reader, without the CLI.
#include "shakelab/vision/symmetry_io.hpp"

#include <gtest/gtest.h>

#include "moving_base.hpp"
#include "test_support.hpp"

namespace shakelab::vision {
namespace {

TEST(SymmetryFile, WriterRoundTripsClassesSegmentsAndSummary) {
  const double fps = 1000, f = 27.3;
  SymmetryOptions so;
  so.fps = fps;
  so.shake_hz = f;
  so.column_px = 8;
  const auto frames = test::moving_base(450, fps, f, 3.0, 0.0, 32, 80);
  SymmetryAnalyzer a(so, 32, 80);
  std::vector<std::int64_t> index;
  for (const auto& fr : frames) a.add(fr.pixels.view(), fr.bit_depth), index.push_back(fr.index);
  const SymmetryResult r = a.finish();
  ASSERT_EQ(r.columns.size(), 4u);
  const std::string summary = summarize(r, 4.0);
  const auto dir = test::scratch_dir();
  const std::string path = (dir / "sym.h5").string();
  {
    H5Writer h5(path);
    h5.write_provenance({"test", "memory", fps});
    write_symmetry(h5, r, a.signals(), index, so, {4.0, summary, true, 0, a.row_bin_px(), ""});
    h5.close();
  }
  const SymmetryFile s = read_symmetry(path);
  ASSERT_EQ(s.cls.size(), r.columns.size());
  for (std::size_t i = 0; i < s.cls.size(); ++i) {
    EXPECT_EQ(s.cls[i], r.columns[i].cls);
    EXPECT_EQ(s.column_begin_px[i], r.columns[i].begin_px);
  }
  ASSERT_EQ(s.segment_cls.size(), r.segments.size());
  EXPECT_EQ(s.summary, summary);
  EXPECT_EQ(s.shake_hz, f);
  EXPECT_EQ(s.fps, fps);
  EXPECT_TRUE(s.complete);
  H5Reader h(path);
  EXPECT_EQ(h.dims("/symmetry/signals/surface_height_px"), (std::vector<hsize_t>{450, 4}));
  EXPECT_EQ(h.attr_string("/symmetry", "roi"), "full frame");
  const auto missing = test::undocumented_datasets(path);
  EXPECT_TRUE(missing.empty()) << "not in docs/formats.md: " << ::testing::PrintToString(missing);
}

}  // namespace
}  // namespace shakelab::vision
