// A sphere against a rigid wall (Material::rigid) against the Hertz closed form, and
// the calibration speed as a material's property (DESIGN.md §3.2, eqs. (1), (5), (23),
// (24); contact_model.hpp's mixing rule).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>

#include "trackbed/granular/contact_model.hpp"
#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/material.hpp"
#include "trackbed/granular/walls.hpp"

using namespace trackbed::granular;

namespace {

constexpr double kR = 0.01;  // sphere radius [m]

struct Drop {
  double duration = 0.0;       // contact duration [s]
  double peak_overlap = 0.0;   // [m]
  double rebound = 0.0;        // rebound speed [m/s]
  double max_law_error = 0.0;  // max |F - Kn xn^1.5| / F over the steps in contact
};

// A sphere of `stone` hits the plane z = 0 of `wall` at normal speed v, no gravity;
// dt = the undamped contact duration / 2000 (tc_estimate). `kn` is the Hertz stiffness
// the force-overlap law is checked against (undamped runs only).
Drop drop(EngineSettings s, const Material& stone, const Material& wall, double v,
          double tc_estimate, double kn) {
  s.gravity.setZero();
  Engine eng(s);
  eng.add_material(stone);
  const int wm = eng.add_material(wall);
  const int t = eng.add_template(ClumpTemplate::sphere(kR, stone.density, 0));
  const double dt = tc_estimate / 2000.0;
  ClumpInit a;
  a.position = Eigen::Vector3d(0, 0, kR + 3.0 * v * dt);
  a.velocity = Eigen::Vector3d(0, 0, -v);
  eng.add_clump(t, a);
  eng.add_boundary(
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), wm));
  eng.set_time_step(dt);
  Drop r;
  double prev_overlap = -3.0 * v * dt, prev_time = 0.0, t_start = -1.0;
  for (int k = 0; k < 100000; ++k) {
    eng.step();
    const double overlap = kR - eng.clump_positions()[0].z();
    const double time = eng.time();
    if (overlap > 0 && prev_overlap <= 0)
      t_start = prev_time + (time - prev_time) * (-prev_overlap) / (overlap - prev_overlap);
    if (overlap <= 0 && prev_overlap > 0) {
      r.duration =
          prev_time + (time - prev_time) * prev_overlap / (prev_overlap - overlap) - t_start;
      break;
    }
    r.peak_overlap = std::max(r.peak_overlap, overlap);
    if (kn > 0.0)
      for (const ContactRecord& c : eng.contacts()) {
        const double f = c.force.norm(), law = kn * std::pow(c.overlap, 1.5);
        r.max_law_error = std::max(r.max_law_error, std::abs(f - law) / law);
      }
    prev_overlap = overlap;
    prev_time = time;
  }
  eng.step(3);
  r.rebound = eng.clump_velocities()[0].z();
  return r;
}

double sphere_mass(const Material& m) {
  return 4.0 / 3.0 * std::numbers::pi * kR * kR * kR * m.density;
}

}  // namespace

TEST(RigidMaterial, PairTakesTheSpheresElasticPropertiesAlone) {
  const Material stone;  // E = 5 GPa, nu = 0.22, mu = 0.5, e = 0.5
  const Material wall = Material::rigid(0.3, 0.8);
  EXPECT_TRUE(wall.is_rigid());
  EXPECT_FALSE(stone.is_rigid());
  EXPECT_NO_THROW(wall.validate());
  const double nu = stone.poisson_ratio;
  // Hertz against a rigid counterface: 1/E* = (1 - nu^2)/E, 1/G* = (2 - nu)/G.
  const PairMaterial p = mix(stone, wall);
  EXPECT_DOUBLE_EQ(p.effective_modulus, stone.youngs_modulus / (1 - nu * nu));
  EXPECT_DOUBLE_EQ(p.effective_shear, stone.shear_modulus() / (2 - nu));
  // Friction and restitution still mix by geometric means.
  EXPECT_DOUBLE_EQ(p.friction, std::sqrt(0.5 * 0.3));
  EXPECT_DOUBLE_EQ(p.restitution, std::sqrt(0.5 * 0.8));
  // The contact model's parts take the same values.
  const PairConstants pc = pair_constants(stone, wall, ContactModel{});
  EXPECT_EQ(pc.normal.effective_modulus, p.effective_modulus);
  EXPECT_EQ(pc.tangential.effective_shear, p.effective_shear);
  EXPECT_EQ(pc.tangential.friction, p.friction);
  EXPECT_EQ(pc.damping.hertz_damping_number, hertz_damping_number(p.restitution));
  // A wall of the stone's own material halves E*: the idiom is not a no-op.
  EXPECT_DOUBLE_EQ(mix(stone, stone).effective_modulus, 0.5 * p.effective_modulus);
}

