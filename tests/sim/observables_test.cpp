// Segregation index on hand-made configurations.
#include "shakelab/sim/observables.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace shakelab::sim {
namespace {

TEST(Segregation, ZeroWhenMixedOneWhenSeparated) {
  std::vector<double> x;
  std::vector<int> s;
  // Mixed: every 1-d bin holds one glass and one steel sphere.
  for (int b = 0; b < 100; ++b) {
    x.push_back(b + 0.3);
    s.push_back(0);
    x.push_back(b + 0.7);
    s.push_back(1);
  }
  EXPECT_NEAR(segregation_index(x, s, 0.0, 1.0, 100), 0.0, 1e-15);
  // Separated: glass in the left half, steel in the right half.
  for (std::size_t i = 0; i < x.size(); ++i) s[i] = x[i] < 50 ? 0 : 1;
  EXPECT_NEAR(segregation_index(x, s, 0.0, 1.0, 100), 1.0, 1e-15);
  // Same profile shape with different numbers is still perfectly mixed.
  std::vector<double> x2;
  std::vector<int> s2;
  for (int b = 0; b < 10; ++b) {
    x2.push_back(b + 0.5);
    s2.push_back(1);
    for (int k = 0; k < 3; ++k) {
      x2.push_back(b + 0.5);
      s2.push_back(0);
    }
  }
  EXPECT_NEAR(segregation_index(x2, s2, 0.0, 1.0, 10), 0.0, 1e-15);
  // A species absent: undefined, flagged as NaN.
  EXPECT_TRUE(std::isnan(segregation_index({0.5, 1.5}, {0, 0}, 0.0, 1.0, 2)));
}

}  // namespace
}  // namespace shakelab::sim
