// The interface contact time and the subcycling ratio it allows
// (substep_limit.hpp): Hertz's duration against the integrated impact, and
// the limit against its own error model.
#include "trackbed/coupling/substep_limit.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace {

namespace cp = trackbed::coupling;

// A ballast sphere (DESIGN.md §6) on an embankment-like face.
cp::InterfaceContact ballast_on_soil() {
  cp::InterfaceContact c;
  c.sphere_radius = 0.0175;
  c.sphere_mass = 4.0 / 3.0 * std::numbers::pi * std::pow(0.0175, 3) * 2545.0;
  c.sphere_youngs_modulus = 5e9;
  c.sphere_poisson_ratio = 0.22;
  c.face_youngs_modulus = 5e7;
  c.face_poisson_ratio = 0.3;
  c.impact_velocity = 0.5;
  return c;
}

// The duration of m delta'' = -kn delta^(3/2) from delta = 0 at v, by RK4
// with 2e5 steps over the contact, the end found by linear interpolation.
double integrated_duration(const cp::InterfaceContact& c) {
  const double es =
      1.0 / ((1.0 - c.sphere_poisson_ratio * c.sphere_poisson_ratio) / c.sphere_youngs_modulus +
             (1.0 - c.face_poisson_ratio * c.face_poisson_ratio) / c.face_youngs_modulus);
  const double kn = 4.0 / 3.0 * es * std::sqrt(c.sphere_radius);
  auto acc = [&](double d) { return d > 0.0 ? -kn * std::pow(d, 1.5) / c.sphere_mass : 0.0; };
  const double guess = 3.2 * std::pow(c.sphere_mass / kn, 0.4) * std::pow(c.impact_velocity, -0.2);
  const double h = guess / 2e5;
  double d = 0.0, v = c.impact_velocity, t = 0.0;
  for (;;) {
    const double k1d = v, k1v = acc(d);
    const double k2d = v + 0.5 * h * k1v, k2v = acc(d + 0.5 * h * k1d);
    const double k3d = v + 0.5 * h * k2v, k3v = acc(d + 0.5 * h * k2d);
    const double k4d = v + h * k3v, k4v = acc(d + h * k3d);
    const double dn = d + h / 6.0 * (k1d + 2 * k2d + 2 * k3d + k4d);
    const double vn = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
    if (dn < 0.0 && t > 0.0) return t + h * d / (d - dn);
    d = dn;
    v = vn;
    t += h;
  }
}

TEST(SubstepLimit, HertzDurationIsTheIntegratedImpact) {
  for (double e_face : {5e7, 1e9, 5e12}) {
    for (double v : {0.05, 0.5, 5.0}) {
      cp::InterfaceContact c = ballast_on_soil();
      c.face_youngs_modulus = e_face;
      c.impact_velocity = v;
      const double exact = integrated_duration(c);
      EXPECT_NEAR(cp::hertz_contact_duration(c), exact, 1e-4 * exact) << e_face << " " << v;
    }
  }
  // The scaling t_c ~ v^(-1/5) m^(2/5).
  cp::InterfaceContact c = ballast_on_soil();
  const double t0 = cp::hertz_contact_duration(c);
  c.impact_velocity *= 32.0;
  c.sphere_mass *= 32.0;
  EXPECT_NEAR(cp::hertz_contact_duration(c), t0 * 0.5 * 4.0, 1e-12 * t0);
}

// The limit is the largest K within the tolerance of the error model, for
// each face motion; it grows with the contact time and the tolerance.
TEST(SubstepLimit, LargestRatioWithinTheTolerance) {
  const cp::InterfaceContact c = ballast_on_soil();
  const double tc = cp::hertz_contact_duration(c);
  for (const auto motion : {cp::FaceMotion::Held, cp::FaceMotion::Predicted,
                            cp::FaceMotion::Interpolated, cp::FaceMotion::Extrapolated}) {
    for (double dt : {tc / 141.0, tc / 2000.0}) {
      const cp::SubstepLimit l = cp::substep_limit(c, dt, motion, 0.02);
      EXPECT_NEAR(l.contact_duration, tc, 1e-12 * tc);
      EXPECT_NEAR(l.steps_per_contact, tc / dt, 1e-9 * tc / dt);
      EXPECT_TRUE(l.resolved);
      EXPECT_LE(l.energy_error, 0.02);
      EXPECT_EQ(l.energy_error, cp::predicted_impact_energy_error(tc, dt, l.max_substeps, motion));
      EXPECT_GT(cp::predicted_impact_energy_error(tc, dt, l.max_substeps + 1, motion), 0.02);
      EXPECT_GE(cp::substep_limit(c, dt, motion, 0.05).max_substeps, l.max_substeps);
    }
  }
  // Held faces, first order with c1 = 1: K = floor(tol t_c / dt).
  EXPECT_EQ(cp::substep_limit(c, tc / 2000.0, cp::FaceMotion::Held, 0.02).max_substeps, 40);
  EXPECT_EQ(cp::substep_limit(c, tc / 141.0, cp::FaceMotion::Held, 0.02).max_substeps, 2);
  // The second-order predictors allow more at the default step.
  EXPECT_GT(cp::substep_limit(c, tc / 141.0, cp::FaceMotion::Extrapolated).max_substeps,
            cp::substep_limit(c, tc / 141.0, cp::FaceMotion::Held).max_substeps);
}

TEST(SubstepLimit, UnresolvedContactAndBadInput) {
  const cp::InterfaceContact c = ballast_on_soil();
  const double tc = cp::hertz_contact_duration(c);
  const cp::SubstepLimit l = cp::substep_limit(c, tc / 10.0, cp::FaceMotion::Held, 0.02);
  EXPECT_FALSE(l.resolved);
  EXPECT_EQ(l.max_substeps, 1);
  EXPECT_THROW((void)cp::substep_limit(c, 0.0, cp::FaceMotion::Held), std::invalid_argument);
  EXPECT_THROW((void)cp::substep_limit(c, 1e-6, cp::FaceMotion::Held, 0.0), std::invalid_argument);
  cp::InterfaceContact bad = c;
  bad.sphere_mass = 0.0;
  EXPECT_THROW((void)cp::hertz_contact_duration(bad), std::invalid_argument);
  bad = c;
  bad.face_poisson_ratio = 1.0;
  EXPECT_THROW((void)cp::hertz_contact_duration(bad), std::invalid_argument);
  EXPECT_FALSE(cp::InterfaceContact{}.known());
  EXPECT_TRUE(c.known());
}

}  // namespace