// Undamped, frictionless: the force follows Kn xn^(3/2) with Kn = (4/3) E/(1-nu^2) sqrt(R)
// at every step (the same arithmetic, to rounding: 1e-12; a wall of the stone's own
// material is off by a factor 2), and the contact lasts
//   t_c = 2 (2/5) B(2/5, 1/2) delta / v,  delta = (15 m v^2 / (16 E* sqrt(R)))^(2/5),
// i.e. t_c = 2.868 (m^2 / (R E*^2 v))^(1/5), the textbook 2.87 rounded. The run resolves
// the contact with 2000 steps: t_c and the peak overlap agree to 1e-7 (measured), asserted
// to 1e-4, while the stone's-own-material wall gives a t_c 2^(2/5) = 1.32 times longer.
TEST(RigidMaterial, SphereOnRigidWallMatchesHertzClosedForm) {
  const Material stone;
  const Material wall = Material::rigid(0.0, 1.0);
  EngineSettings s;
  s.contact.damping = DampingModel::None;
  s.contact.tangential = TangentialModel::None;
  const double v = 0.8;
  const double nu = stone.poisson_ratio;
  const double estar = stone.youngs_modulus / (1 - nu * nu);
  const double m = sphere_mass(stone);
  const double kn = 4.0 / 3.0 * estar * std::sqrt(kR);
  const double delta = std::pow(15.0 * m * v * v / (16.0 * estar * std::sqrt(kR)), 0.4);
  const double beta = std::tgamma(0.4) * std::tgamma(0.5) / std::tgamma(0.9);
  const double tc = 2.0 * 0.4 * beta * delta / v;
  const double tc_textbook = 2.87 * std::pow(m * m / (kR * estar * estar * v), 0.2);
  ASSERT_NEAR(tc, tc_textbook, 1e-3 * tc);  // the closed form itself
  const Drop r = drop(s, stone, wall, v, tc, kn);
  std::printf(
      "rigid wall: t_c %.6e s (closed form %.6e, 2.87 form %.6e), peak overlap %.6e m "
      "(%.6e), law error %.1e, rebound %.7f m/s\n",
      r.duration, tc, tc_textbook, r.peak_overlap, delta, r.max_law_error, r.rebound);
  EXPECT_LT(r.max_law_error, 1e-12);
  EXPECT_NEAR(r.duration, tc, 1e-4 * tc);
  EXPECT_NEAR(r.duration, tc_textbook, 2e-3 * tc);
  EXPECT_NEAR(r.peak_overlap, delta, 1e-4 * delta);
  EXPECT_NEAR(r.rebound, v, 1e-4 * v);  // elastic
}

