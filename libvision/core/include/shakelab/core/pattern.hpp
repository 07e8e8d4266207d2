#pragma once
// Numbered file names ("frames/img_%05d.tif") without printf. A user-given pattern is
// never passed to printf as a format: '%s' or '%n' in a name would read or write
// through a missing argument. IndexPattern accepts exactly one integer conversion
// (%d or %i, with an optional '0' flag and width, e.g. %05d) and '%%' for a literal
// percent sign; anything else is refused with a message naming the pattern.
#include <cstdint>
#include <string>

namespace shakelab::core {

class IndexPattern {
 public:
  // Throws shakelab::Error("<what> 'pattern': ...") when the pattern has no, two or
  // more, or a non-integer conversion. `what` names the role ("input pattern",
  // "output pattern").
  explicit IndexPattern(const std::string& pattern, const std::string& what = "pattern");
  // The name of item `index` (>= 0), as printf would write it for a valid pattern.
  std::string format(std::int64_t index) const;
  const std::string& pattern() const { return pattern_; }
  // The pattern with its conversion removed (e.g. "img_.tif" for "img_%05d.tif").
  std::string without_field() const { return prefix_ + suffix_; }

 private:
  std::string pattern_, prefix_, suffix_;  // prefix/suffix with '%%' already unescaped
  int width_ = 0;
  bool zero_pad_ = false;
};

// True when `s` holds a '%' (and so, as a name, must be a valid IndexPattern).
bool looks_like_pattern(const std::string& s);

}  // namespace shakelab::core
