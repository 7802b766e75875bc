#include "trackbed/continuum/hex20.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace trackbed::continuum;

TEST(Hex20, KroneckerAndPartitionOfUnity) {
  for (int j = 0; j < 20; ++j) {
    const auto& c = hex20::kNodeCoords[static_cast<std::size_t>(j)];
    const auto n = hex20::shape(c[0], c[1], c[2]);
    for (int i = 0; i < 20; ++i)
      EXPECT_NEAR(n[static_cast<std::size_t>(i)], i == j ? 1.0 : 0.0, 1e-15);
  }
  for (double x : {-0.7, 0.1, 0.9})
    for (double y : {-0.3, 0.55})
      for (double z : {-1.0, 0.2}) {
        const auto n = hex20::shape(x, y, z);
        const auto d = hex20::shape_derivatives(x, y, z);
        double s = 0, sx = 0, sy = 0, sz = 0, lin = 0;
        for (int i = 0; i < 20; ++i) {
          s += n[static_cast<std::size_t>(i)];
          sx += d[0][static_cast<std::size_t>(i)];
          sy += d[1][static_cast<std::size_t>(i)];
          sz += d[2][static_cast<std::size_t>(i)];
          lin += n[static_cast<std::size_t>(i)] *
                 hex20::kNodeCoords[static_cast<std::size_t>(i)][0] *
                 hex20::kNodeCoords[static_cast<std::size_t>(i)][1];
        }
        EXPECT_NEAR(s, 1.0, 1e-14);
        EXPECT_NEAR(sx, 0.0, 1e-14);
        EXPECT_NEAR(sy, 0.0, 1e-14);
        EXPECT_NEAR(sz, 0.0, 1e-14);
        EXPECT_NEAR(lin, x * y, 1e-14);  // xi*eta lies in the serendipity space
      }
}

TEST(Hex20, DerivativesMatchFiniteDifferences) {
  const double h = 1e-6;
  const double p[3] = {0.31, -0.62, 0.47};
  const auto d = hex20::shape_derivatives(p[0], p[1], p[2]);
  for (int k = 0; k < 3; ++k) {
    double a[3] = {p[0], p[1], p[2]}, b[3] = {p[0], p[1], p[2]};
    a[k] += h;
    b[k] -= h;
    const auto na = hex20::shape(a[0], a[1], a[2]);
    const auto nb = hex20::shape(b[0], b[1], b[2]);
    for (int i = 0; i < 20; ++i)
      EXPECT_NEAR(d[static_cast<std::size_t>(k)][static_cast<std::size_t>(i)],
                  (na[static_cast<std::size_t>(i)] - nb[static_cast<std::size_t>(i)]) / (2 * h),
                  1e-9)
          << "node " << i << " direction " << k;
  }
}

TEST(Hex20, GaussRulesIntegratePolynomialsExactly) {
  // 3-point rule: exact to degree 5 per direction; 2-point: degree 3.
  double v3 = 0, v2 = 0, w3 = 0, w2 = 0;
  for (const auto& g : hex20::kGauss3) {
    w3 += g.weight;
    v3 += g.weight * std::pow(g.xi, 4) * std::pow(g.eta, 2) * std::pow(g.zeta, 4);
  }
  for (const auto& g : hex20::kGauss2) {
    w2 += g.weight;
    v2 += g.weight * std::pow(g.xi, 2) * std::pow(g.eta, 2);
  }
  EXPECT_NEAR(w3, 8.0, 1e-14);
  EXPECT_NEAR(w2, 8.0, 1e-14);
  EXPECT_NEAR(v3, (2.0 / 5) * (2.0 / 3) * (2.0 / 5), 1e-14);
  EXPECT_NEAR(v2, (2.0 / 3) * (2.0 / 3) * 2.0, 1e-14);
}
