// Frame sinks write through .partial names, and what they write reads back as a
// movie (HDF5 stack, PNG sequence, FFV1 video).
#include "shakelab/vision/frame_sink.hpp"

#include <gtest/gtest.h>

#include "shakelab/vision/frame_source.hpp"
#include "test_support.hpp"

namespace shakelab::vision {
namespace {

Image<std::uint8_t> frame(int k) {
  Image<std::uint8_t> img(24, 16);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 24; ++x) img(x, y) = static_cast<std::uint8_t>((x + 2 * y + 10 * k) % 256);
  return img;
}

void write_and_read_back(const std::string& path, bool lossless) {
  {
    auto sink = open_frame_sink(path, 24, 16, 500.0, {"test", "", 500.0});
    for (int k = 0; k < 3; ++k) sink->write(frame(k).view());
    EXPECT_EQ(sink->written(), 3);
    sink->commit();
  }
  auto src = open_movie(path, {});
  EXPECT_EQ(src->selected_count(), 3);
  Frame f;
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(src->next(f)) << path << " frame " << k;
    ASSERT_EQ(f.width(), 24);
    if (lossless) {
      for (int y = 0; y < 16; ++y)
        for (int x = 0; x < 24; ++x) ASSERT_EQ(f.pixels(x, y), frame(k)(x, y)) << path << " (" << x << "," << y << ")";
    }
  }
  EXPECT_FALSE(src->next(f));
}

TEST(FrameSink, Hdf5StackPngSequenceAndFfv1ReadBackExactly) {
  const auto dir = test::scratch_dir();
  write_and_read_back((dir / "s.h5").string(), true);
  write_and_read_back((dir / "p_%03d.png").string(), true);
  write_and_read_back((dir / "v.mkv").string(), true);  // FFV1 is lossless
  for (const auto& name : test::list_dir(dir)) EXPECT_EQ(name.find(".partial"), std::string::npos) << name;
}

TEST(FrameSink, UncommittedSinkLeavesNothing) {
  const auto dir = test::scratch_dir();
  {
    auto sink = open_frame_sink((dir / "x.h5").string(), 24, 16, 500.0);
    sink->write(frame(0).view());
  }  // destroyed without commit (an error)
  for (const auto& name : test::list_dir(dir)) EXPECT_EQ(name, "") << "left behind: " << name;
}

}  // namespace
}  // namespace shakelab::vision
