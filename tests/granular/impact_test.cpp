// Binary impacts against Hertz theory and the restitution calibration (DESIGN.md §3.2).
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <numbers>

#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/walls.hpp"

using namespace trackbed::granular;

namespace {

constexpr double kR = 0.01;  // sphere radius [m]

EngineSettings frictionless_elastic() {
  EngineSettings s;
  s.gravity.setZero();
  s.contact.damping = DampingModel::None;
  s.contact.tangential = TangentialModel::None;
  return s;
}

struct ImpactResult {
  double duration = 0, peak_overlap = 0, peak_force = 0, rebound = 0;
};

// Two equal spheres approach at relative speed v along x; returns the measured impact.
ImpactResult two_sphere_impact(EngineSettings s, const Material& m, double v, double dt) {
  Engine eng(s);
  eng.add_material(m);
  const int t = eng.add_template(ClumpTemplate::sphere(kR, m.density));
  const double gap0 = 3.0 * v * dt;
  ClumpInit a, b;
  a.position = Eigen::Vector3d(-kR - 0.5 * gap0, 0, 0);
  a.velocity = Eigen::Vector3d(0.5 * v, 0, 0);
  b.position = Eigen::Vector3d(kR + 0.5 * gap0, 0, 0);
  b.velocity = Eigen::Vector3d(-0.5 * v, 0, 0);
  eng.add_clump(t, a);
  eng.add_clump(t, b);
  eng.set_time_step(dt);
  ImpactResult r;
  double prev_overlap = -gap0, prev_time = 0.0, t_start = -1.0;
  for (int k = 0; k < 2000000; ++k) {
    eng.step();
    const double d = (eng.clump_positions()[1] - eng.clump_positions()[0]).norm();
    const double overlap = 2 * kR - d;
    const double time = eng.time();
    if (overlap > 0 && prev_overlap <= 0)
      t_start = prev_time + (time - prev_time) * (-prev_overlap) / (overlap - prev_overlap);
    if (overlap <= 0 && prev_overlap > 0) {
      const double t_end = prev_time + (time - prev_time) * prev_overlap / (prev_overlap - overlap);
      r.duration = t_end - t_start;
      break;
    }
    r.peak_overlap = std::max(r.peak_overlap, overlap);
    for (const auto& c : eng.contacts()) r.peak_force = std::max(r.peak_force, c.force.norm());
    prev_overlap = overlap;
    prev_time = time;
  }
  eng.step(3);
  r.rebound = (eng.clump_velocities()[1] - eng.clump_velocities()[0]).x();
  return r;
}

// Sphere hits a plane at normal speed v; returns the rebound speed.
double sphere_plane_rebound(EngineSettings s, const Material& m, double v, double dt = 0.0) {
  Engine eng(s);
  eng.add_material(m);
  const int t = eng.add_template(ClumpTemplate::sphere(kR, m.density));
  ClumpInit a;
  a.position = Eigen::Vector3d(0, 0, kR + 1e-6);
  a.velocity = Eigen::Vector3d(0, 0, -v);
  eng.add_clump(t, a);
  eng.add_boundary(
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0));
  if (dt > 0.0) eng.set_time_step(dt);
  for (int k = 0; k < 100000 &&
                  !(eng.clump_positions()[0].z() > kR + 2e-6 && eng.clump_velocities()[0].z() > 0);
       ++k)
    eng.step();
  return eng.clump_velocities()[0].z();
}

}  // namespace

TEST(HertzImpact, ElasticTwoSphereImpactMatchesTheory) {
  const Material m;
  const double v = 1.0;
  const double estar = m.youngs_modulus / (2 * (1 - m.poisson_ratio * m.poisson_ratio));
  const double rstar = kR / 2, mass = 4.0 / 3.0 * std::numbers::pi * kR * kR * kR * m.density,
               mstar = mass / 2;
  const double kn = 4.0 / 3.0 * estar * std::sqrt(rstar);
  const double delta = std::pow(5.0 * mstar * v * v / (4.0 * kn), 0.4);
  const double fmax = kn * std::pow(delta, 1.5);
  // t_c = (2 delta / v) * int_0^1 du / sqrt(1 - u^(5/2)) = (2 delta / v) (2/5) B(2/5, 1/2).
  const double beta = std::tgamma(0.4) * std::tgamma(0.5) / std::tgamma(0.9);
  const double tc = 2.0 * delta / v * 0.4 * beta;
  const ImpactResult r = two_sphere_impact(frictionless_elastic(), m, v, tc / 2000.0);
  EXPECT_NEAR(r.duration, tc, 0.01 * tc);
  EXPECT_NEAR(r.peak_overlap, delta, 0.01 * delta);
  EXPECT_NEAR(r.peak_force, fmax, 0.01 * fmax);
  EXPECT_NEAR(r.rebound, v, 1e-3 * v);
  // Tighter than asked: the discretisation error at 2000 steps per contact is tiny.
  EXPECT_NEAR(r.duration, tc, 2e-3 * tc);
}

