// Element, assembly, loads, reactions and the patch test (DESIGN.md §4, issue 4).
#include "fem_box_mesh.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/static_solver.hpp"

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include <cmath>
#include <random>

using namespace trackbed::continuum;
using trackbed::continuum::testing::box_mesh;

namespace {

Region elastic(double e, double nu, double rho = 0.0) { return {LinearElastic{e, nu}, rho}; }

/// Distorts every node not on the box boundary (and, for boundary nodes, within
/// their face plane) so that elements have curved edges and skewed shapes.
Mesh distorted_box(int n, double l, double amount, unsigned seed) {
  Mesh m = box_mesh(n, n, n, l, l, l);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> d(-amount, amount);
  for (auto& x : m.nodes) {
    for (int k = 0; k < 3; ++k) {
      const bool on_bound = std::abs(x[k]) < 1e-12 || std::abs(x[k] - l) < 1e-12;
      if (!on_bound) x[k] += d(rng) * l / n;
    }
  }
  return m;
}

/// Smoothly distorted box: x' = x + a l s(x) with s vanishing on the boundary,
/// so elements are curved and skewed while the box stays a box.
Mesh smooth_distorted_box(int n, double l, double a) {
  Mesh m = box_mesh(n, n, n, l, l, l);
  const double pi = 3.14159265358979323846;
  for (auto& x : m.nodes) {
    const double sx = std::sin(pi * x[0] / l), sy = std::sin(pi * x[1] / l),
                 sz = std::sin(pi * x[2] / l);
    const double b = sx * sy * sz;
    x += a * l *
         Eigen::Vector3d(b * std::cos(pi * x[1] / l), 0.7 * b, -0.5 * b * std::cos(pi * x[0] / l));
  }
  return m;
}

}  // namespace

TEST(Hex20Element, PatchTestDistortedMeshReproducesConstantStrain) {
  // Linear field u = u0 + G x on the boundary, interior nodes free: the solution
  // is u = u0 + G x everywhere (isoparametric elements contain linear fields),
  // so every Gauss point has eps = sym(G) and sigma = D eps.
  Mesh mesh = distorted_box(2, 1.0, 0.12, 7);
  const double e = 210e9, nu = 0.3;
  Model model(mesh, {elastic(e, nu)});
  Eigen::Matrix3d g;
  g << 1.0e-3, 2.0e-4, -3.0e-4, 5.0e-4, -2.0e-3, 1.0e-4, -4.0e-4, 7.0e-4, 1.5e-3;
  const Eigen::Vector3d u0(1e-3, -2e-3, 3e-3);
  int boundary = 0;
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n) {
    const auto& x = mesh.nodes[n];
    const bool b = (x.array().abs() < 1e-12).any() || ((x.array() - 1.0).abs() < 1e-12).any();
    if (!b) continue;
    ++boundary;
    const Eigen::Vector3d u = u0 + g * x;
    for (int c = 0; c < 3; ++c) model.fix(static_cast<std::int32_t>(n), c, u[c]);
  }
  ASSERT_LT(boundary, static_cast<int>(mesh.nodes.size()));  // some nodes are free
  const Eigen::VectorXd f = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  const Eigen::VectorXd u = solve_linear_static(model, f);
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n) {
    const Eigen::Vector3d exact = u0 + g * mesh.nodes[n];
    EXPECT_LT((u.segment<3>(3 * static_cast<Eigen::Index>(n)) - exact).norm(), 1e-13);
  }
  const Eigen::Matrix3d eps = 0.5 * (g + g.transpose());
  Voigt ev;
  ev << eps(0, 0), eps(1, 1), eps(2, 2), 2 * eps(0, 1), 2 * eps(1, 2), 2 * eps(0, 2);
  const Voigt sv = isotropic_elasticity(e, nu) * ev;
  double max_strain_err = 0, max_stress_err = 0;
  for (const auto& p : model.material_points()) {
    max_strain_err =
        std::max(max_strain_err, (p.strain - ev).cwiseAbs().maxCoeff() / ev.cwiseAbs().maxCoeff());
    max_stress_err =
        std::max(max_stress_err, (p.stress - sv).cwiseAbs().maxCoeff() / sv.cwiseAbs().maxCoeff());
  }
  EXPECT_LT(max_strain_err, 1e-10);
  EXPECT_LT(max_stress_err, 1e-10);
  // Nodal recovery of a constant field is exact.
  for (const auto& s : model.nodal_stress()) EXPECT_LT((s - sv).norm() / sv.norm(), 1e-10);
}

