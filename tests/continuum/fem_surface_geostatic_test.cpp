// FaceSetSurface (the coupling's view of the FE side) and geostatic
// initialisation (DESIGN.md §4, §5).
#include "fem_box_mesh.hpp"
#include "trackbed/continuum/face_set_surface.hpp"
#include "trackbed/continuum/quad8.hpp"

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include <cmath>
#include <numbers>

using namespace trackbed::continuum;
using trackbed::continuum::testing::box_mesh;

TEST(FaceSetSurface, ExposesMotionAndTakesNodalForces) {
  Model model(box_mesh(2, 2, 1, 1.0, 1.0, 0.5), {Region{LinearElastic{1e7, 0.3}, 1500.0}});
  model.fix_node_set("zmin", {true, true, true});
  Newmark nm(model);
  FaceSetSurface top(nm, "zmax");
  ASSERT_EQ(top.faces().size(), 4u);
  ASSERT_EQ(top.node_count(), 21u);  // 5x5 lattice of a 2x2 quad8 patch minus 4 centres
  std::vector<Eigen::Vector3d> x(top.node_count()), u(top.node_count()), f(top.node_count());
  top.reference_positions(x);
  for (const auto& p : x) EXPECT_DOUBLE_EQ(p[2], 0.5);
  // Orientation: on local face 1 the quad8 corners are counter-clockwise seen from +z.
  for (const auto& face : top.faces()) {
    const Eigen::Vector3d a = x[static_cast<std::size_t>(face.nodes[0])];
    const Eigen::Vector3d b = x[static_cast<std::size_t>(face.nodes[1])];
    const Eigen::Vector3d c = x[static_cast<std::size_t>(face.nodes[3])];
    EXPECT_GT((b - a).cross(c - a)[2], 0.0);
  }
  // A contact force at a point of face 0 -> N8_i F on its nodes (virtual work,
  // DESIGN.md §5); total 1 kN downwards, applied twice (replace, not add).
  const Eigen::Vector3d force(0.0, 0.0, -1e3);
  const auto n8 = quad8::shape(0.3, -0.4);
  for (int rep = 0; rep < 2; ++rep) {
    std::fill(f.begin(), f.end(), Eigen::Vector3d::Zero());
    for (int i = 0; i < 8; ++i)
      f[static_cast<std::size_t>(top.faces()[0].nodes[static_cast<std::size_t>(i)])] +=
          n8[static_cast<std::size_t>(i)] * force;
    top.set_nodal_forces(f);
  }
  Eigen::Vector3d total = Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < nm.extra_force().size(); i += 3)
    total += nm.extra_force().segment<3>(i);
  EXPECT_NEAR(total[2], -1e3, 1e-9);
  nm.initialize();
  for (int s = 0; s < 5; ++s) nm.step(1e-3);
  top.displacements(u);
  const auto nodes = top.mesh_nodes();
  for (std::size_t i = 0; i < u.size(); ++i)
    EXPECT_EQ(u[i], nm.displacement().segment<3>(3 * static_cast<Eigen::Index>(nodes[i])));
  std::vector<Eigen::Vector3d> v(top.node_count());
  top.velocities(v);
  double vz = 0;
  for (const auto& w : v) vz += w[2];
  EXPECT_LT(vz, 0.0);  // pushed down
  EXPECT_THROW(top.set_nodal_forces(std::span<const Eigen::Vector3d>(f.data(), 3)),
               std::invalid_argument);
  EXPECT_THROW(FaceSetSurface(nm, "no_such_set"), std::invalid_argument);
}

TEST(Geostatic, SelfWeightStressesThenRestUnderGravity) {
  // Laterally confined column (rollers on the sides, bottom fixed), unit weight
  // gamma: sigma_zz = -gamma (H - z), sigma_xx = sigma_yy = nu/(1-nu) sigma_zz
  // (K0 of 1D compression). The quadratic displacement is exact in hex20.
  const double h = 2.0, rho = 2000.0, g = 9.81, nu = 0.3;
  Mesh mesh = box_mesh(1, 1, 4, 0.5, 0.5, h);
  for (int plastic = 0; plastic < 2; ++plastic) {
    const Material mat =
        plastic ? Material{DruckerPrager{25e6, nu, 10e3, 15 * std::numbers::pi / 180, 0.0}}
                : Material{LinearElastic{25e6, nu}};
    Model model(mesh, {Region{mat, rho}});
    model.fix_node_set("xmin", {true, false, false});
    model.fix_node_set("xmax", {true, false, false});
    model.fix_node_set("ymin", {false, true, false});
    model.fix_node_set("ymax", {false, true, false});
    model.fix_node_set("zmin", {false, false, true});
    const Eigen::VectorXd fg = geostatic_initialize(model, {0, 0, -g}, 2);
    const auto pos = model.gauss_point_positions();
    const auto& pts = model.material_points();
    double err = 0;
    for (std::size_t q = 0; q < pts.size(); ++q) {
      const double szz = -rho * g * (h - pos[q][2]);
      err = std::max(err, std::abs(pts[q].stress[2] - szz));
      err = std::max(err, std::abs(pts[q].stress[0] - nu / (1 - nu) * szz));
      EXPECT_EQ(pts[q].strain.norm(), 0.0);  // strains reset, stresses kept
      EXPECT_EQ(pts[q].mode, YieldMode::Elastic);
    }
    EXPECT_LT(err, 1e-8 * rho * g * h) << "plastic " << plastic;
    // Dynamics from the geostatic state with gravity applied: stays at rest.
    Newmark nm(model);
    nm.set_load([&](double, Eigen::VectorXd& f) { f = fg; });
    nm.initialize();
    for (int s = 0; s < 10; ++s) nm.step(1e-3);
    EXPECT_LT(nm.displacement().cwiseAbs().maxCoeff(), 1e-12) << "plastic " << plastic;
  }
}
