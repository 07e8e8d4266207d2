#pragma once
// Parsing of the small option grammars the tools share. Each parser throws
// shakelab::Error naming the option and the expected form.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "shakelab/vision/image.hpp"

namespace shakelab::vision {

// Frames first..last (exclusive) every `step`; last < 0 means "to the end".
struct FrameRange {
  std::int64_t first = 0;
  std::int64_t last = -1;
  std::int64_t step = 1;
  bool contains(std::int64_t i) const {
    return i >= first && (last < 0 || i < last) && (i - first) % step == 0;
  }
};

// "START:STOP[:STEP]", either end may be empty ("100:", ":500", "::2").
FrameRange parse_frame_range(const std::string& text, const std::string& option = "--frames");
// "x,y,w,h" in pixels.
Rect parse_rect(const std::string& text, const std::string& option = "--roi");
// "A:B" integer interval, B exclusive.
std::pair<int, int> parse_int_interval(const std::string& text, const std::string& option);
// Comma-separated list of integers ("64,32,16").
std::vector<int> parse_int_list(const std::string& text, const std::string& option);
// Comma-separated list of strings.
std::vector<std::string> split_list(const std::string& text, char sep = ',');

}  // namespace shakelab::vision