TEST(Hex20Element, InvertedElementRefusedWithIdAndJacobian) {
  Mesh mesh = box_mesh(2, 1, 1, 2.0, 1.0, 1.0);
  std::swap(mesh.elements[1][0], mesh.elements[1][4]);  // flip element 1's corners
  std::swap(mesh.elements[1][1], mesh.elements[1][5]);
  std::swap(mesh.elements[1][2], mesh.elements[1][6]);
  std::swap(mesh.elements[1][3], mesh.elements[1][7]);
  std::swap(mesh.elements[1][8], mesh.elements[1][12]);
  std::swap(mesh.elements[1][9], mesh.elements[1][13]);
  std::swap(mesh.elements[1][10], mesh.elements[1][14]);
  std::swap(mesh.elements[1][11], mesh.elements[1][15]);
  try {
    Model model(mesh, {elastic(1e6, 0.3)});
    FAIL() << "inverted element accepted";
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("element 2 is inverted"), std::string::npos) << msg;
    EXPECT_NE(msg.find("Jacobian determinant -"), std::string::npos) << msg;
  }
}

TEST(Hex20Element, BadlyDistortedElementRefused) {
  Mesh mesh = box_mesh(1, 1, 1, 1.0, 1.0, 1.0);
  // Mid-edge node 8 of edge 0-1 moved to x = 0.7: det J at corner 1 falls to
  // about 1/5 of that at corner 0 (quarter-point would be 0): below a 0.3 limit.
  mesh.nodes[static_cast<std::size_t>(mesh.elements[0][8])] += Eigen::Vector3d(0.2, 0.0, 0.0);
  EXPECT_NO_THROW(Model(mesh, {elastic(1e6, 0.3)}));  // default limit 0.02: accepted
  // Beyond the quarter point (x = 0.8): det J < 0 at corner 1, refused as inverted.
  Mesh inverted = mesh;
  inverted.nodes[static_cast<std::size_t>(mesh.elements[0][8])] += Eigen::Vector3d(0.1, 0.0, 0.0);
  EXPECT_THROW(Model(inverted, {elastic(1e6, 0.3)}), std::invalid_argument);
  ModelOptions strict;
  strict.min_jacobian_ratio = 0.3;
  EXPECT_THROW(
      {
        try {
          Model model(mesh, {elastic(1e6, 0.3)}, strict);
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(std::string(e.what()).find("element 1 is badly distorted"), std::string::npos)
              << e.what();
          throw;
        }
      },
      std::invalid_argument);
}

TEST(Hex20Element, MassGravityAndFaceLoadsIntegrateExactly) {
  Mesh mesh = smooth_distorted_box(2, 2.0, 0.08);
  const double rho = 2000.0;
  Model model(mesh, {elastic(1e7, 0.25, rho)});
  const auto n = static_cast<Eigen::Index>(model.dof_count());
  // Total mass: 1^T M_x 1 = rho V (V = 8 m^3; boundary is flat so V is exact).
  Eigen::VectorXd ones_x = Eigen::VectorXd::Zero(n);
  for (Eigen::Index i = 0; i < n; i += 3) ones_x[i] = 1.0;
  EXPECT_NEAR(ones_x.dot(model.mass() * ones_x), rho * 8.0, 1e-9 * rho * 8.0);
  Eigen::VectorXd f = Eigen::VectorXd::Zero(n);
  model.add_gravity({0, 0, -9.81}, f);
  double fz = 0;
  for (Eigen::Index i = 2; i < n; i += 3) fz += f[i];
  EXPECT_NEAR(fz, -rho * 8.0 * 9.81, 1e-9 * rho * 8.0 * 9.81);
  // Pressure 1 kPa on the top (area 4 m^2): resultant -4 kN in z, zero x, y.
  f.setZero();
  model.add_face_pressure(model.face_set("zmax"), 1e3, f);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < n; i += 3) sum += f.segment<3>(i);
  EXPECT_NEAR(sum[2], -4e3, 1e-9);
  EXPECT_NEAR(sum[0], 0.0, 1e-9);
  EXPECT_NEAR(sum[1], 0.0, 1e-9);
  EXPECT_NEAR(model.face_area(model.face_set("xmin")), 4.0, 1e-12);
}

