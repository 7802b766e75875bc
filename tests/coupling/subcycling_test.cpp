// Subcycling driver on textbook stand-ins for both sides (stand_ins.hpp):
// energy of an undamped impact through the interface, statics of a resting
// sphere, and the order of operations.
#include "trackbed/coupling/subcycling.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "stand_ins.hpp"

namespace {

using trackbed::coupling::FeSurfaceBoundary;
using trackbed::coupling::FeSurfaceBoundaryOptions;
using trackbed::coupling::SubcyclingDriver;
using trackbed::coupling::SubcyclingOptions;
using trackbed::coupling::testing::HertzSphereDem;
using trackbed::coupling::testing::PlateSurface;
using trackbed::coupling::testing::WinklerPlate;

/// Subcycling options with a given ratio K and DEM step dt [s].
SubcyclingOptions fixed_ratio(int substeps, double dt) {
  SubcyclingOptions o;
  o.substeps = substeps;
  o.dem_time_step = dt;
  return o;
}

// Ballast stone sized sphere (DESIGN.md §6): R = 17.5 mm, rho = 2545 kg/m3,
// E = 5e9 Pa, v = 0.22 on a face of the same material: E* = E / (2 (1 - v^2)).
constexpr double kR = 0.0175;
const double kMass = 4.0 / 3.0 * std::numbers::pi * kR * kR * kR * 2545.0;
const double kKn = 4.0 / 3.0 * 5e9 / (2.0 * (1.0 - 0.22 * 0.22)) * std::sqrt(kR);

struct DropResult {
  double max_energy_error = 0.0;  // max |E - E0| / E0 over the run
  double final_energy_error = 0.0;
  double work_mismatch = 0.0;  // |W_dem - W_fe| / E0
  double peak_force = 0.0;
};

// Sphere at v0 = 0.5 m/s touching a 2 x 2 patch of springs-on-nodes at an
// arbitrary point; run through the impact and 1.5 contact durations beyond.
DropResult drop(
    int substeps, double dt_dem, double duration,
    trackbed::coupling::FeLoadSampling sampling = trackbed::coupling::FeLoadSampling::Trapezoidal,
    trackbed::coupling::FaceMotion motion = trackbed::coupling::FaceMotion::Predicted) {
  PlateSurface plate(2, 2, 0.0, 0.0, 0.125, 0.12);
  const bool hold = sampling == trackbed::coupling::FeLoadSampling::HeldConstant;
  WinklerPlate fe(plate, 0.01, 1.0e6, 0.0, hold);
  FeSurfaceBoundaryOptions opt;
  opt.fe_load = sampling;
  opt.motion = motion;
  FeSurfaceBoundary iface(plate, opt);
  const double v0 = 0.5;
  HertzSphereDem dem(iface, kR, kMass, kKn, {0.041, 0.071, kR}, {0.0, 0.0, -v0}, 9.81);
  SubcyclingDriver driver(dem, fe, iface, fixed_ratio(substeps, dt_dem));
  const double e_kin0 = 0.5 * kMass * v0 * v0;
  const double e0 = dem.mechanical_energy() + fe.mechanical_energy();
  DropResult r;
  while (driver.time() < duration) {
    driver.step();
    const double e = dem.mechanical_energy() + fe.mechanical_energy();
    r.max_energy_error = std::max(r.max_energy_error, std::abs(e - e0) / e_kin0);
    r.final_energy_error = std::abs(e - e0) / e_kin0;
    r.peak_force = std::max(r.peak_force, dem.contact_force());
  }
  r.work_mismatch = std::abs(driver.interface_work_dem() - driver.interface_work_fe()) / e_kin0;
  return r;
}

// Hertz contact duration of the rigid-plane impact: 3.2145 (m / Kn)^(2/5) v^(-1/5).
const double kContact = 3.2145 * std::pow(kMass / kKn, 0.4) * std::pow(0.5, -0.2);

TEST(SubcyclingDriver, UndampedImpactConservesEnergyForK1AndK40) {
  const double dt = kContact / 2000.0;  // the FE step (K dt) is short against the contact
  const double duration = 2.5 * kContact;
  const DropResult k1 = drop(1, dt, duration);
  const DropResult k40 = drop(40, dt, duration);
  EXPECT_LT(k1.max_energy_error, 0.02);
  EXPECT_LT(k40.max_energy_error, 0.02);
  EXPECT_GT(k1.peak_force, 100.0);  // it did hit
  // When the FE step approaches the contact duration the staggered load lags:
  // the error grows with it (shown, not hidden).
  const DropResult k400 = drop(400, dt, duration);
  EXPECT_GT(k400.max_energy_error, 2.0 * k40.max_energy_error);
  // Predicted faces are second order: err <= c0 dt / t_c + c2 (K dt / t_c)^2
  // (substep_limit.hpp, c2 = 6 on FE blocks). At K = 400 (dt_FE = t_c / 5)
  // it errs 27 % on these light springs (measured), beyond the 0.24 the FE
  // blocks' constant gives: bounded by 0.35, and above 10 % (the K = 40 error
  // is 0.3 %).
  EXPECT_GT(k400.max_energy_error, 0.1);
  EXPECT_LT(k400.max_energy_error, 0.35);
  EXPECT_GT(k40.max_energy_error, k1.max_energy_error);
  // An FE integrator that holds the load over its step, fed the plain
  // average, moves exactly the same way.
  const DropResult held = drop(40, dt, duration, trackbed::coupling::FeLoadSampling::HeldConstant);
  EXPECT_NEAR(held.max_energy_error, k40.max_energy_error, 1e-9);
  // Faces held within the FE step (the default, robust on real FE blocks, see
  // coupled_engines_test.cpp) are first order in dt_FE: on this bed of light,
  // stiff nodes (period ~ the contact duration) they err far more.
  const DropResult held_faces =
      drop(40, dt, duration, trackbed::coupling::FeLoadSampling::Trapezoidal,
           trackbed::coupling::FaceMotion::Held);
  EXPECT_GT(held_faces.max_energy_error, k40.max_energy_error);
  const DropResult held_faces20 =
      drop(20, dt, duration, trackbed::coupling::FeLoadSampling::Trapezoidal,
           trackbed::coupling::FaceMotion::Held);
  const DropResult held_faces10 =
      drop(10, dt, duration, trackbed::coupling::FeLoadSampling::Trapezoidal,
           trackbed::coupling::FaceMotion::Held);
  // Held faces are first order in dt_FE (substep_limit.hpp): doubling K
  // about doubles the error (measured x2.4 from K = 10 to 20, x2.7 from 20 to
  // 40, growing as dt_FE nears the nodes' period). The constant of
  // err <= c1 K dt / t_c is 1 on FE blocks; on these springs, nodes of a sixth
  // of the sphere's mass, it is 4.7-7.6: bound by c1 = 8 (15 % at K = 40).
  EXPECT_GT(held_faces20.max_energy_error, 1.5 * held_faces10.max_energy_error);
  EXPECT_LT(held_faces20.max_energy_error, 3.0 * held_faces10.max_energy_error);
  EXPECT_GT(held_faces.max_energy_error, 1.5 * held_faces20.max_energy_error);
  EXPECT_LT(held_faces.max_energy_error, 3.0 * held_faces20.max_energy_error);
  for (const auto& [k, r] :
       {std::pair{10, held_faces10}, std::pair{20, held_faces20}, std::pair{40, held_faces}}) {
    EXPECT_LT(r.max_energy_error, 8.0 * k * dt / kContact) << "K = " << k;
  }
  std::printf("stand-in bed, held faces K=10 %.3e K=20 %.3e K=40: %.3e\n",
              held_faces10.max_energy_error, held_faces20.max_energy_error,
              held_faces.max_energy_error);
  // The FE-leads variant (faces interpolated between FE states, load one FE
  // step late) pumps energy into stiff contacts with light nodes: K = 40 is
  // already far off. Kept as an option, not as the default, for this reason.
  const DropResult lagged = drop(40, dt, duration, trackbed::coupling::FeLoadSampling::Trapezoidal,
                                 trackbed::coupling::FaceMotion::Interpolated);
  EXPECT_GT(lagged.max_energy_error, 0.1);
  RecordProperty("energy_error_K1", std::to_string(k1.max_energy_error));
  RecordProperty("energy_error_K40", std::to_string(k40.max_energy_error));
  RecordProperty("energy_error_K400", std::to_string(k400.max_energy_error));
  std::printf(
      "energy error K=1 %.3e  K=40 %.3e  K=400 %.3e (dt_FE/t_c = %.3f)  interpolated K=40 "
      "%.3e\n",
      k1.max_energy_error, k40.max_energy_error, k400.max_energy_error, 400 * dt / kContact,
      lagged.max_energy_error);
}

// A damped (frictionless) sphere settles on the spring bed: the handed-off nodal forces sum
// to its weight, the springs carry it, within 0.1%, wherever it sits.
TEST(SubcyclingDriver, RestingSphereReactionEqualsWeight) {
  for (const auto& pos : {Eigen::Vector2d(0.041, 0.071), Eigen::Vector2d(0.0625, 0.06),
                          Eigen::Vector2d(0.03125, 0.06), Eigen::Vector2d(0.09, 0.013)}) {
    PlateSurface plate(2, 2, 0.0, 0.0, 0.125, 0.12);
    const double k = 1.0e6, m = 0.01;
    WinklerPlate fe(plate, m, k, 2.0 * std::sqrt(k * m));  // critically damped nodes
    FeSurfaceBoundaryOptions opt;
    opt.motion = trackbed::coupling::FaceMotion::Predicted;  // smooth bed: second order
    FeSurfaceBoundary iface(plate, opt);
    HertzSphereDem dem(iface, kR, kMass, kKn, {pos.x(), pos.y(), kR}, Eigen::Vector3d::Zero(), 9.81,
                       50.0);
    SubcyclingDriver driver(dem, fe, iface, fixed_ratio(40, kContact / 500.0));
    driver.run_until(0.05);
    const double w = kMass * 9.81;
    const auto& last = driver.last_step();
    EXPECT_NEAR(last.applied.force.z(), -w, 1e-3 * w);
    // The loaded face of independent springs deforms: its slope at the contact
    // is ~ nodal displacement / half face ~ (w / 3k) / 0.03 m ~ 1e-5, and the
    // normal force tilts with it.
    EXPECT_NEAR(last.applied.force.head<2>().norm(), 0.0, 1e-4 * w);
    double spring = 0.0;
    for (const auto& u : plate.u()) spring += -k * u.z();
    EXPECT_NEAR(spring, w, 1e-3 * w);
    // Moment about the origin of the weight acting at the contact point.
    const Eigen::Vector3d m_ref =
        Eigen::Vector3d(pos.x(), pos.y(), 0.0).cross(Eigen::Vector3d(0.0, 0.0, -w));
    EXPECT_LE((last.applied.moment.head<2>() - m_ref.head<2>()).norm(), 2e-3 * w * pos.norm());
  }
}

// Regression (issue 18, found by the soak test): the driver kept every
// step's report, so its memory and its checkpoint grew with the run (the
// tiny track: +0.2 MB of checkpoint over 6 cycles). Now its saved state has
// the same size after 10 and after 1,000 steps, counts the steps, and a
// driver restored from it continues with the same count and totals.
TEST(SubcyclingDriver, StateDoesNotGrowWithTheRun) {
  PlateSurface plate(2, 2, 0.0, 0.0, 0.125, 0.12);
  WinklerPlate fe(plate, 0.01, 1e6, 2.0 * std::sqrt(1e6 * 0.01));
  FeSurfaceBoundary iface(plate);
  HertzSphereDem dem(iface, kR, kMass, kKn, {0.06, 0.06, kR}, Eigen::Vector3d::Zero(), 9.81);
  SubcyclingDriver driver(dem, fe, iface, fixed_ratio(10, kContact / 500.0));
  auto state = [&] {
    std::ostringstream out;
    driver.save(out);
    return out.str();
  };
  for (int i = 0; i < 10; ++i) driver.step();
  const std::size_t early = state().size();
  for (int i = 0; i < 990; ++i) driver.step();
  const std::string late = state();
  EXPECT_EQ(late.size(), early);
  EXPECT_EQ(driver.step_count(), 1000);
  EXPECT_EQ(driver.last_step().time, driver.time());
  PlateSurface plate2(2, 2, 0.0, 0.0, 0.125, 0.12);
  WinklerPlate fe2(plate2, 0.01, 1e6, 2.0 * std::sqrt(1e6 * 0.01));
  FeSurfaceBoundary iface2(plate2);
  HertzSphereDem dem2(iface2, kR, kMass, kKn, {0.06, 0.06, kR}, Eigen::Vector3d::Zero(), 9.81);
  SubcyclingDriver again(dem2, fe2, iface2, fixed_ratio(10, kContact / 500.0));
  std::istringstream in(late);
  again.load(in);
  EXPECT_EQ(again.step_count(), 1000);
  EXPECT_EQ(again.interface_work_dem(), driver.interface_work_dem());
  EXPECT_EQ(again.interface_work_fe(), driver.interface_work_fe());
  EXPECT_EQ(again.last_step().time, driver.last_step().time);
}

TEST(SubcyclingDriver, RejectsBadSettings) {
  PlateSurface plate(1, 1, 0.0, 0.0, 0.1, 0.1);
  WinklerPlate fe(plate, 0.01, 1e6);
  FeSurfaceBoundary iface(plate);
  HertzSphereDem dem(iface, kR, kMass, kKn, {0.05, 0.05, 0.1}, Eigen::Vector3d::Zero());
  EXPECT_THROW(SubcyclingDriver(dem, fe, iface, fixed_ratio(0, 1e-6)), std::invalid_argument);
  EXPECT_THROW(SubcyclingDriver(dem, fe, iface, fixed_ratio(40, 0.0)), std::invalid_argument);
  fe.advance(1e-6);  // FE ahead of the DEM and of the interface's FE state
  EXPECT_THROW(SubcyclingDriver(dem, fe, iface, fixed_ratio(40, 1e-7)), std::invalid_argument);
}

}  // namespace
