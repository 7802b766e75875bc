// Inverse mapping, closest point and equivalent nodal forces of the 8-node
// face (DESIGN.md §5, eqs 12-22).
#include "trackbed/coupling/quad8_face.hpp"

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <random>
#include <stdexcept>

#include "trackbed/continuum/mesh.hpp"
#include "trackbed/continuum/quad8.hpp"

namespace {

using trackbed::coupling::Quad8Nodes;
namespace q8 = trackbed::continuum::quad8;

/// A distorted, curved face: a 0.06 m x 0.05 m quad, tilted, with corners
/// moved by up to 15% of the size and mid-sides moved both in plane and out
/// of plane (curvature), so that neither the bilinear nor the affine map is exact.
Quad8Nodes distorted_face(double tilt) {
  Quad8Nodes x;
  const double a = 0.03, b = 0.025;
  const Eigen::Vector3d corner_moves[4] = {{0.004, -0.002, 0.001},
                                           {-0.003, 0.003, -0.002},
                                           {0.002, 0.004, 0.002},
                                           {-0.004, -0.001, 0.0}};
  for (int i = 0; i < 8; ++i) {
    x[i] = Eigen::Vector3d(a * q8::kNodeCoords[i][0], b * q8::kNodeCoords[i][1], 0.0);
  }
  for (int i = 0; i < 4; ++i) x[i] += corner_moves[i];
  for (int i = 4; i < 8; ++i) {
    x[i] = 0.5 * (x[i - 4] + x[(i - 3) % 4]);  // edge midpoint of the moved corners
  }
  x[4] += Eigen::Vector3d(0.002, 0.001, 0.0025);  // in plane and out of plane (curvature)
  x[5] += Eigen::Vector3d(-0.001, 0.0015, 0.002);
  x[6] += Eigen::Vector3d(0.0015, -0.001, 0.003);
  x[7] += Eigen::Vector3d(0.001, 0.002, 0.0015);
  // Tilt about the x axis and shift, so that nothing is axis aligned.
  const Eigen::Matrix3d rot =
      Eigen::AngleAxisd(tilt, Eigen::Vector3d(1.0, 0.3, 0.0).normalized()).toRotationMatrix();
  for (auto& p : x) p = rot * p + Eigen::Vector3d(1.2, 0.1, 0.3);
  return x;
}

TEST(Quad8InverseXY, RecoversNaturalCoordinatesOnDistortedCurvedFace) {
  const Quad8Nodes x = distorted_face(0.2);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 200; ++k) {
    const double s = u(rng), t = u(rng);
    const Eigen::Vector3d p = trackbed::coupling::quad8_point(x, s, t);
    const auto r = trackbed::coupling::quad8_inverse_xy(x, p.x(), p.y());
    EXPECT_NEAR(r.s, s, 1e-12);
    EXPECT_NEAR(r.t, t, 1e-12);
    EXPECT_TRUE(r.inside);
    EXPECT_LE(r.iterations, 10);
  }
}

TEST(Quad8InverseXY, ReportsPointsOutsideTheFace) {
  const Quad8Nodes x = distorted_face(0.2);
  const double cases[][2] = {{1.25, 0.3}, {-0.2, -1.3}, {-1.1, 1.1}};
  for (const auto& c : cases) {
    const Eigen::Vector3d p = trackbed::coupling::quad8_point(x, c[0], c[1]);
    const auto r = trackbed::coupling::quad8_inverse_xy(x, p.x(), p.y());
    EXPECT_FALSE(r.inside);
    EXPECT_NEAR(r.s, c[0], 1e-10);  // the extrapolated map is still inverted
    EXPECT_NEAR(r.t, c[1], 1e-10);
  }
}

TEST(Quad8InverseXY, VerticalFaceThrowsWithReason) {
  Quad8Nodes x;
  for (int i = 0; i < 8; ++i) {
    x[i] = Eigen::Vector3d(0.03 * q8::kNodeCoords[i][0], 0.0, 0.03 * q8::kNodeCoords[i][1]);
  }
  try {
    (void)trackbed::coupling::quad8_inverse_xy(x, 0.0, 0.0);
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("singular"), std::string::npos);
  }
}

