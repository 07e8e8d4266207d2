// IndexPattern: numbered names without printf (issue 15, the format-string hole).
#include "shakelab/core/pattern.hpp"

#include <gtest/gtest.h>

#include <cstdio>

#include "shakelab/core/error.hpp"

using shakelab::Error;
using shakelab::core::IndexPattern;

namespace {
std::string refusal(const std::string& p) {
  try {
    IndexPattern x(p, "input pattern");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(IndexPattern, FormatsLikePrintfForValidPatterns) {
  for (const char* p : {"img_%d.png", "img_%05d.tif", "%3d_x.png", "a%%b_%04i.pgm", "dir/%d"}) {
    const IndexPattern pat(p);
    for (int i : {0, 7, 123, 99999, 1234567}) {
      char buf[256];
      std::snprintf(buf, sizeof buf, p, i);  // the literal patterns above are trusted formats
      EXPECT_EQ(pat.format(i), buf) << p << " " << i;
    }
  }
  EXPECT_EQ(IndexPattern("f_%05d.png").without_field(), "f_.png");
}

TEST(IndexPattern, RefusesNonIntegerAndMultipleFieldsNamingThePattern) {
  for (const std::string p : {"seq/img_%s.png", "x_%n.png", "%d_%d.png", "plain.png", "a_%x.png", "a_%5.2f.png",
                              "a_%ld.png", "trailing_%", "%*d.png", "%99999999999d.png"}) {
    const std::string msg = refusal(p);
    ASSERT_FALSE(msg.empty()) << p << " was accepted";
    EXPECT_NE(msg.find("'" + p + "'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("input pattern"), std::string::npos) << msg;
  }
}
