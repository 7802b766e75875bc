// The state-dependent load of a free rigid body (spring_dashpot_load.hpp): a body on
// a spring follows velocity Verlet's exact discrete solution (the force is one of the
// drifted position), comes to rest where the closed form of its statics puts it
// (rotation and the moment of an off-centre spring included), and restores bit for bit.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/material.hpp"
#include "trackbed/granular/walls.hpp"

using namespace trackbed::granular;

namespace {

constexpr double kMass = 150.0;  // [kg]

// A free 0.3 x 1.2 x 0.2 m box in an engine without spheres, gravity g down.
struct Body {
  Engine engine;
  std::shared_ptr<RigidWall> wall;
  Body(double g, bool vertical_only, double dt, double z0 = 0.0) : engine(make_settings(g)) {
    const int mat = engine.add_material(Material::rigid(0.5, 0.5));
    TriangleMesh box;
    box.add_box(Eigen::Vector3d(-0.15, -0.6, -0.1), Eigen::Vector3d(0.15, 0.6, 0.1));
    RigidPose pose;
    pose.position.z() = z0;
    wall = std::make_shared<RigidWall>("sleeper", box, mat, pose);
    wall->set_free(kMass, Eigen::Vector3d(kMass * 0.25, kMass * 0.02, kMass * 0.25),
                   Eigen::Vector3d(0, 0, -g));
    if (vertical_only) wall->set_constraints(Eigen::Vector3d(0, 0, 1), true);
    engine.add_boundary(wall);
    engine.set_time_step(dt);
  }
  static EngineSettings make_settings(double g) {
    EngineSettings s;
    s.gravity = Eigen::Vector3d(0, 0, -g);
    s.threads = 1;
    return s;
  }
};

SpringDashpotLoad spring(double k, double c, const Eigen::Vector3d& point, double anchor) {
  SpringDashpotLoad s;
  s.point_body = point;
  s.stiffness = k;
  s.damping = c;
  s.anchor = anchor;
  return s;
}

}  // namespace

// Undamped, released at z = A: velocity Verlet with the force of the drifted
// position gives x_n = A cos(n theta), cos theta = 1 - (omega dt)^2 / 2, exactly
// (x_{n+1} - 2 x_n + x_{n-1} = -(omega dt)^2 x_n with x_1 = A (1 - (omega dt)^2 / 2)).
// A force held from the step before would drift off it at once.
TEST(SpringDashpotLoad, FollowsVelocityVerletsDiscreteOscillation) {
  const double k = 4e7, dt = 2e-5, amplitude = 1e-3;
  Body b(0.0, true, dt, amplitude);
  b.wall->add_spring_dashpot(spring(k, 0.0, Eigen::Vector3d::Zero(), 0.0));
  const double h = std::sqrt(k / kMass) * dt, theta = std::acos(1.0 - 0.5 * h * h);
  double worst = 0.0;
  for (int n = 1; n <= 4000; ++n) {
    b.engine.step();
    const double exact = amplitude * std::cos(n * theta);
    worst = std::max(worst, std::abs(b.wall->pose().position.z() - exact));
  }
  // Round-off of the position sums over 4000 steps (~ 20 periods): 6e-12 A measured;
  // a force held from the step before grows the amplitude by (omega dt)^2 / 2 a step,
  // 20 % here.
  EXPECT_LT(worst, 1e-10 * amplitude);
  // The force reported is the spring's at the last end of step.
  EXPECT_DOUBLE_EQ(b.wall->spring_dashpot_force(0), -k * b.wall->pose().position.z());
}

// A damped oscillator, zeta = 0.05, against its closed form
// x = A e^(-zeta omega t) (cos omega_d t + zeta / sqrt(1 - zeta^2) sin omega_d t):
// with the dashpot's extrapolated end-of-step velocity the error is second order
// in dt (with the half-step velocity alone it would be first order).
TEST(SpringDashpotLoad, DampedOscillationConvergesAtSecondOrder) {
  const double k = 4e7, amplitude = 1e-3, zeta = 0.05, omega = std::sqrt(k / kMass);
  const double c = 2.0 * zeta * kMass * omega, omega_d = omega * std::sqrt(1.0 - zeta * zeta);
  const double steps[] = {4e-5, 2e-5, 1e-5};
  double worst[3] = {};
  for (int i = 0; i < 3; ++i) {
    Body b(0.0, true, steps[i], amplitude);
    b.wall->add_spring_dashpot(spring(k, c, Eigen::Vector3d::Zero(), 0.0));
    const int per_ms = static_cast<int>(std::lround(1e-3 / steps[i]));
    for (int ms = 1; ms <= 40; ++ms) {
      b.engine.step(per_ms);
      const double t = b.engine.time();
      const double exact =
          amplitude * std::exp(-zeta * omega * t) *
          (std::cos(omega_d * t) + zeta / std::sqrt(1.0 - zeta * zeta) * std::sin(omega_d * t));
      worst[i] = std::max(worst[i], std::abs(b.wall->pose().position.z() - exact));
    }
  }
  for (int i = 1; i < 3; ++i) {
    const double order = std::log2(worst[i - 1] / worst[i]);
    std::printf("dt %.0e s: worst %.3e A, order %.3f\n", steps[i], worst[i] / amplitude, order);
    EXPECT_GT(order, 1.9);
  }
  EXPECT_LT(worst[2], 2e-4 * amplitude) << worst[2] / amplitude;
}

