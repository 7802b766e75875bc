// Rigid-body motion: free asymmetric rotation and rolling/sliding on an incline.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <numbers>

#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/rigid_rotation.hpp"
#include "trackbed/granular/walls.hpp"

using namespace trackbed::granular;

TEST(FreeRotation, AsymmetricClumpConservesEnergyAndAngularMomentum) {
  // Torque-free asymmetric top (I1 < I2 < I3), spinning near the unstable middle axis
  // so that the motion is far from a steady rotation.
  EngineSettings s;
  s.gravity.setZero();
  Engine eng(s);
  eng.add_material(Material{});
  const Eigen::Vector3d inertia(1.0e-6, 2.0e-6, 3.0e-6);
  const ClumpTemplate t = ClumpTemplate::from_principal(
      {Eigen::Vector3d(0.0125, 0, 0), Eigen::Vector3d(-0.0125, 0, 0), Eigen::Vector3d(0, 0.009, 0)},
      {0.015, 0.015, 0.015}, 0.02, inertia);
  ClumpInit init;
  init.orientation =
      Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()));
  init.angular_velocity = init.orientation * Eigen::Vector3d(0.5, 10.0, 0.5);
  eng.add_clump(eng.add_template(t), init);
  eng.set_time_step(1e-5);  // |omega| dt = 1e-4, 1e5 steps = 1 s, about 1.6 turns
  const auto e0 = eng.energies();
  const auto st0 = eng.clump_state(0);
  const double ke0 = e0.kinetic_rotational, l0 = st0.angular_momentum.norm();
  double max_ke = 0.0, max_l = 0.0;
  for (int k = 0; k < 100; ++k) {
    eng.step(1000);
    const auto st = eng.clump_state(0);
    max_ke = std::max(max_ke, std::abs(eng.energies().kinetic_rotational / ke0 - 1.0));
    max_l = std::max(max_l, std::abs(st.angular_momentum.norm() / l0 - 1.0));
  }
  EXPECT_LT(max_ke, 1e-6) << "max |L| drift " << max_l;
  EXPECT_LT(max_l, 1e-6) << "max KE drift " << max_ke;
  // The motion really tumbles: the body-frame angular velocity changed a lot.
  const auto st = eng.clump_state(0);
  const Eigen::Vector3d wb = st.orientation.conjugate() * st.angular_velocity;
  EXPECT_GT((wb - Eigen::Vector3d(0.5, 10.0, 0.5)).norm(), 1.0);
}

TEST(FreeRotation, SplittingIsSecondOrder) {
  // Halving h divides the energy error by about 4 (second-order scheme).
  const Eigen::Vector3d inertia(1.0, 2.0, 3.0);
  auto error = [&](double h) {
    Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
    const Eigen::Vector3d l(0.5, 2.0, 0.3);
    const double e0 = 0.5 * l.dot(l.cwiseQuotient(inertia));
    double worst = 0.0;
    const int n = static_cast<int>(std::lround(2.0 / h));
    for (int k = 0; k < n; ++k) {
      const Eigen::Vector3d w = free_rotor_step(q, l, inertia, h);
      worst = std::max(worst, std::abs(0.5 * w.dot(l) / e0 - 1.0));
    }
    return worst;
  };
  const double e1 = error(0.02), e2 = error(0.01);
  EXPECT_GT(e1 / e2, 3.5);
  EXPECT_LT(e1 / e2, 4.5);
}

namespace {
// Sphere released on a plane tilted by theta about y; returns its acceleration down the slope.
double incline_acceleration(double theta, double mu) {
  Material m;
  m.friction = mu;
  m.restitution = 0.3;
  EngineSettings s;
  s.gravity = Eigen::Vector3d(0, 0, -9.81);
  Engine eng(s);
  eng.add_material(m);
  const double r = 0.01;
  const Eigen::Vector3d n(-std::sin(theta), 0, std::cos(theta));      // the slope rises along +x
  const Eigen::Vector3d down(-std::cos(theta), 0, -std::sin(theta));  // downhill
  eng.add_boundary(std::make_shared<PlaneWall>("incline", Eigen::Vector3d::Zero(), n, 0));
  ClumpInit init;
  init.position = r * n;
  eng.add_clump(eng.add_template(ClumpTemplate::sphere(r, m.density)), init);
  eng.step(2000);  // let the normal contact settle
  const double v1 = eng.clump_velocities()[0].dot(down), t1 = eng.time();
  eng.step(20000);
  const double v2 = eng.clump_velocities()[0].dot(down), t2 = eng.time();
  return (v2 - v1) / (t2 - t1);
}
}  // namespace

TEST(Incline, RollsAtFiveSeventhsGSinTheta) {
  const double theta = 20.0 * std::numbers::pi / 180.0, mu = 0.5;
  ASSERT_LT(std::tan(theta), 3.5 * mu);
  const double expect = 5.0 / 7.0 * 9.81 * std::sin(theta);
  EXPECT_NEAR(incline_acceleration(theta, mu), expect, 0.01 * expect);
}

TEST(Incline, SlidesAtGTimesSinMinusMuCos) {
  const double theta = 30.0 * std::numbers::pi / 180.0, mu = 0.1;
  ASSERT_GT(std::tan(theta), 3.5 * mu);
  const double expect = 9.81 * (std::sin(theta) - mu * std::cos(theta));
  EXPECT_NEAR(incline_acceleration(theta, mu), expect, 0.01 * expect);
}
