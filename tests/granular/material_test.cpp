// Mixing rule and restitution calibrations (DESIGN.md §3.2, eqs. (1), (5)-(6)).
#include "trackbed/granular/material.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

using namespace trackbed::granular;

namespace {
Material ballast() { return Material{}; }
}  // namespace

TEST(MixingRule, IdenticalMaterialsGiveDesignFormulas) {
  const Material m = ballast();
  const PairMaterial p = mix(m, m);
  const double e = m.youngs_modulus, v = m.poisson_ratio, g = e / (2.0 * (1.0 + v));
  EXPECT_NEAR(p.effective_modulus, e / (2.0 * (1.0 - v * v)), 1e-12 * e);
  EXPECT_NEAR(p.effective_shear, g / (2.0 * (2.0 - v)), 1e-12 * g);
  EXPECT_DOUBLE_EQ(p.friction, m.friction);
  EXPECT_DOUBLE_EQ(p.restitution, m.restitution);
}

TEST(MixingRule, GeneralPairIsSymmetricAndUsesComplianceSum) {
  Material a = ballast(), b = ballast();
  b.youngs_modulus = 2e11;
  b.poisson_ratio = 0.3;
  b.friction = 0.2;
  const PairMaterial ab = mix(a, b), ba = mix(b, a);
  EXPECT_DOUBLE_EQ(ab.effective_modulus, ba.effective_modulus);
  EXPECT_DOUBLE_EQ(ab.effective_shear, ba.effective_shear);
  const double expect_e = 1.0 / ((1 - 0.22 * 0.22) / 5e9 + (1 - 0.09) / 2e11);
  EXPECT_NEAR(ab.effective_modulus, expect_e, 1e-12 * expect_e);
  EXPECT_NEAR(ab.friction, std::sqrt(0.5 * 0.2), 1e-15);
}

TEST(MixingRule, WallIsASphereOfInfiniteRadiusAndMass) {
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_DOUBLE_EQ(effective_radius(0.02, inf), 0.02);
  EXPECT_DOUBLE_EQ(effective_radius(inf, 0.02), 0.02);
  EXPECT_DOUBLE_EQ(effective_mass(3.0, inf), 3.0);
  // Limit of the finite formula as the partner grows.
  EXPECT_NEAR(effective_radius(0.02, 1e12), 0.02, 1e-15);
  EXPECT_DOUBLE_EQ(effective_radius(0.02, 0.02), 0.01);
}

TEST(MixingRule, RejectsBadMaterialWithMessage) {
  Material m = ballast();
  m.poisson_ratio = 0.6;
  try {
    m.validate();
    FAIL() << "expected an exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("poisson_ratio"), std::string::npos);
  }
}

TEST(RestitutionCalibration, HertzDampingTimeRoundTrips) {
  const double kn = hertz_normal_stiffness(2.6e9, 0.01), m = 0.02;
  for (double e : {0.3, 0.5, 0.8, 0.95}) {
    const double a = hertz_damping_time(e, 1.0, m, kn);
    EXPECT_GT(a, 0.0);
    EXPECT_NEAR(hertz_restitution(a, 1.0, m, kn), e, 1e-9) << "e = " << e;
  }
  EXPECT_DOUBLE_EQ(hertz_damping_number(1.0), 0.0);
  EXPECT_NEAR(hertz_restitution_from_damping_number(0.0), 1.0, 1e-10);
}

TEST(RestitutionCalibration, HertzRestitutionFallsWithImpactSpeedAtFixedA) {
  // Eq. (1) with a fixed A: c = A v0 / x0 grows like v0^(1/5), so e falls.
  const double kn = hertz_normal_stiffness(2.6e9, 0.01), m = 0.02;
  const double a = hertz_damping_time(0.5, 1.0, m, kn);
  const double e_slow = hertz_restitution(a, 0.1, m, kn),
               e_fast = hertz_restitution(a, 10.0, m, kn);
  EXPECT_GT(e_slow, 0.5);
  EXPECT_LT(e_fast, 0.5);
  // c scales as v^(1/5): check it through the dimensionless number.
  const double x0 = [&](double v) { return std::pow(m * v * v / kn, 0.4); }(10.0);
  EXPECT_NEAR(e_fast, hertz_restitution_from_damping_number(a * 10.0 / x0), 1e-12);
}

TEST(RestitutionCalibration, LinearNoTensionMatchesClosedForm) {
  // Damped oscillator whose force is cut off at zero: the contact ends when x'' = 0,
  // at b t = pi - atan(2 z sqrt(1-z^2) / (1 - 2 z^2)) (Schwager & Poeschel 2007).
  for (double z : {0.05, 0.2, 0.4, 0.6}) {
    const double w = 1.0, a = z * w, b = w * std::sqrt(1 - z * z);
    const double bt = std::numbers::pi - std::atan2(2 * z * std::sqrt(1 - z * z), 1 - 2 * z * z);
    const double t = bt / b;
    const double e = -std::exp(-a * t) * (std::cos(bt) - a / b * std::sin(bt));
    EXPECT_NEAR(linear_restitution(z), e, 1e-7) << "zeta = " << z;
    EXPECT_NEAR(linear_damping_ratio(e), z, 1e-6) << "zeta = " << z;
  }
}

TEST(RestitutionCalibration, HertzMassVelocityRoundTrips) {
  for (double e : {0.3, 0.5, 0.8}) {
    const double z = hertz_mass_velocity_damping_ratio(e);
    EXPECT_NEAR(hertz_mass_velocity_restitution(z), e, 1e-9);
  }
}

TEST(TimeStep, RayleighEstimateEq7) {
  const Material m = ballast();
  const double g = m.shear_modulus();
  const double expect = std::numbers::pi * 0.0175 / (0.163 * 0.22 + 0.8766) * std::sqrt(2545.0 / g);
  EXPECT_NEAR(rayleigh_time_step(m, 0.0175), expect, 1e-15);
  // The benchmark step: 0.2 t_max = 1.343e-5 s.
  EXPECT_NEAR(0.2 * expect, 1.343e-5, 0.001e-5);
}
