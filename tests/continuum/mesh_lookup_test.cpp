// nearest_node and locate_point against brute force on a curved mesh: nearest
// node by a scan of every node, point location against points made by the
// forward hex20 map from known (element, natural coordinates).
#include "trackbed/continuum/mesh_lookup.hpp"

#include "trackbed/continuum/hex20.hpp"
#include "trackbed/continuum/mesh_generator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

namespace tc = trackbed::continuum;

namespace {

/// A 3 x 2 x 2 box bent by a smooth map (curved, valid elements).
tc::Mesh curved_mesh() {
  tc::BoxMeshSpec spec;
  spec.lengths = {3.0, 2.0, 2.0};
  spec.nx = 3;
  spec.ny = 2;
  spec.nz = 2;
  tc::Mesh mesh = tc::make_box_mesh(spec);
  for (auto& x : mesh.nodes) {
    const Eigen::Vector3d p = x;
    x += Eigen::Vector3d(0.08 * std::sin(1.3 * p.y() + 0.4 * p.z()),
                         0.06 * std::sin(0.9 * p.x() + 0.7 * p.z()),
                         0.07 * std::sin(1.1 * p.x() + 0.5 * p.y()));
  }
  return mesh;
}

Eigen::Vector3d map(const tc::Mesh& mesh, std::int32_t e, const Eigen::Vector3d& xi) {
  const auto n = tc::hex20::shape(xi[0], xi[1], xi[2]);
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  for (std::size_t a = 0; a < 20; ++a)
    x += n[a] * mesh.nodes[static_cast<std::size_t>(mesh.elements[static_cast<std::size_t>(e)][a])];
  return x;
}

}  // namespace

TEST(MeshLookup, NearestNodeIsTheBruteForceMinimum) {
  const tc::Mesh mesh = curved_mesh();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.2, 3.2);
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d x(u(rng), u(rng) * 2.0 / 3.0, u(rng) * 2.0 / 3.0);
    double best = std::numeric_limits<double>::infinity();
    std::int32_t who = -1;
    for (std::size_t n = 0; n < mesh.nodes.size(); ++n)
      if ((mesh.nodes[n] - x).norm() < best) {
        best = (mesh.nodes[n] - x).norm();
        who = static_cast<std::int32_t>(n);
      }
    const tc::NearestNode found = tc::nearest_node(mesh, x, 10.0);
    EXPECT_EQ(found.node, who);
    EXPECT_EQ(found.distance, best);
  }
  // A node's own coordinates within tolerance 0; a point off every node refused.
  EXPECT_EQ(tc::nearest_node(mesh, mesh.nodes[17], 0.0).node, 17);
  try {
    (void)tc::nearest_node(mesh, mesh.nodes[17] + Eigen::Vector3d(0, 0, 1e-3), 1e-4);
    ADD_FAILURE() << "no error";
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("no node lies within 0.0001 m"), std::string::npos) << msg;
    EXPECT_NE(msg.find("node 18, is 0.001"), std::string::npos) << msg;  // id = index + 1
  }
}

TEST(MeshLookup, LocatePointInvertsTheHex20Map) {
  const tc::Mesh mesh = curved_mesh();
  const tc::Model model(mesh, {tc::Region{tc::LinearElastic{1e7, 0.3}, 0.0}});
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.95, 0.95);
  for (std::int32_t e = 0; e < static_cast<std::int32_t>(mesh.elements.size()); ++e)
    for (int k = 0; k < 10; ++k) {
      const Eigen::Vector3d xi(u(rng), u(rng), u(rng));
      const Eigen::Vector3d x = map(mesh, e, xi);
      const tc::PointLocation loc = tc::locate_point(model, x);
      // Interior points of a smooth, injective map: the same element and coordinates.
      EXPECT_EQ(loc.element, e);
      EXPECT_LT((loc.natural - xi).cwiseAbs().maxCoeff(), 1e-9);
      EXPECT_LT((map(mesh, loc.element, loc.natural) - x).norm(), 1e-11);
    }
  // A node on a face shared by elements: some element, natural on its boundary.
  const Eigen::Vector3d corner = mesh.nodes[static_cast<std::size_t>(mesh.elements[4][6])];
  const tc::PointLocation at = tc::locate_point(model, corner);
  EXPECT_LT((map(mesh, at.element, at.natural) - corner).norm(), 1e-11);
  EXPECT_NEAR(at.natural.cwiseAbs().maxCoeff(), 1.0, 1e-8);
  try {
    (void)tc::locate_point(model, Eigen::Vector3d(1.5, 1.0, 2.5));
    ADD_FAILURE() << "no error";
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("(1.5, 1, 2.5) m lies in no element"), std::string::npos) << msg;
    EXPECT_NE(msg.find("the nearest node"), std::string::npos) << msg;
  }
}

// Isoparametric completeness: nodal values of a field linear in x are
// interpolated exactly at any point of a curved hex20, so displacement_at
// must return A x + b there (to rounding), at every natural coordinate.
TEST(MeshLookup, DisplacementAtReproducesALinearFieldOnCurvedElements) {
  const tc::Mesh mesh = curved_mesh();
  Eigen::Matrix3d a;
  a << 1e-3, -2e-4, 5e-4, 3e-4, 2e-3, -1e-4, -6e-4, 4e-4, -1.5e-3;
  const Eigen::Vector3d b(1e-4, -2e-4, 3e-4);
  Eigen::VectorXd u(3 * static_cast<Eigen::Index>(mesh.nodes.size()));
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n)
    u.segment<3>(3 * static_cast<Eigen::Index>(n)) = a * mesh.nodes[n] + b;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> xi(-1.0, 1.0);
  for (std::int32_t e = 0; e < static_cast<std::int32_t>(mesh.elements.size()); ++e) {
    for (int k = 0; k < 8; ++k) {
      const Eigen::Vector3d nat(xi(rng), xi(rng), xi(rng));
      const Eigen::Vector3d x = map(mesh, e, nat);
      const Eigen::Vector3d d = tc::displacement_at(mesh, {e, nat}, u);
      EXPECT_LT((d - (a * x + b)).norm(), 1e-15) << "element " << e;
    }
  }
  // A wrong field is not matched: a field quadratic in x is not reproduced on
  // the curved elements (the check above is sharp).
  Eigen::VectorXd q(u.size());
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n)
    q.segment<3>(3 * static_cast<Eigen::Index>(n)) =
        Eigen::Vector3d::Constant(mesh.nodes[n].squaredNorm() * mesh.nodes[n].x());
  double worst = 0.0;
  for (int k = 0; k < 20; ++k) {
    const Eigen::Vector3d nat(xi(rng), xi(rng), xi(rng));
    const Eigen::Vector3d x = map(mesh, 5, nat);
    worst = std::max(
        worst, std::abs(tc::displacement_at(mesh, {5, nat}, q).x() - x.squaredNorm() * x.x()));
  }
  EXPECT_GT(worst, 1e-6);
}

TEST(MeshLookup, DisplacementAtRefusesAForeignElementOrAShortField) {
  const tc::Mesh mesh = curved_mesh();
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(3 * static_cast<Eigen::Index>(mesh.nodes.size()));
  try {
    (void)tc::displacement_at(mesh, {static_cast<std::int32_t>(mesh.elements.size()), {}}, u);
    FAIL() << "an element index past the mesh was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("locate the point first"), std::string::npos) << e.what();
  }
  try {
    (void)tc::displacement_at(mesh, {0, {}}, u.head(u.size() - 1));
    FAIL() << "a short displacement vector was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("nodes need"), std::string::npos) << e.what();
  }
}
