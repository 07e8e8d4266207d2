#include "shakelab/core/pattern.hpp"

#include <cctype>

#include "shakelab/core/error.hpp"

namespace shakelab::core {

bool looks_like_pattern(const std::string& s) { return s.find('%') != std::string::npos; }

IndexPattern::IndexPattern(const std::string& pattern, const std::string& what) : pattern_(pattern) {
  const auto refuse = [&](const std::string& why) {
    throw Error(what + " '" + pattern + "': " + why +
                "; expected exactly one integer field such as %d or %05d ('%%' for a literal %)");
  };
  int conversions = 0;
  std::string* out = &prefix_;
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] != '%') {
      *out += pattern[i];
      continue;
    }
    if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
      *out += '%';
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    bool zero = false;
    while (j < pattern.size() && pattern[j] == '0') {
      zero = true;
      ++j;
    }
    int width = 0;
    while (j < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[j]))) {
      width = width * 10 + (pattern[j] - '0');
      if (width > 32) refuse("field width above 32");
      ++j;
    }
    if (j >= pattern.size() || (pattern[j] != 'd' && pattern[j] != 'i'))
      refuse("'" + pattern.substr(i, j + 1 - i) + "' is not an integer field");
    if (++conversions > 1) refuse("more than one '%' field");
    zero_pad_ = zero;
    width_ = width;
    out = &suffix_;
    i = j;
  }
  if (conversions == 0) refuse("no '%' field");
}

std::string IndexPattern::format(std::int64_t index) const {
  std::string digits = std::to_string(index < 0 ? -index : index);
  const std::size_t sign = index < 0 ? 1 : 0;
  if (digits.size() + sign < static_cast<std::size_t>(width_))
    digits.insert(0, static_cast<std::size_t>(width_) - digits.size() - sign, zero_pad_ ? '0' : ' ');
  if (index < 0) digits.insert(zero_pad_ ? 0 : digits.find_first_not_of(' '), "-");
  return prefix_ + digits + suffix_;
}

}  // namespace shakelab::core
