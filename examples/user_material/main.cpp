// A user-defined FE material, built against the installed package (continuum only).
// LameElastic implements the Gauss-point protocol of the built-in laws
// (continuum/material.hpp: update(strain, old, out, tangent), Voigt order, engineering
// shear, incremental from the committed state) with another parametrisation: the Lame
// constants. The Model's element loop takes only the built-in laws (Material is a closed
// std::variant), so the block check runs the user law in a small element loop of its
// own (hex20.hpp's shape functions and Gauss rule): on a loaded 2 x 2 x 2 block, solved
// with the built-in LinearElastic of the same constants, the internal force
// int B^T sigma dV of the user law must equal the Model's. Prints the largest
// differences and exits non-zero if they exceed 1e-10 (relative).
#include <trackbed/continuum/hex20.hpp>
#include <trackbed/continuum/material.hpp>
#include <trackbed/continuum/mesh_generator.hpp>
#include <trackbed/continuum/model.hpp>
#include <trackbed/continuum/static_solver.hpp>

#include <Eigen/LU>

#include <cstdio>

namespace cn = trackbed::continuum;

/// Linear isotropic elasticity given by the Lame constants.
struct LameElastic {
  double lambda = 0.0;  ///< first Lame constant [Pa]
  double mu = 0.0;      ///< shear modulus (second Lame constant) [Pa], > 0

  /// Tangent [Pa]: lambda 1 (x) 1 + mu diag(2, 2, 2, 1, 1, 1) (engineering shear).
  [[nodiscard]] cn::Tangent elasticity() const {
    cn::Tangent d = cn::Tangent::Zero();
    d.topLeftCorner<3, 3>().setConstant(lambda);
    d.diagonal() += mu * (cn::Voigt() << 2, 2, 2, 1, 1, 1).finished();
    return d;
  }
  /// New state `out` for total strain `strain` [-] from the committed state `old`:
  /// sigma = sigma_old + D (strain - strain_old) [Pa]; `tangent` receives D [Pa].
  void update(const cn::Voigt& strain, const cn::MaterialPoint& old, cn::MaterialPoint& out,
              cn::Tangent& tangent) const {
    tangent = elasticity();
    out = old;
    out.strain = strain;
    out.stress = old.stress + tangent * (strain - old.strain);
  }
  /// The built-in law of the same constants: E = mu (3 lambda + 2 mu) / (lambda + mu) [Pa],
  /// nu = lambda / (2 (lambda + mu)) [-].
  [[nodiscard]] cn::LinearElastic builtin() const {
    return {mu * (3 * lambda + 2 * mu) / (lambda + mu), lambda / (2 * (lambda + mu))};
  }
};

/// Internal force int B^T sigma dV [N] of displacement u [m] on `model`'s mesh with the
/// user law at every Gauss point (3 x 3 x 3 rule, from a zero committed state).
Eigen::VectorXd user_internal_force(const cn::Model& model, const LameElastic& law,
                                    const Eigen::VectorXd& u) {
  Eigen::VectorXd f = Eigen::VectorXd::Zero(u.size());
  const cn::MaterialPoint zero;
  for (const cn::Hex20Nodes& nodes : model.mesh().elements) {
    for (const cn::hex20::GaussPoint& g : cn::hex20::kGauss3) {
      const auto d = cn::hex20::shape_derivatives(g.xi, g.eta, g.zeta);
      Eigen::Matrix<double, 3, 20> dn;  // dN_i / d(xi, eta, zeta)
      for (int k = 0; k < 3; ++k)
        for (int i = 0; i < 20; ++i) dn(k, i) = d[k][i];
      Eigen::Matrix<double, 20, 3> x, ue;
      for (int i = 0; i < 20; ++i) {
        x.row(i) = model.mesh().nodes[nodes[i]].transpose();
        ue.row(i) = u.segment<3>(3 * nodes[i]).transpose();
      }
      const Eigen::Matrix3d jac = dn * x;                          // dx_j / dxi_k
      const Eigen::Matrix<double, 3, 20> dx = jac.inverse() * dn;  // dN_i / dx_j
      const Eigen::Matrix3d grad = (dx * ue).transpose();          // du_a / dx_b
      cn::Voigt eps;
      eps << grad(0, 0), grad(1, 1), grad(2, 2), grad(0, 1) + grad(1, 0), grad(1, 2) + grad(2, 1),
          grad(0, 2) + grad(2, 0);
      cn::MaterialPoint out;
      cn::Tangent tangent;
      law.update(eps, zero, out, tangent);
      const cn::Voigt& s = out.stress;
      Eigen::Matrix3d sigma;
      sigma << s[0], s[3], s[5], s[3], s[1], s[4], s[5], s[4], s[2];
      const double dv = g.weight * jac.determinant();
      for (int i = 0; i < 20; ++i) f.segment<3>(3 * nodes[i]) += sigma * dx.col(i) * dv;
    }
  }
  return f;
}

int main() {
  const LameElastic law{2.0e7, 1.5e7};  // [Pa]
  // 1. One Gauss point: the same stress and tangent as the built-in law.
  const cn::Voigt strain = (cn::Voigt() << 1e-3, -2e-4, 5e-4, 3e-4, -1e-4, 2e-4).finished();
  cn::MaterialPoint mine, theirs;
  cn::Tangent t_mine, t_theirs;
  law.update(strain, cn::MaterialPoint{}, mine, t_mine);
  law.builtin().update(strain, cn::MaterialPoint{}, theirs, t_theirs);
  const double point_error = (t_mine - t_theirs).norm() / t_theirs.norm() +
                             (mine.stress - theirs.stress).norm() / theirs.stress.norm();

  // 2. A 1 m cube of 2 x 2 x 2 hex20, clamped at the bottom, sheared and pressed on top,
  // solved with the built-in law.
  cn::BoxMeshSpec spec;
  spec.nx = spec.ny = spec.nz = 2;
  cn::Model model(cn::make_box_mesh(spec), {cn::Region{law.builtin(), 2000.0}});
  model.fix_node_set("z_min", {true, true, true});
  Eigen::VectorXd f_ext = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_traction(model.face_set("z_max"), Eigen::Vector3d(5e3, 2e3, -1e4), f_ext);
  cn::StaticSolver solver(model);
  solver.solve(f_ext);
  const Eigen::VectorXd& u = solver.displacement();
  Eigen::VectorXd f_builtin;
  model.evaluate(u, f_builtin, nullptr);
  const Eigen::VectorXd f_user = user_internal_force(model, law, u);
  const double block_error =
      (f_user - f_builtin).lpNorm<Eigen::Infinity>() / f_builtin.lpNorm<Eigen::Infinity>();
  const auto e = law.builtin();
  std::printf(
      "user_material: Lame (%.3g, %.3g) Pa = E %.6g Pa, nu %.6g; Gauss point: relative "
      "difference %.2e; block of %zu hex20 (top displacement %.6g m): internal force "
      "relative difference %.2e\n",
      law.lambda, law.mu, e.youngs_modulus, e.poisson_ratio, point_error,
      model.mesh().elements.size(), u.lpNorm<Eigen::Infinity>(), block_error);
  if (!(point_error < 1e-10) || !(block_error < 1e-10)) {
    std::printf("user_material: FAILED: the user law differs from the built-in one\n");
    return 1;
  }
  return 0;
}