TEST(Quad8ClosestPoint, RecoversPointsOnAndAboveDistortedCurvedFace) {
  for (const double tilt : {0.0, 0.4, 1.2}) {
    const Quad8Nodes x = distorted_face(tilt);
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int k = 0; k < 200; ++k) {
      const double s = u(rng), t = u(rng);
      const Eigen::Vector3d on = trackbed::coupling::quad8_point(x, s, t);
      const Eigen::Vector3d n = trackbed::coupling::quad8_normal(x, s, t);
      // A sphere centre a ballast radius (17.5 mm) above the point, along the normal.
      for (const double h : {0.0, 0.0175}) {
        const auto r = trackbed::coupling::quad8_closest_point(x, on + h * n);
        EXPECT_NEAR(r.s, s, 1e-12) << "tilt " << tilt << " h " << h;
        EXPECT_NEAR(r.t, t, 1e-12) << "tilt " << tilt << " h " << h;
        EXPECT_TRUE(r.inside);
        EXPECT_NEAR((r.point - on).norm(), 0.0, 1e-13);  // coordinates are ~1 m: a few ulps
        EXPECT_NEAR(r.normal.dot(n), 1.0, 1e-14);
        EXPECT_LE(r.iterations, 12);
      }
    }
  }
}

// Warm started from a nearby solution (last step's, for a sphere that moved a
// little), the closest point is the same to 1e-12 in one or two iterations
// fewer; started far off (the opposite corner) it is still found.
TEST(Quad8ClosestPoint, WarmStartGivesTheSamePointInFewerIterations) {
  const Quad8Nodes x = distorted_face(0.4);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int cold_iterations = 0, warm_iterations = 0;
  for (int k = 0; k < 200; ++k) {
    const double s = 0.95 * u(rng), t = 0.95 * u(rng);
    const Eigen::Vector3d p = trackbed::coupling::quad8_point(x, s, t) +
                              0.0175 * trackbed::coupling::quad8_normal(x, s, t);
    const auto cold = trackbed::coupling::quad8_closest_point(x, p);
    const auto warm = trackbed::coupling::quad8_closest_point(
        x, p, {}, Eigen::Vector2d(s + 0.01 * u(rng), t + 0.01 * u(rng)));
    const auto far = trackbed::coupling::quad8_closest_point(
        x, p, {}, Eigen::Vector2d(s > 0 ? -1.0 : 1.0, t > 0 ? -1.0 : 1.0));
    for (const auto* r : {&warm, &far}) {
      EXPECT_NEAR(r->s, s, 1e-12);
      EXPECT_NEAR(r->t, t, 1e-12);
      EXPECT_TRUE(r->inside);
    }
    cold_iterations += cold.iterations;
    warm_iterations += warm.iterations;
  }
  EXPECT_LT(warm_iterations, cold_iterations);
  std::printf("closest point, 200 points: %d Newton iterations cold, %d warm\n", cold_iterations,
              warm_iterations);
}

// The quadratic-estimate stop (Quad8NewtonOptions::quadratic_estimate) gives
// the point of the plain step test: warm starts 1e-9 .. 1e-3 (in s, t) from
// the solution on the distorted, curved, tilted face, centres on the face and
// 17.5 mm above it: (s, t) within 2e-13 of the plain result and 1e-12 of the
// truth, point within 1e-14 m, normal within 1e-13, never more frames, and a
// warm start within 1e-7 takes one frame where the plain test takes two (at
// 1e-6 this strongly distorted face needs the second frame).
TEST(Quad8ClosestPoint, QuadraticEstimateStopGivesThePlainTestsPoint) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  trackbed::coupling::Quad8NewtonOptions plain;
  plain.quadratic_estimate = false;
  int fast_iterations = 0, plain_iterations = 0, near_fast = 0, near_count = 0;
  for (const double tilt : {0.0, 0.4, 1.1}) {
    const Quad8Nodes x = distorted_face(tilt);
    for (int k = 0; k < 300; ++k) {
      const double s = 0.95 * u(rng), t = 0.95 * u(rng);
      const double h = (k % 2 == 0) ? 0.0 : 0.0175;
      const Eigen::Vector3d p =
          trackbed::coupling::quad8_point(x, s, t) + h * trackbed::coupling::quad8_normal(x, s, t);
      const double off = std::pow(10.0, -9.0 + 6.0 * (k % 7) / 6.0);
      const Eigen::Vector2d start(s + off * u(rng), t + off * u(rng));
      const auto fast = trackbed::coupling::quad8_closest_point(x, p, {}, start);
      const auto ref = trackbed::coupling::quad8_closest_point(x, p, plain, start);
      ASSERT_TRUE(fast.inside && ref.inside);
      EXPECT_NEAR(fast.s, ref.s, 2e-13) << "tilt " << tilt << " offset " << off;
      EXPECT_NEAR(fast.t, ref.t, 2e-13) << "tilt " << tilt << " offset " << off;
      EXPECT_NEAR(fast.s, s, 1e-12);
      EXPECT_NEAR(fast.t, t, 1e-12);
      EXPECT_LE((fast.point - ref.point).norm(), 1e-14);  // 2e-13 |dx/ds|, |dx/ds| < 0.05 m
      EXPECT_LE((fast.normal - ref.normal).norm(), 1e-13);
      EXPECT_LE(fast.iterations, ref.iterations);
      fast_iterations += fast.iterations;
      plain_iterations += ref.iterations;
      if (off <= 1e-7) {
        ++near_count;
        near_fast += fast.iterations == 1 && ref.iterations >= 2 ? 1 : 0;
      }
    }
  }
  EXPECT_EQ(near_fast, near_count);
  std::printf("closest point, 900 warm starts: %d Newton iterations with the estimate, %d plain\n",
              fast_iterations, plain_iterations);
}

