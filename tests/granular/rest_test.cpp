// The rest test (granular/rest.hpp, issue 17): a sphere that has come to rest
// on a floor passes it, with the support reaction equal to its weight and
// nothing unbalanced; the same sphere in free fall fails every measure, and a
// plate pressed on it counts as a load the floor carries.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/rest.hpp"
#include "trackbed/granular/walls.hpp"

using namespace trackbed::granular;

namespace {

Engine sphere_over_floor(double height) {
  EngineSettings s;
  s.local_damping = 0.3;  // a quick rest
  Engine e(s);
  Material m;  // defaults: ballast-like stone
  e.add_material(m);
  e.add_template(ClumpTemplate::sphere(0.02, 2545.0));
  e.add_boundary(
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0));
  ClumpInit init;
  init.position = Eigen::Vector3d(0, 0, height);
  e.add_clump(0, init);
  e.set_time_step(e.estimate_time_step());
  return e;
}

}  // namespace

TEST(RestTest, SphereSettledOnAFloorIsAtRest) {
  Engine e = sphere_over_floor(0.0199);  // a small overlap: it rebounds and settles
  e.step(static_cast<std::int64_t>(0.3 / e.time_step()));
  const double weight = e.clump_state(0).mass * 9.81;
  const RestMeasures m = measure_rest(e, 0.04);
  EXPECT_TRUE(m.at_rest(RestCriteria{})) << m.describe();
  EXPECT_EQ(m.failures(RestCriteria{}), "");
  EXPECT_NEAR(m.supported_load, weight, 1e-12 * weight);
  EXPECT_NEAR(m.support_reaction, weight, 1e-6 * weight);
  EXPECT_LT(m.unbalanced_force_ratio, 1e-6);
  EXPECT_LT(m.max_speed, 1e-6);
}

TEST(RestTest, FallingSphereFailsEveryMeasure) {
  Engine e = sphere_over_floor(0.5);
  e.step(static_cast<std::int64_t>(0.1 / e.time_step()));  // 0.1 s of free fall
  const RestMeasures m = measure_rest(e, 0.04);
  // Cundall's damping takes alpha |F| off the constant weight: v = (1 - alpha) g t.
  EXPECT_NEAR(m.max_speed, (1.0 - 0.3) * 9.81 * e.time(), 1e-3);
  EXPECT_NEAR(m.reaction_error(), -1.0, 1e-12);  // nothing supports it
  EXPECT_TRUE(std::isinf(m.unbalanced_force_ratio));
  // KE / (M g d) = v^2 / (2 g d).
  EXPECT_NEAR(m.kinetic_energy_ratio, m.max_speed * m.max_speed / (2 * 9.81 * 0.04), 1e-9);
  const std::string f = m.failures(RestCriteria{});
  for (const char* what :
       {"kinetic energy", "unbalanced-force ratio", "fastest clump", "support reaction"})
    EXPECT_NE(f.find(what), std::string::npos) << f;
  // Over an interval: the displacement since then over its length, the mean
  // speed (1 - alpha) g (t - interval / 2) of the uniformly accelerated fall.
  const std::vector<Eigen::Vector3d> before{e.clump_state(0).position};
  const double t0 = e.time();
  e.step(100);
  const double interval = e.time() - t0;
  const RestMeasures mi = measure_rest(e, 0.04, {}, before, interval);
  EXPECT_NEAR(mi.max_speed, 0.7 * 9.81 * (e.time() - 0.5 * interval), 1e-3);
  EXPECT_THROW((void)measure_rest(e, 0.04, {}, before, 0.0), std::invalid_argument);
  EXPECT_THROW((void)measure_rest(e, 0.0), std::invalid_argument);
  const int bad[] = {5};
  EXPECT_THROW((void)measure_rest(e, 0.04, bad), std::invalid_argument);
}