TEST(Hex20Element, StiffnessIsSymmetricWithRigidBodyNullSpace) {
  Mesh mesh = distorted_box(1, 1.0, 0.0, 1);
  mesh.nodes[static_cast<std::size_t>(mesh.elements[0][6])] += Eigen::Vector3d(0.1, 0.05, -0.08);
  Model model(mesh, {elastic(1e6, 0.3)});
  const SparseMatrix k = model.elastic_stiffness();
  const Eigen::MatrixXd kd(k);
  EXPECT_LT((kd - kd.transpose()).norm(), 1e-12 * kd.norm());
  // Six rigid-body modes produce zero force.
  const auto n = static_cast<Eigen::Index>(model.dof_count());
  for (int mode = 0; mode < 6; ++mode) {
    Eigen::VectorXd u(n);
    for (std::size_t a = 0; a < mesh.nodes.size(); ++a) {
      const Eigen::Vector3d& x = mesh.nodes[a];
      Eigen::Vector3d v = Eigen::Vector3d::Zero();
      if (mode < 3) {
        v[mode] = 1.0;
      } else {
        v = Eigen::Vector3d::Unit(mode - 3).cross(x);
      }
      u.segment<3>(3 * static_cast<Eigen::Index>(a)) = v;
    }
    EXPECT_LT((kd * u).norm(), 1e-9 * kd.norm() * u.norm()) << "mode " << mode;
  }
  // Positive semi-definite with exactly six zero eigenvalues.
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(kd);
  const auto& ev = es.eigenvalues();
  for (int i = 0; i < 6; ++i) EXPECT_LT(std::abs(ev[i]), 1e-8 * ev[n - 1]);
  EXPECT_GT(ev[6], 1e-6 * ev[n - 1]);
}

TEST(Hex20Element, ReactionsBalanceAppliedLoads) {
  // Block under gravity, top pressure and a point load, bottom clamped:
  // sum of reactions + applied loads = 0 in each direction (1e-8 relative).
  Mesh mesh = smooth_distorted_box(3, 1.0, 0.08);
  Model model(mesh, {elastic(5e7, 0.3, 1800.0)});
  model.fix_node_set("zmin", {true, true, true});
  const auto n = static_cast<Eigen::Index>(model.dof_count());
  Eigen::VectorXd f = Eigen::VectorXd::Zero(n);
  model.add_gravity({0, 0, -9.81}, f);
  model.add_face_pressure(model.face_set("zmax"), 2e4, f);
  model.add_face_traction(model.face_set("xmax"), {0.0, 3e3, -1e3}, f);
  const Eigen::VectorXd u = solve_linear_static(model, f);
  const Eigen::VectorXd r = static_reactions(model, u, f);
  Eigen::Vector3d applied = Eigen::Vector3d::Zero(), react = Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < n; i += 3) {
    applied += f.segment<3>(i);
    react += r.segment<3>(i);
  }
  for (int c = 0; c < 3; ++c) EXPECT_LT(std::abs(applied[c] + react[c]), 1e-8 * applied.norm());
  // Residual at free DOFs vanishes.
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!model.constrained()[static_cast<std::size_t>(i)]) {
      EXPECT_LT(std::abs(r[i]), 1e-8 * applied.norm());
    }
  }
}

TEST(Hex20Element, ProbeInvertsTheMapping) {
  Mesh mesh = smooth_distorted_box(2, 1.0, 0.08);
  Model model(mesh, {elastic(1e6, 0.3)});
  // u = linear field; probes anywhere reproduce it exactly.
  const auto n = static_cast<Eigen::Index>(model.dof_count());
  Eigen::VectorXd u(n);
  for (std::size_t a = 0; a < mesh.nodes.size(); ++a)
    u.segment<3>(3 * static_cast<Eigen::Index>(a)) =
        Eigen::Vector3d(0.1 * mesh.nodes[a][0], -0.2 * mesh.nodes[a][2], 0.3 * mesh.nodes[a][1]);
  for (const Eigen::Vector3d& x :
       {Eigen::Vector3d(0.3, 0.6, 0.2), Eigen::Vector3d(0.9, 0.1, 0.77)}) {
    const Probe p = model.probe(x, u);
    EXPECT_NEAR(p.displacement[0], 0.1 * x[0], 1e-12);
    EXPECT_NEAR(p.displacement[1], -0.2 * x[2], 1e-12);
    EXPECT_NEAR(p.displacement[2], 0.3 * x[1], 1e-12);
  }
  EXPECT_THROW((void)model.probe(Eigen::Vector3d(1.5, 0.5, 0.5), u), std::invalid_argument);
}

TEST(Hex20Element, BadInputGetsClearMessages) {
  Mesh mesh = box_mesh(1, 1, 1, 1, 1, 1);
  EXPECT_THROW(Model(mesh, {}), std::invalid_argument);
  EXPECT_THROW(Model(mesh, {elastic(-1.0, 0.3)}), std::invalid_argument);
  EXPECT_THROW(Model(mesh, {elastic(1.0, 0.5)}), std::invalid_argument);
  Model model(mesh, {elastic(1.0, 0.3)});
  EXPECT_THROW(model.fix(999, 0), std::invalid_argument);
  EXPECT_THROW(model.fix(0, 3), std::invalid_argument);
  EXPECT_THROW((void)model.face_set("nope"), std::invalid_argument);
  // Unconstrained: singular.
  const Eigen::VectorXd f = Eigen::VectorXd::Ones(static_cast<Eigen::Index>(model.dof_count()));
  EXPECT_THROW((void)solve_linear_static(model, f), std::runtime_error);
}