// Calibrated damping on the rigid wall: the pair's e = sqrt(e_stone e_wall) is
// reproduced at the calibration speed, here the stone's own reference_impact_speed
// (4 m/s) and not the engine's (1 m/s). Tolerance 2e-4 (measured 1e-5 at 2000 steps per
// contact); calibrated at the engine's 1 m/s instead, the 4 m/s impact rebounds with an e
// lower by 0.06 (c grows as v^(1/5), eq. (24)), which the second check asserts.
TEST(RigidMaterial, CalibratedRestitutionAtTheMaterialsSpeed) {
  const double v = 4.0;
  Material stone;
  stone.restitution = 0.6;
  const Material wall = Material::rigid(0.0, 0.9);
  const double e = std::sqrt(0.6 * 0.9);
  EngineSettings s;
  s.contact.tangential = TangentialModel::None;
  const double nu = stone.poisson_ratio;
  const double estar = stone.youngs_modulus / (1 - nu * nu);
  const double m = sphere_mass(stone);
  const double tc = 2.87 * std::pow(m * m / (kR * estar * estar * v), 0.2);

  stone.reference_impact_speed = v;
  const Drop at_material_speed = drop(s, stone, wall, v, tc, 0.0);
  EXPECT_NEAR(at_material_speed.rebound / v, e, 2e-4);

  stone.reference_impact_speed = 0.0;  // the engine's 1 m/s
  const Drop at_engine_speed = drop(s, stone, wall, v, tc, 0.0);
  std::printf("e = %.6f; rebound/v calibrated at 4 m/s %.6f, at 1 m/s %.6f\n", e,
              at_material_speed.rebound / v, at_engine_speed.rebound / v);
  EXPECT_LT(at_engine_speed.rebound / v, e - 0.02);

  // The old engine-level setting still works: the same numbers as the material's speed.
  s.contact.reference_impact_speed = v;
  const Drop at_setting = drop(s, stone, wall, v, tc, 0.0);
  EXPECT_EQ(at_setting.rebound, at_material_speed.rebound);
}

TEST(CalibrationSpeed, PairRule) {
  Material a, b;
  EXPECT_EQ(pair_reference_impact_speed(a, b, 1.25), 1.25);  // neither: the engine's, exactly
  a.reference_impact_speed = 2.0;
  EXPECT_EQ(pair_reference_impact_speed(a, b, 1.25), 2.0);  // one: that one
  EXPECT_EQ(pair_reference_impact_speed(b, a, 1.25), 2.0);
  b.reference_impact_speed = 8.0;
  EXPECT_DOUBLE_EQ(pair_reference_impact_speed(a, b, 1.25), 4.0);  // both: geometric mean
  b.reference_impact_speed = 2.0;
  EXPECT_EQ(pair_reference_impact_speed(a, b, 1.25), 2.0);  // equal ones kept exactly
  ContactModel model;
  model.reference_impact_speed = 1.25;
  EXPECT_EQ(pair_constants(Material{}, Material{}, model).damping.reference_impact_speed, 1.25);
  EXPECT_EQ(pair_constants(a, Material{}, model).damping.reference_impact_speed, 2.0);
}

namespace {
// The message of the std::invalid_argument that f throws ("" if none).
template <class F>
std::string message_of(F&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(CalibrationSpeed, BadValuesNameParameterValueAndFix) {
  for (double bad :
       {-1.0, std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN()}) {
    Material m;
    m.reference_impact_speed = bad;
    const std::string what = message_of([&] { m.validate(); });
    EXPECT_NE(what.find("reference_impact_speed = "), std::string::npos) << what;
    EXPECT_NE(what.find("or 0 to use the engine's"), std::string::npos) << what;
    Engine eng;
    EXPECT_THROW(eng.add_material(m), std::invalid_argument);
  }
  EngineSettings s;
  s.contact.reference_impact_speed = 0.0;
  const std::string what = message_of([&] { Engine eng(s); });
  EXPECT_NE(what.find("contact.reference_impact_speed = 0 m/s"), std::string::npos) << what;
  EXPECT_NE(what.find("Material::reference_impact_speed"), std::string::npos) << what;
}

TEST(RigidMaterial, NoSphereMayBeRigid) {
  Engine eng;
  eng.add_material(Material{});
  const int rigid = eng.add_material(Material::rigid(0.5, 0.5));
  const std::string what =
      message_of([&] { eng.add_template(ClumpTemplate::sphere(kR, 2500.0, rigid)); });
  EXPECT_NE(what.find("rigid"), std::string::npos) << what;
  EXPECT_NE(what.find("material 1"), std::string::npos) << what;
  // A rigid wall does not enter the time step (only the spheres' materials do).
  const int t = eng.add_template(ClumpTemplate::sphere(kR, 2500.0, 0));
  eng.add_clump(t, {});
  eng.add_boundary(std::make_shared<PlaneWall>("floor", Eigen::Vector3d(0, 0, -kR),
                                               Eigen::Vector3d::UnitZ(), rigid));
  EXPECT_GT(eng.estimate_time_step(), 0.0);
  EXPECT_TRUE(std::isfinite(eng.estimate_time_step()));
}