// The vertical projection of eqs (19)-(22) differs from the closest point on
// a tilted face, by about R sin(tilt) in plan: the reason the sphere contact
// uses the closest-point conditions.
TEST(Quad8ClosestPoint, DiffersFromVerticalProjectionOnTiltedFace) {
  const Quad8Nodes x = distorted_face(0.4);
  const Eigen::Vector3d on = trackbed::coupling::quad8_point(x, 0.1, -0.2);
  const Eigen::Vector3d c = on + 0.0175 * trackbed::coupling::quad8_normal(x, 0.1, -0.2);
  const auto cp = trackbed::coupling::quad8_closest_point(x, c);
  const auto xy = trackbed::coupling::quad8_inverse_xy(x, c.x(), c.y());
  const Eigen::Vector3d pxy = trackbed::coupling::quad8_point(x, xy.s, xy.t);
  EXPECT_NEAR((cp.point - on).norm(), 0.0, 1e-14);
  EXPECT_GT((pxy - on).norm(), 0.0175 * std::sin(0.4) * 0.5);
}

TEST(Quad8ClosestPoint, ReportsPointsOutsideTheFaceAndClampsToEdge) {
  Quad8Nodes x;  // flat unit-ish square in z = 0: closest point is the clamped plan point
  for (int i = 0; i < 8; ++i) {
    x[i] = Eigen::Vector3d(0.03 * q8::kNodeCoords[i][0], 0.025 * q8::kNodeCoords[i][1], 0.0);
  }
  {
    const auto r = trackbed::coupling::quad8_closest_point(x, {0.04, 0.01, 0.02});
    EXPECT_FALSE(r.inside);
    EXPECT_DOUBLE_EQ(r.s, 1.0);
    EXPECT_NEAR(r.t, 0.4, 1e-13);
  }
  {
    const auto r = trackbed::coupling::quad8_closest_point(x, {-0.05, -0.04, 0.01});
    EXPECT_FALSE(r.inside);
    EXPECT_DOUBLE_EQ(r.s, -1.0);
    EXPECT_DOUBLE_EQ(r.t, -1.0);
  }
  {  // exactly above the edge: inside (it belongs to both neighbouring faces)
    const auto r = trackbed::coupling::quad8_closest_point(x, {0.03, 0.01, 0.02});
    EXPECT_TRUE(r.inside);
    EXPECT_NEAR(r.s, 1.0, 1e-13);
  }
  // Outside a distorted curved face: the result is on the edge, and it is the
  // closest edge point (brute force along the edge s = +1).
  const Quad8Nodes xd = distorted_face(0.3);
  const Eigen::Vector3d p = trackbed::coupling::quad8_point(xd, 1.4, 0.2) +
                            0.01 * trackbed::coupling::quad8_normal(xd, 1.0, 0.2);
  const auto r = trackbed::coupling::quad8_closest_point(xd, p);
  EXPECT_FALSE(r.inside);
  EXPECT_DOUBLE_EQ(r.s, 1.0);
  double best = 1e300, best_t = 0.0;
  for (int k = 0; k <= 200000; ++k) {
    const double t = -1.0 + 2.0 * k / 200000.0;
    const double d = (trackbed::coupling::quad8_point(xd, 1.0, t) - p).norm();
    if (d < best) best = d, best_t = t;
  }
  EXPECT_NEAR(r.t, best_t, 2e-5);
  EXPECT_LE((r.point - p).norm(), best + 1e-15);
}

TEST(Quad8ClosestPoint, DegenerateFaceThrows) {
  Quad8Nodes x;
  for (auto& p : x) p = Eigen::Vector3d(1.0, 2.0, 3.0);
  EXPECT_THROW((void)trackbed::coupling::quad8_closest_point(x, {0.0, 0.0, 0.0}),
               std::runtime_error);
}

