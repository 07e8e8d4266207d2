#include "shakelab/vision/parse.hpp"

#include <charconv>
#include <sstream>

namespace shakelab::vision {
namespace {

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

template <class Int>
Int parse_int(const std::string& raw, const std::string& option, const std::string& whole,
              const char* expected) {
  const std::string s = trim(raw);
  Int value{};
  const auto* end = s.data() + s.size();
  const auto [ptr, ec] = std::from_chars(s.data(), end, value);
  if (s.empty() || ec != std::errc() || ptr != end)
    throw Error(option + " '" + whole + "': '" + s + "' is not an integer; expected " + expected);
  return value;
}

}  // namespace

std::vector<std::string> split_list(const std::string& text, char sep) {
  std::vector<std::string> out;
  std::string item;
  std::istringstream in(text);
  while (std::getline(in, item, sep)) out.push_back(trim(item));
  if (!text.empty() && text.back() == sep) out.emplace_back();
  return out;
}

FrameRange parse_frame_range(const std::string& text, const std::string& option) {
  constexpr const char* kForm = "START:STOP[:STEP], e.g. 100:2000:2";
  const auto parts = split_list(text, ':');
  if (parts.size() < 2 || parts.size() > 3)
    throw Error(option + " '" + text + "': expected " + kForm);
  FrameRange r;
  if (!parts[0].empty()) r.first = parse_int<std::int64_t>(parts[0], option, text, kForm);
  if (!parts[1].empty()) r.last = parse_int<std::int64_t>(parts[1], option, text, kForm);
  if (parts.size() == 3 && !parts[2].empty())
    r.step = parse_int<std::int64_t>(parts[2], option, text, kForm);
  if (r.first < 0) throw Error(option + " '" + text + "': START must be >= 0");
  if (r.step < 1) throw Error(option + " '" + text + "': STEP must be >= 1");
  if (r.last >= 0 && r.last <= r.first)
    throw Error(option + " '" + text + "': STOP must be greater than START (STOP is exclusive)");
  return r;
}

Rect parse_rect(const std::string& text, const std::string& option) {
  constexpr const char* kForm = "x,y,w,h in pixels, e.g. 0,100,1016,600";
  const auto parts = split_list(text, ',');
  if (parts.size() != 4) throw Error(option + " '" + text + "': expected " + kForm);
  Rect r{parse_int<int>(parts[0], option, text, kForm), parse_int<int>(parts[1], option, text, kForm),
         parse_int<int>(parts[2], option, text, kForm), parse_int<int>(parts[3], option, text, kForm)};
  if (r.x < 0 || r.y < 0 || r.width <= 0 || r.height <= 0)
    throw Error(option + " '" + text + "': x and y must be >= 0 and w, h > 0");
  return r;
}

std::pair<int, int> parse_int_interval(const std::string& text, const std::string& option) {
  constexpr const char* kForm = "A:B with integers A < B (B exclusive), e.g. 700:720";
  const auto parts = split_list(text, ':');
  if (parts.size() != 2) throw Error(option + " '" + text + "': expected " + kForm);
  const int a = parse_int<int>(parts[0], option, text, kForm);
  const int b = parse_int<int>(parts[1], option, text, kForm);
  if (a < 0) throw Error(option + " '" + text + "': A = " + std::to_string(a) + " is negative (rows and columns start at 0)");
  if (b <= a) throw Error(option + " '" + text + "': expected " + kForm);
  return {a, b};
}

std::vector<int> parse_int_list(const std::string& text, const std::string& option) {
  constexpr const char* kForm = "comma-separated integers, e.g. 64,32,16";
  std::vector<int> out;
  for (const auto& p : split_list(text, ',')) out.push_back(parse_int<int>(p, option, text, kForm));
  if (out.empty()) throw Error(option + " '" + text + "': expected " + kForm);
  return out;
}

}  // namespace shakelab::vision
