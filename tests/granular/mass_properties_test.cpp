// Mass properties of sphere unions against closed forms (DESIGN.md §3.1 step 4, §7).
#include "trackbed/granular/mass_properties.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <vector>

#include "trackbed/granular/clump_shape.hpp"

using namespace trackbed::granular;

namespace {

constexpr double kPi = std::numbers::pi;

// Closed form for two equal spheres (radius r, centre distance d, unit
// density) on a common axis: the union is a solid of revolution whose disc
// radius at axial offset u from a sphere centre is sqrt(r^2 - u^2) with u in
// [-d/2, r] on each half. V, I_axis, I_perp by exact polynomial antiderivatives.
struct TwoSphereClosedForm {
  double volume, i_axis, i_perp;
};

TwoSphereClosedForm two_spheres(double r, double d) {
  const double e = 0.5 * d;
  auto f1 = [&](double u) { return r * r * u - u * u * u / 3.0; };
  auto f2 = [&](double u) {
    return std::pow(r, 4) * u - 2.0 / 3.0 * r * r * std::pow(u, 3) + std::pow(u, 5) / 5.0;
  };
  // integral of (r^2 - u^2)(u + e)^2 du
  auto f3 = [&](double u) {
    return r * r * std::pow(u, 3) / 3.0 + e * r * r * u * u + e * e * r * r * u -
           std::pow(u, 5) / 5.0 - e * std::pow(u, 4) / 2.0 - e * e * std::pow(u, 3) / 3.0;
  };
  const double a = -e, b = r;
  TwoSphereClosedForm c{};
  c.volume = 2.0 * kPi * (f1(b) - f1(a));
  c.i_axis = kPi * (f2(b) - f2(a));  // 2 halves x (pi/2) int R^4
  c.i_perp = 2.0 * (kPi / 4.0 * (f2(b) - f2(a)) + kPi * (f3(b) - f3(a)));
  return c;
}

}  // namespace

TEST(MassProperties, ClosedFormSanity) {
  // d = 0: one sphere; d = 2r: two touching spheres.
  const double r = 0.02;
  const auto one = two_spheres(r, 0.0);
  EXPECT_NEAR(one.volume, 4.0 / 3.0 * kPi * r * r * r, 1e-18);
  EXPECT_NEAR(one.i_axis, 0.4 * one.volume * r * r, 1e-20);
  EXPECT_NEAR(one.i_perp, 0.4 * one.volume * r * r, 1e-20);
  const auto two = two_spheres(r, 2.0 * r);
  const double v1 = 4.0 / 3.0 * kPi * r * r * r;
  EXPECT_NEAR(two.volume, 2.0 * v1, 1e-18);
  EXPECT_NEAR(two.i_perp, 2.0 * (0.4 * v1 * r * r + v1 * r * r), 1e-20);
}

TEST(MassProperties, TwoOverlappingSpheresMatchClosedForm) {
  const double r = 0.017, density = 2545.0;
  const Eigen::Vector3d axis = Eigen::Vector3d(1.0, 2.0, -0.5).normalized();
  const Eigen::Vector3d mid(0.3, -0.1, 0.05);
  for (double ratio : {0.2, 0.6, 1.0, 1.4, 1.8}) {
    const double d = ratio * r;
    const std::vector<Eigen::Vector3d> c{mid - 0.5 * d * axis, mid + 0.5 * d * axis};
    const std::vector<double> rad{r, r};
    const MassProperties mp = sphere_union_mass_properties(c, rad, density);
    const auto cf = two_spheres(r, d);
    SCOPED_TRACE(testing::Message() << "d/r = " << ratio);
    EXPECT_NEAR(mp.volume / cf.volume, 1.0, 0.005);
    EXPECT_NEAR(mp.mass / (density * cf.volume), 1.0, 0.005);
    EXPECT_LT((mp.centre_of_mass - mid).norm(), 0.005 * r);
    // Ascending: the axial moment is the smallest.
    EXPECT_NEAR(mp.principal_moments[0] / (density * cf.i_axis), 1.0, 0.005);
    EXPECT_NEAR(mp.principal_moments[1] / (density * cf.i_perp), 1.0, 0.005);
    EXPECT_NEAR(mp.principal_moments[2] / (density * cf.i_perp), 1.0, 0.005);
    EXPECT_GT(std::abs(mp.principal_axes.col(0).dot(axis)), 0.999);
    // The error estimate is a real bound here.
    EXPECT_GE(mp.volume_error, std::abs(mp.volume - cf.volume));
    EXPECT_LT(mp.volume_error / mp.volume, 0.005);
  }
}

