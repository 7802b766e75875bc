// Convex polyhedra by Qhull (DESIGN.md §3.1 step 1).
#include "trackbed/granular/polyhedron.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <numbers>
#include <vector>

using namespace trackbed::granular;

TEST(Polyhedron, UnitCubeHull) {
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 8; ++i) pts.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  pts.emplace_back(0.5, 0.5, 0.5);  // interior point: not a vertex
  const ConvexPolyhedron cube = ConvexPolyhedron::hull(pts);
  EXPECT_EQ(cube.vertices().size(), 8u);
  EXPECT_NEAR(cube.volume(), 1.0, 1e-12);
  EXPECT_LT((cube.centroid() - Eigen::Vector3d(0.5, 0.5, 0.5)).norm(), 1e-12);
  EXPECT_NEAR(cube.plane_distance(Eigen::Vector3d(0.5, 0.5, 0.5)), -0.5, 1e-12);
  EXPECT_NEAR(cube.plane_distance(Eigen::Vector3d(0.5, 0.5, 1.25)), 0.25, 1e-12);
  EXPECT_NEAR(cube.protrusion(Eigen::Vector3d(0.5, 0.5, 0.8), 0.3), 0.1, 1e-12);
  EXPECT_EQ(cube.protrusion(Eigen::Vector3d(0.5, 0.5, 0.5), 0.3), 0.0);
}

TEST(Polyhedron, TetrahedronVolumeAndOrientation) {
  const std::vector<Eigen::Vector3d> pts{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0),
                                         Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 0, 1)};
  const ConvexPolyhedron t = ConvexPolyhedron::hull(pts);
  EXPECT_EQ(t.faces().size(), 4u);
  EXPECT_NEAR(t.volume(), 1.0 / 6.0, 1e-14);
  EXPECT_LT((t.centroid() - Eigen::Vector3d::Constant(0.25)).norm(), 1e-14);
}

TEST(Polyhedron, RandomPolyhedronIsConvexWithExactBoundingBox) {
  ShapeRandom rng(123);
  const double a = 0.06, b = 0.042, c = 0.03;
  for (int k = 0; k < 20; ++k) {
    const ConvexPolyhedron p = random_convex_polyhedron(a, b, c, {}, rng);
    const auto [lo, hi] = p.bounding_box();
    EXPECT_NEAR(hi.x() - lo.x(), a, 1e-12);
    EXPECT_NEAR(hi.y() - lo.y(), b, 1e-12);
    EXPECT_NEAR(hi.z() - lo.z(), c, 1e-12);
    EXPECT_LT((lo + hi).norm(), 1e-12);
    EXPECT_GT(p.volume(), 0.2 * a * b * c);
    EXPECT_LT(p.volume(), std::numbers::pi / 6.0 * a * b * c);  // inside the ellipsoid's box share
    const Eigen::Vector3d g = p.centroid();
    EXPECT_LT(p.plane_distance(g), 0.0);
    for (const auto& f : p.faces()) {
      EXPECT_NEAR(f.normal.norm(), 1.0, 1e-12);
      // Every vertex on or inside every face plane (convexity).
      for (const auto& v : p.vertices()) EXPECT_LE(f.normal.dot(v) - f.offset, 1e-12);
      // Loop counter-clockwise seen from outside.
      const auto& v = p.vertices();
      const Eigen::Vector3d n =
          (v[f.vertices[1]] - v[f.vertices[0]]).cross(v[f.vertices[2]] - v[f.vertices[0]]);
      EXPECT_GT(n.dot(f.normal), 0.0);
    }
  }
}

TEST(Polyhedron, RejectsDegenerateInput) {
  const std::vector<Eigen::Vector3d> three{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0),
                                           Eigen::Vector3d(0, 1, 0)};
  EXPECT_THROW(ConvexPolyhedron::hull(three), std::invalid_argument);
  const std::vector<Eigen::Vector3d> flat{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0),
                                          Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(1, 1, 0)};
  EXPECT_THROW(ConvexPolyhedron::hull(flat), std::invalid_argument);
  ShapeRandom rng(1);
  EXPECT_THROW(random_convex_polyhedron(0.0, 1.0, 1.0, {}, rng), std::invalid_argument);
  EXPECT_THROW(random_convex_polyhedron(1.0, 1.0, 1.0, {3, 0.1}, rng), std::invalid_argument);
}