TEST(HertzImpact, ElasticReboundAtTheDefaultTimeStep) {
  // At dt = 0.2 t_max (about 20 steps per contact) velocity Verlet still returns the speed.
  Engine probe(frictionless_elastic());
  const Material m;
  probe.add_material(m);
  const int t = probe.add_template(ClumpTemplate::sphere(kR, m.density));
  probe.add_clump(t, {});
  const ImpactResult r =
      two_sphere_impact(frictionless_elastic(), m, 1.0, probe.estimate_time_step());
  EXPECT_NEAR(r.rebound, 1.0, 1e-3);
}

TEST(Restitution, CalibratedDampingReproducesRestitution) {
  for (double e : {0.3, 0.5, 0.8}) {
    Material m;
    m.restitution = e;
    EngineSettings s = frictionless_elastic();
    s.contact.damping = DampingModel::Viscoelastic;
    s.contact.reference_impact_speed = 1.0;
    Engine probe(s);
    probe.add_material(m);
    probe.add_clump(probe.add_template(ClumpTemplate::sphere(kR, m.density)), {});
    const double dt = probe.estimate_time_step();
    const ImpactResult r = two_sphere_impact(s, m, 1.0, dt);
    EXPECT_NEAR(r.rebound / 1.0, e, 0.02 * e) << "sphere-sphere, e = " << e;
    const double vp = sphere_plane_rebound(s, m, 1.0);
    EXPECT_NEAR(vp / 1.0, e, 0.02 * e) << "sphere-plane, e = " << e;
  }
}

TEST(Restitution, LinearSpringDashpotAndMassVelocityHertz) {
  for (double e : {0.3, 0.5, 0.8}) {
    Material m;
    m.restitution = e;
    EngineSettings s = frictionless_elastic();
    s.contact.normal = NormalModel::Hooke;
    s.contact.damping = DampingModel::MassVelocity;
    s.contact.normal_stiffness = 3e7;
    const double mass = 4.0 / 3.0 * std::numbers::pi * kR * kR * kR * m.density;
    // Contact duration of the linear law is about pi sqrt(m*/kn); resolve it with 100 steps.
    const double period = std::numbers::pi * std::sqrt(mass / 2 / 3e7);
    EXPECT_NEAR(two_sphere_impact(s, m, 1.0, period / 100).rebound, e, 0.02 * e)
        << "Hooke, e = " << e;
    EXPECT_NEAR(sphere_plane_rebound(s, m, 0.5, period / 100) / 0.5, e, 0.02 * e)
        << "Hooke plane, e = " << e;
    s = frictionless_elastic();
    s.contact.damping = DampingModel::MassVelocity;
    // Speed-independent: check at a speed far from any reference.
    EXPECT_NEAR(sphere_plane_rebound(s, m, 0.2, 1e-6) / 0.2, e, 0.02 * e)
        << "Hertz mass-velocity, e = " << e;
  }
}

namespace {
struct Oblique {
  double dvt, dw, jn_over_m;
};
// Sphere hits the plane z = 0 with normal speed vn and tangential speed vt (along x).
Oblique oblique_impact(double vn, double vt, double mu, double e) {
  Material m;
  m.friction = mu;
  m.restitution = e;
  EngineSettings s;
  s.gravity.setZero();
  s.contact.reference_impact_speed = vn;
  Engine eng(s);
  eng.add_material(m);
  const int t = eng.add_template(ClumpTemplate::sphere(kR, m.density));
  ClumpInit a;
  a.position = Eigen::Vector3d(0, 0, kR + 1e-7);
  a.velocity = Eigen::Vector3d(vt, 0, -vn);
  eng.add_clump(t, a);
  eng.add_boundary(
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0));
  eng.set_time_step(eng.estimate_time_step() / 10);
  while (!(eng.clump_positions()[0].z() > kR + 1e-6 && eng.clump_velocities()[0].z() > 0))
    eng.step();
  const auto st = eng.clump_state(0);
  return {st.velocity.x() - vt, st.angular_velocity.y(), st.velocity.z() + vn};
}
}  // namespace

TEST(ObliqueImpact, GrossSlidingFollowsImpulseMomentum) {
  const double vn = 1.0, vt = 3.0, mu = 0.3;
  for (double e : {1.0, 0.5}) {
    const Oblique o = oblique_impact(vn, vt, mu, e);
    // Friction impulse mu Jn against the sliding direction; spin from the same impulse.
    const double dvt = -mu * o.jn_over_m;
    const double dw = 2.5 * mu * o.jn_over_m / kR;
    EXPECT_NEAR(o.jn_over_m, (1 + e) * vn, 0.02 * (1 + e) * vn) << "e = " << e;
    EXPECT_NEAR(o.dvt, dvt, 0.02 * std::abs(dvt)) << "e = " << e;
    EXPECT_NEAR(o.dw, dw, 0.02 * dw) << "e = " << e;
  }
}