/// Reference hex20 shape functions straight from DESIGN.md §4, written
/// independently of quad8.hpp: corners (1+xi0)(1+eta0)(1+zeta0)(xi0+eta0+zeta0-2)/8,
/// mid-edge (1-xi^2)(1+eta0)(1+zeta0)/4 and permutations.
std::array<double, 20> hex20_reference(double xi, double eta, double zeta) {
  static const int c[20][3] = {{-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1}, {-1, -1, 1},
                               {1, -1, 1},   {1, 1, 1},   {-1, 1, 1}, {0, -1, -1}, {1, 0, -1},
                               {0, 1, -1},   {-1, 0, -1}, {0, -1, 1}, {1, 0, 1},   {0, 1, 1},
                               {-1, 0, 1},   {-1, -1, 0}, {1, -1, 0}, {1, 1, 0},   {-1, 1, 0}};
  std::array<double, 20> n{};
  for (int i = 0; i < 20; ++i) {
    const double x0 = c[i][0] * xi, e0 = c[i][1] * eta, z0 = c[i][2] * zeta;
    if (c[i][0] != 0 && c[i][1] != 0 && c[i][2] != 0) {
      n[i] = (1 + x0) * (1 + e0) * (1 + z0) * (x0 + e0 + z0 - 2) / 8;
    } else if (c[i][0] == 0) {
      n[i] = (1 - xi * xi) * (1 + e0) * (1 + z0) / 4;
    } else if (c[i][1] == 0) {
      n[i] = (1 - eta * eta) * (1 + x0) * (1 + z0) / 4;
    } else {
      n[i] = (1 - zeta * zeta) * (1 + x0) * (1 + e0) / 4;
    }
  }
  return n;
}

TEST(EquivalentNodalForces, EqualHex20ShapeFunctionsOnTopFaceOthersVanish) {
  const Eigen::Vector3d f(120.0, -35.0, -980.0);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const auto& top = trackbed::continuum::kHex20FaceNodes[1];
  for (int k = 0; k < 50; ++k) {
    const double xi = u(rng), eta = u(rng);
    const auto nodal = trackbed::coupling::equivalent_nodal_forces(xi, eta, f);
    const auto n20 = hex20_reference(xi, eta, 1.0);
    std::array<bool, 20> on_face{};
    for (int i = 0; i < 8; ++i) {
      on_face[top[i]] = true;
      EXPECT_LE((nodal[i] - n20[top[i]] * f).norm(), 1e-12 * f.norm());
    }
    for (int j = 0; j < 20; ++j) {
      if (!on_face[j]) {
        EXPECT_NEAR(n20[j], 0.0, 1e-15) << "hex20 node " << j;
      }
    }
  }
}

TEST(EquivalentNodalForces, SumAndMomentEqualThoseOfTheContactForce) {
  const Quad8Nodes x = distorted_face(0.5);
  const Eigen::Vector3d f(75.0, 210.0, -1500.0);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 200; ++k) {
    const double s = u(rng), t = u(rng);
    const auto nodal = trackbed::coupling::equivalent_nodal_forces(s, t, f);
    const Eigen::Vector3d xc = trackbed::coupling::quad8_point(x, s, t);
    const Eigen::Vector3d about(u(rng) * 3.0, u(rng) * 3.0, u(rng) * 3.0);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero(), moment = Eigen::Vector3d::Zero();
    for (int i = 0; i < 8; ++i) {
      sum += nodal[i];
      moment += (x[i] - about).cross(nodal[i]);
    }
    const Eigen::Vector3d m_ref = (xc - about).cross(f);
    EXPECT_LE((sum - f).norm(), 1e-12 * f.norm());
    // Relative to |r| |F| of the moment arm, the scale of the cancellation.
    EXPECT_LE((moment - m_ref).norm(), 1e-12 * (xc - about).norm() * f.norm());
  }
}

TEST(EquivalentNodalForces, CentreGivesMinusQuarterAtCornersAndHalfAtMidSides) {
  const Eigen::Vector3d f(0.0, 0.0, -1000.0);
  const auto nodal = trackbed::coupling::equivalent_nodal_forces(0.0, 0.0, f);
  for (int i = 0; i < 4; ++i) EXPECT_LE((nodal[i] - (-0.25) * f).norm(), 1e-12 * f.norm());
  for (int i = 4; i < 8; ++i) EXPECT_LE((nodal[i] - 0.5 * f).norm(), 1e-12 * f.norm());
}

}  // namespace
