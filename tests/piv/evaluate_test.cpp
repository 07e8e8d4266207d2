// Error statistics of a PIV field against a known flow or field.
#include "shakelab/piv/evaluate.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace shakelab::piv {
namespace {

VectorField uniform(float u, float v) {
  VectorField f;
  f.resize(4, 3);
  for (int i = 0; i < 4; ++i) f.x_px.push_back(10.0 + 10 * i);
  for (int i = 0; i < 3; ++i) f.y_px.push_back(10.0 + 10 * i);
  for (std::size_t i = 0; i < f.size(); ++i) f.u[i] = u, f.v[i] = v;
  return f;
}

TEST(Evaluate, UniformErrorGivesBiasAndRms) {
  FlowOptions flow;
  flow.kind = FlowKind::kUniform;
  flow.u_px = 1.0;
  flow.v_px = 0.0;
  VectorField f = uniform(1.6f, 0.8f);  // error (0.6, 0.8): magnitude 1
  f.flag[0] = Flag::kMasked;            // not compared
  f.flag[1] = Flag::kReplaced;          // compared, not valid
  const ErrorStats s = compare_to_flow(f, flow, 50, 40, 0.0);
  EXPECT_EQ(s.compared, 11u);
  EXPECT_EQ(s.valid, 10u);
  // Float storage of 1.6 and 0.8: errors within 1e-6 px.
  EXPECT_NEAR(s.bias_u, 0.6, 1e-6);
  EXPECT_NEAR(s.bias_v, 0.8, 1e-6);
  EXPECT_NEAR(s.rms, 1.0, 1e-6);
  EXPECT_NEAR(s.max_error, 1.0, 1e-6);
  EXPECT_EQ(s.fraction_bad, 1.0);  // "bad": an error above 0.5 px
}

TEST(Evaluate, BorderExcludesEdgeVectorsAndFieldTruthSamples) {
  const VectorField truth = uniform(2.0f, -1.0f);
  const VectorField f = uniform(2.0f, -1.0f);
  // A 15 px border keeps centres in [15, 35] x [15, 25]: x = 20, 30 and y = 20.
  const ErrorStats s = compare_to_field(f, truth, 50, 40, 15.0);
  EXPECT_EQ(s.compared, 2u);
  EXPECT_NEAR(s.rms, 0.0, 1e-9);
  double u = 0, v = 0;
  sample_field(truth, 25.0, 15.0, u, v);
  EXPECT_NEAR(u, 2.0, 1e-9);
  EXPECT_NEAR(v, -1.0, 1e-9);
}

}  // namespace
}  // namespace shakelab::piv