TEST(MassProperties, OneSphereGivesTwoFifthsMR2) {
  const double r = 0.021, density = 2545.0;
  const std::vector<Eigen::Vector3d> c{Eigen::Vector3d(1.0, 2.0, 3.0)};
  const std::vector<double> rad{r};
  const MassProperties mp = sphere_union_mass_properties(c, rad, density);
  const double m = density * 4.0 / 3.0 * kPi * r * r * r;
  EXPECT_NEAR(mp.mass / m, 1.0, 0.005);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(mp.principal_moments[k] / (0.4 * m * r * r), 1.0, 0.005);
  EXPECT_LT((mp.centre_of_mass - c[0]).norm(), 1e-6 * r);
  // The off-diagonal products of inertia vanish.
  EXPECT_LT(std::abs(mp.inertia(0, 1)) + std::abs(mp.inertia(0, 2)) + std::abs(mp.inertia(1, 2)),
            1e-4 * mp.principal_moments[0]);
}

TEST(MassProperties, RotatedAndTranslatedClumpHasSamePrincipalValues) {
  ShapeRandom rng(7);
  ClumpGenerationParams p;
  p.growth.target_spheres = 8;
  const ClumpShape shape = generate_clump(Eigen::Vector3d(0.055, 0.04, 0.028), p, rng);
  const MassProperties ref = sphere_union_mass_properties(shape.centre, shape.radius, 2545.0);
  const Eigen::Matrix3d rot =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -1.0, 0.4).normalized()).toRotationMatrix();
  const Eigen::Vector3d shift(1.5, -0.2, 0.33);
  std::vector<Eigen::Vector3d> moved;
  for (const auto& c : shape.centre) moved.push_back(rot * c + shift);
  const MassProperties mp = sphere_union_mass_properties(moved, shape.radius, 2545.0);
  EXPECT_NEAR(mp.volume / ref.volume, 1.0, 1e-3);
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(mp.principal_moments[k] / ref.principal_moments[k], 1.0, 2e-3);
  // The COM moves with the body; in the principal frame the COM is the origin.
  EXPECT_LT((mp.centre_of_mass - shift).norm(), 1e-3 * shape.bounding_radius());
  EXPECT_LT(ref.centre_of_mass.norm(), 1e-3 * shape.bounding_radius());
  // Stored in the principal frame: the inertia tensor is diagonal there.
  const double offdiag =
      std::abs(ref.inertia(0, 1)) + std::abs(ref.inertia(0, 2)) + std::abs(ref.inertia(1, 2));
  EXPECT_LT(offdiag, 2e-3 * ref.principal_moments[0]);
}

TEST(MassProperties, SameResultForAnyThreadCount) {
  ShapeRandom rng(11);
  ClumpGenerationParams p;
  const ClumpShape shape = generate_clump(Eigen::Vector3d(0.05, 0.04, 0.03), p, rng);
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  const MassProperties a = sphere_union_mass_properties(shape.centre, shape.radius, 1.0);
  omp_set_num_threads(3);
  const MassProperties b = sphere_union_mass_properties(shape.centre, shape.radius, 1.0);
  omp_set_num_threads(saved);
  EXPECT_EQ(a.volume, b.volume);
  EXPECT_EQ(a.inertia, b.inertia);
  EXPECT_EQ(a.centre_of_mass, b.centre_of_mass);
}

TEST(MassProperties, RejectsBadInput) {
  const std::vector<Eigen::Vector3d> c{Eigen::Vector3d::Zero()};
  const std::vector<double> r{0.01}, bad{-0.01}, two{0.01, 0.02};
  EXPECT_THROW(sphere_union_mass_properties({}, {}, 1.0), std::invalid_argument);
  EXPECT_THROW(sphere_union_mass_properties(c, two, 1.0), std::invalid_argument);
  EXPECT_THROW(sphere_union_mass_properties(c, bad, 1.0), std::invalid_argument);
  EXPECT_THROW(sphere_union_mass_properties(c, r, 0.0), std::invalid_argument);
  EXPECT_THROW(sphere_union_mass_properties(c, r, 1.0, 4), std::invalid_argument);
}
