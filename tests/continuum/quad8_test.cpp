#include "trackbed/continuum/quad8.hpp"

#include <gtest/gtest.h>

namespace q8 = trackbed::continuum::quad8;

TEST(Quad8, KroneckerDeltaAtNodesAndPartitionOfUnity) {
  for (int j = 0; j < 8; ++j) {
    const auto n = q8::shape(q8::kNodeCoords[j][0], q8::kNodeCoords[j][1]);
    for (int i = 0; i < 8; ++i) EXPECT_NEAR(n[i], i == j ? 1.0 : 0.0, 1e-15);
  }
  const auto n = q8::shape(0.3, -0.7);
  double sum = 0;
  for (double v : n) sum += v;
  EXPECT_NEAR(sum, 1.0, 1e-15);
}

TEST(Quad8, CentreValuesAreMinusQuarterAndHalf) {
  const auto n = q8::shape(0.0, 0.0);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(n[i], -0.25, 1e-15);
  for (int i = 4; i < 8; ++i) EXPECT_NEAR(n[i], 0.5, 1e-15);
}

TEST(Quad8, DerivativesMatchCentralDifferences) {
  const double s = 0.37, t = -0.21, h = 1e-6;
  const auto d = q8::shape_derivatives(s, t);
  const auto sp = q8::shape(s + h, t), sm = q8::shape(s - h, t);
  const auto tp = q8::shape(s, t + h), tm = q8::shape(s, t - h);
  for (int i = 0; i < 8; ++i) {
    EXPECT_NEAR(d[0][i], (sp[i] - sm[i]) / (2 * h), 1e-9);
    EXPECT_NEAR(d[1][i], (tp[i] - tm[i]) / (2 * h), 1e-9);
  }
}