// A rigid plate pressed on the resting sphere with 10 N: the floor carries
// weight + 10 N, and the plate, listed as loading, is what it carries.
TEST(RestTest, LoadingBoundaryCountsAsCarriedLoad) {
  Engine e = sphere_over_floor(0.0199);
  auto plate = std::make_shared<RigidWall>(
      "plate",
      [] {
        TriangleMesh m;
        m.add_box(Eigen::Vector3d(-0.05, -0.05, 0.0), Eigen::Vector3d(0.05, 0.05, 0.01));
        return m;
      }(),
      0,
      [] {
        RigidPose p;
        p.position = Eigen::Vector3d(0, 0, 0.0405);
        return p;
      }());
  plate->set_free(0.1, Eigen::Vector3d(1e-4, 1e-4, 1e-4), Eigen::Vector3d::Zero());
  plate->set_constraints(Eigen::Vector3d(0, 0, 1), true);
  plate->set_load([](double) { return Eigen::Vector3d(0, 0, -10.0); });
  const int ip = e.add_boundary(plate);
  e.step(static_cast<std::int64_t>(0.3 / e.time_step()));
  const double weight = e.clump_state(0).mass * 9.81;
  const int loading[] = {ip};
  const RestMeasures m = measure_rest(e, 0.04, loading);
  EXPECT_NEAR(m.supported_load, weight + 10.0, 1e-3 * (weight + 10.0)) << m.describe();
  EXPECT_NEAR(m.support_reaction, weight + 10.0, 1e-3 * (weight + 10.0));
  EXPECT_TRUE(m.at_rest(RestCriteria{})) << m.describe();
}

// describe_clump on a two-sphere clump lying still on a 20-degree slope along
// its fall line (it can neither roll nor slip: tan 20 = 0.36 < mu = 0.5): its
// two slope contacts carry F_n = M g cos 20 and F_t = M g sin 20 between them.
// A summary that took the whole force for F_n (M g) or |F| for F_t fails.
TEST(RestTest, DescribeClumpNamesTheSlopeAndItsForces) {
  EngineSettings s;
  s.local_damping = 0.3;  // a quick rest
  Engine e(s);
  Material m;
  m.friction = 0.5;
  e.add_material(m);
  const double r = 0.02, ms = 4.0 / 3.0 * std::numbers::pi * r * r * r * 2545.0;
  const double i_own = 0.4 * ms * r * r;
  e.add_template(ClumpTemplate::from_principal(
      {Eigen::Vector3d(-r, 0, 0), Eigen::Vector3d(r, 0, 0)}, {r, r}, 2.0 * ms,
      Eigen::Vector3d(2.0 * i_own, 2.0 * (i_own + ms * r * r), 2.0 * (i_own + ms * r * r))));
  const double theta = 20.0 * std::numbers::pi / 180.0;
  const Eigen::Vector3d n(std::sin(theta), 0.0, std::cos(theta));
  e.add_boundary(std::make_shared<PlaneWall>("slope", Eigen::Vector3d::Zero(), n, 0));
  ClumpInit init;
  init.position = (r - 5e-7) * n;  // about the Hertz overlap under its weight
  init.orientation = Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitY());  // its axis down the slope
  e.add_clump(0, init);
  e.set_time_step(e.estimate_time_step());
  e.step(static_cast<std::int64_t>(0.3 / e.time_step()));
  const std::string d = describe_clump(e, 0);
  EXPECT_NE(d.find("clump 0 at ("), std::string::npos) << d;
  EXPECT_NE(d.find("0 stone contacts"), std::string::npos) << d;
  double fn_sum = 0.0, ft_sum = 0.0;
  int walls = 0;
  for (auto at = d.find("'slope': F_n "); at != std::string::npos;
       at = d.find("'slope': F_n ", at + 1)) {
    double fn = 0.0, ratio = 0.0, mu = 0.0;
    ASSERT_EQ(std::sscanf(d.c_str() + at, "'slope': F_n %lf N, |F_t|/F_n %lf (friction %lf)", &fn,
                          &ratio, &mu),
              3)
        << d;
    EXPECT_EQ(mu, 0.5) << d;
    fn_sum += fn;
    ft_sum += ratio * fn;
    ++walls;
  }
  EXPECT_EQ(walls, 2) << d;
  const double weight = 2.0 * ms * 9.81;  // the printed 3 digits: 0.5 % each
  EXPECT_NEAR(fn_sum, weight * std::cos(theta), 0.01 * weight * std::cos(theta)) << d;
  EXPECT_NEAR(ft_sum, weight * std::sin(theta), 0.01 * weight * std::sin(theta)) << d;
  EXPECT_THROW((void)describe_clump(e, 1), std::out_of_range);
}