TEST(ObliqueImpact, SticksForSmallTangentialSpeed) {
  // vt / ((1+e) vn mu) well below 7/2: the contact point sticks for part of the impact,
  // so the tangential impulse stays below mu Jn, while angular momentum about the
  // contact point is conserved: R dw / dvt = -m R^2 / I = -5/2.
  const double vn = 1.0, vt = 0.2, mu = 0.5;
  const Oblique o = oblique_impact(vn, vt, mu, 0.5);
  EXPECT_LT(std::abs(o.dvt), 0.9 * mu * o.jn_over_m);
  EXPECT_NEAR(kR * o.dw / o.dvt, -2.5, 0.01 * 2.5);
}

// At the default time step (EngineSettings::time_step_fraction = 0.2 of the Rayleigh
// step, eqs. (7)-(8): about 23 steps per contact here) against Hertz's closed form,
// with tolerances from velocity Verlet's known error at that step. Take the linear
// oscillator of the contact's stiffest point, the peak: k = dF/dxn = (3/2) Kn delta^(1/2),
// w_p = sqrt(k / m*), and h the step:
// - duration: velocity Verlet's discrete frequency obeys sin(w~ h/2) = w h/2, so the
//   half-period comes out short by (w h)^2/24 (to leading order); the Hertz contact is
//   softer than its peak everywhere else, so |error| <= (w_p h)^2/24 (measured:
//   (w_p h)^2/30.5, and a quarter of it at h/2: second order);
// - peak overlap: Verlet's amplitude overshoots by (w h)^2/8 (its shadow energy), and
//   sampling at the steps misses the peak by at most xn''(h/2)^2/2, (w_x h)^2/8 with
//   w_x^2 = Kn delta^(1/2)/m* = w_p^2/1.5; opposite signs, each <= (w_p h)^2/8;
// - peak force: Kn xn^(3/2) of the sampled overlap, 3/2 of its relative error.
// With (w_p h)^2 = 0.032 these are 0.13 %, 0.39 % and 0.59 %; a wrong stiffness
// (Kn without its 4/3, R instead of R*, E instead of E*) is 11 % to 32 % off.
TEST(HertzImpact, PeakForceAndDurationAtTheDefaultTimeStep) {
  const Material m;
  const double v = 1.0;
  const double estar = m.youngs_modulus / (2 * (1 - m.poisson_ratio * m.poisson_ratio));
  const double rstar = kR / 2, mass = 4.0 / 3.0 * std::numbers::pi * kR * kR * kR * m.density,
               mstar = mass / 2;
  const double kn = 4.0 / 3.0 * estar * std::sqrt(rstar);
  const double delta = std::pow(5.0 * mstar * v * v / (4.0 * kn), 0.4);
  const double fmax = kn * std::pow(delta, 1.5);
  const double beta = std::tgamma(0.4) * std::tgamma(0.5) / std::tgamma(0.9);
  const double tc = 2.0 * delta / v * 0.4 * beta;
  Engine probe(frictionless_elastic());
  EXPECT_EQ(probe.settings().time_step_fraction, 0.2);  // the default
  probe.add_material(m);
  probe.add_clump(probe.add_template(ClumpTemplate::sphere(kR, m.density)), {});
  const double h = probe.estimate_time_step();
  const double wh2 = 1.5 * kn * std::sqrt(delta) / mstar * h * h;  // (w_p h)^2
  EXPECT_GT(tc / h, 15.0);  // the bounds are leading-order terms: w_p h < 0.3
  EXPECT_LT(tc / h, 30.0);  // ... and the step is the coarse default, not a fine one
  const double tol_duration = wh2 / 24, tol_overlap = wh2 / 8, tol_force = 1.5 * wh2 / 8;
  // The bounds are far below a wrong stiffness's error: Kn without its 4/3 moves the
  // peak force by (3/4)^(2/5) - 1 = -11 % and the duration by (4/3)^(2/5) - 1 = +12 %.
  EXPECT_LT(tol_force, 0.1 * (1 - std::pow(0.75, 0.4)));
  EXPECT_LT(tol_duration, 0.1 * (std::pow(4.0 / 3.0, 0.4) - 1));
  const ImpactResult r = two_sphere_impact(frictionless_elastic(), m, v, h);
  std::printf("default step (tc/h = %.1f): duration %+.2e, peak overlap %+.2e, peak force %+.2e\n",
              tc / h, r.duration / tc - 1, r.peak_overlap / delta - 1, r.peak_force / fmax - 1);
  EXPECT_NEAR(r.duration, tc, tol_duration * tc);
  EXPECT_NEAR(r.peak_overlap, delta, tol_overlap * delta);
  EXPECT_NEAR(r.peak_force, fmax, tol_force * fmax);
  EXPECT_NEAR(r.rebound, v, 1e-3 * v);
  // Second order: the duration's error at h/2 is a quarter of that at h (measured 0.246).
  const ImpactResult half = two_sphere_impact(frictionless_elastic(), m, v, h / 2);
  const double ratio = (half.duration - tc) / (r.duration - tc);
  EXPECT_GT(ratio, 0.2);
  EXPECT_LT(ratio, 0.3);
}
