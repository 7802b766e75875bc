// Sieve gradation sampling and shape statistics (issue 5 item 7).
#include "trackbed/granular/gradation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

using namespace trackbed::granular;

TEST(Gradation, En13450Table) {
  const SieveGradation g = SieveGradation::en13450_31_5_50();
  ASSERT_EQ(g.sieve().size(), 5u);
  EXPECT_DOUBLE_EQ(g.sieve().front(), 0.0224);
  EXPECT_DOUBLE_EQ(g.sieve().back(), 0.063);
  EXPECT_NEAR(g.passing_at(0.040), 0.475, 1e-12);
  EXPECT_NEAR(g.passing_at(0.045), 0.5 * (0.475 + 0.845), 1e-12);
  EXPECT_EQ(g.passing_at(0.01), 0.0);
  EXPECT_EQ(g.passing_at(0.1), 1.0);
}

TEST(Gradation, SampledMassDistributionReproducesTheCurve) {
  const SieveGradation g = SieveGradation::en13450_31_5_50();
  ShapeRandom rng(17);
  const int n = 200000;
  std::vector<double> size(n), mass(n);
  double d3 = 0.0;
  for (int i = 0; i < n; ++i) {
    size[i] = g.sample_size(rng);
    mass[i] = size[i] * size[i] * size[i];  // mass ~ size^3 for similar shapes
    d3 += mass[i];
    ASSERT_GE(size[i], g.sieve().front());
    ASSERT_LE(size[i], g.sieve().back());
  }
  const auto passing = passing_by_mass(g.sieve(), size, mass);
  for (std::size_t k = 0; k < passing.size(); ++k) EXPECT_NEAR(passing[k], g.passing()[k], 0.006);
  // Mid-interval points too (the within-interval law is exact, not just the sieves).
  const std::vector<double> mid{0.027, 0.035, 0.045, 0.056};
  const auto pm = passing_by_mass(mid, size, mass);
  for (std::size_t k = 0; k < mid.size(); ++k) EXPECT_NEAR(pm[k], g.passing_at(mid[k]), 0.006);
  EXPECT_NEAR(d3 / n / g.mean_size_cubed(), 1.0, 0.01);
}

TEST(Gradation, ShapeStatisticsMeans) {
  const ShapeStatistics s;
  ShapeRandom rng(4);
  double ea = 0.0, fb = 0.0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d d = s.sample_dimensions(0.04, rng);
    EXPECT_EQ(d.y(), 0.04);
    EXPECT_GE(d.x(), d.y());
    EXPECT_LE(d.z(), d.y());
    ea += d.y() / d.x();
    fb += d.z() / d.y();
  }
  EXPECT_NEAR(ea / n, s.elongation_mean, 0.004);
  EXPECT_NEAR(fb / n, s.flatness_mean, 0.004);
}

TEST(Gradation, RejectsBadTables) {
  EXPECT_THROW(SieveGradation("x", {0.02, 0.01}, {0.0, 1.0}), std::invalid_argument);
  EXPECT_THROW(SieveGradation("x", {0.01, 0.02}, {0.0, 100.0}), std::invalid_argument);
  EXPECT_THROW(SieveGradation("x", {0.01, 0.02}, {0.1, 1.0}), std::invalid_argument);
  EXPECT_THROW(SieveGradation("x", {0.01, 0.02, 0.03}, {0.0, 0.6, 0.5}), std::invalid_argument);
}