// Two vertical spring-dashpots at lateral offsets y_1, y_2 under a free body (rotation
// free), gravity: at rest the weight and the moment balance. With the centre's height
// z and the roll phi, the points lie at z + y_i sin(phi), so (anchors at 0)
//   (k_1 + k_2) z + (k_1 y_1 + k_2 y_2) sin(phi) = -m g,
//   (k_1 y_1 + k_2 y_2) z + (k_1 y_1^2 + k_2 y_2^2) sin(phi) = 0,
// linear in (z, sin phi): the exact statics of the rotated body.
TEST(SpringDashpotLoad, ComesToRestAtTheStaticsOfTheRolledBody) {
  const double g = 9.81, k1 = 4e7, k2 = 1e7, y1 = 0.5, y2 = -0.3, c = 2e5, dt = 2e-5;
  Body b(g, false, dt);
  b.wall->add_spring_dashpot(spring(k1, c, Eigen::Vector3d(0, y1, 0), 0.0));
  b.wall->add_spring_dashpot(spring(k2, c, Eigen::Vector3d(0, y2, 0), 0.0));
  b.engine.step(20000);  // 0.4 s; the slowest mode decays as exp(-c t / (2 m)) ~ 1e-100
  const double a11 = k1 + k2, a12 = k1 * y1 + k2 * y2, a22 = k1 * y1 * y1 + k2 * y2 * y2;
  const double det = a11 * a22 - a12 * a12;
  const double z = -kMass * g * a22 / det, sin_phi = kMass * g * a12 / det;
  const RigidPose& p = b.wall->pose();
  EXPECT_NEAR(p.position.z(), z, 1e-12);
  const Eigen::Vector3d axis = p.orientation * Eigen::Vector3d::UnitY();
  EXPECT_NEAR(axis.z(), sin_phi, 1e-12);  // the body's y axis rolled by phi about x
  EXPECT_NEAR(p.position.x(), 0.0, 1e-15);
  EXPECT_NEAR(p.position.y(), 0.0, 1e-15);
  // The springs carry the weight, with the moment balanced.
  const double f1 = b.wall->spring_dashpot_force(0), f2 = b.wall->spring_dashpot_force(1);
  EXPECT_NEAR(f1 + f2, kMass * g, 1e-8 * kMass * g);
  EXPECT_NEAR(f1 * y1 + f2 * y2, 0.0, 1e-8 * kMass * g);
}

// A moving anchor drags the body: the anchor at a, the body at rest comes to a - m g / k.
TEST(SpringDashpotLoad, AnAnchorMovedBetweenStepsMovesTheRestState) {
  const double g = 9.81, k = 4e7, c = 2e5, dt = 2e-5, a = -2e-3;
  Body b(g, true, dt);
  const int i = b.wall->add_spring_dashpot(spring(k, c, Eigen::Vector3d(0, 0.4, -0.1), 0.0));
  b.engine.step(2000);
  b.wall->set_spring_dashpot_anchor(i, a, 0.0);
  EXPECT_EQ(b.wall->spring_dashpot(i).anchor, a);
  b.engine.step(20000);
  // The point is 0.1 m below the origin (rotation locked).
  EXPECT_NEAR(b.wall->pose().position.z() - 0.1, a - kMass * g / k, 1e-13);
}

TEST(SpringDashpotLoad, RestoresBitForBit) {
  const double g = 9.81, dt = 2e-5;
  auto make = [&] {
    auto b = std::make_unique<Body>(g, false, dt);
    b->wall->add_spring_dashpot(spring(4e7, 1e4, Eigen::Vector3d(0, 0.5, -0.1), 0.0));
    b->wall->add_spring_dashpot(spring(2e7, 0.0, Eigen::Vector3d(0.1, -0.4, -0.1), 1e-4));
    return b;
  };
  auto a = make();
  a->engine.step(300);
  std::stringstream state;
  a->engine.save(state);
  a->engine.step(300);
  auto b = make();
  b->engine.load(state);
  b->engine.step(300);
  const RigidPose &pa = a->wall->pose(), &pb = b->wall->pose();
  EXPECT_EQ(pa.position, pb.position);
  EXPECT_EQ(pa.velocity, pb.velocity);
  EXPECT_EQ(pa.angular_velocity, pb.angular_velocity);
  EXPECT_EQ(pa.orientation.coeffs(), pb.orientation.coeffs());
  for (int i = 0; i < 2; ++i)
    EXPECT_EQ(a->wall->spring_dashpot_force(i), b->wall->spring_dashpot_force(i));
}

TEST(SpringDashpotLoad, RejectsABadLoadNamingTheBody) {
  Body b(0.0, true, 1e-5);
  SpringDashpotLoad s;
  s.direction = Eigen::Vector3d(0, 0, 2);
  try {
    b.wall->add_spring_dashpot(s);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'sleeper'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("unit vector"), std::string::npos) << e.what();
  }
  s.direction = Eigen::Vector3d::UnitZ();
  s.stiffness = -1.0;
  EXPECT_THROW(b.wall->add_spring_dashpot(s), std::invalid_argument);
  EXPECT_THROW(b.wall->set_spring_dashpot_anchor(0, 0.0, 0.0), std::invalid_argument);
}
