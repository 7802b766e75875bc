// A user-defined FE material, built against the installed package (continuum only).
// LameElastic implements the per-point protocol of the built-in laws (material.hpp's
// PointLaw: update(strain, old, out, tangent), Voigt order, engineering shear,
// incremental from the committed state) with another parametrisation: the Lame
// constants. The Model takes it per block like a built-in law (Region{law, rho}) and
// runs it in its own element loop. On a 2 x 2 x 2 hex20 block, clamped at the bottom,
// sheared and pressed on top, the static solve with the user law must give the
// displacement of the built-in LinearElastic of the same constants. Prints the largest
// differences and exits non-zero if they exceed 1e-12 (relative).
#include <trackbed/continuum/material.hpp>
#include <trackbed/continuum/mesh_generator.hpp>
#include <trackbed/continuum/model.hpp>
#include <trackbed/continuum/static_solver.hpp>

#include <cstdio>
#include <stdexcept>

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
  // Optional members of the protocol (material.hpp): the Model checks the law once,
  // may factorise symmetrically, and treats the block as linear (its force by a
  // matrix-vector product). Without lame_constants() every tangent enters as B^T D B.
  /// Throws std::invalid_argument unless mu > 0 and lambda > -2 mu / 3 (K > 0).
  void validate() const {
    if (!(mu > 0.0) || !(3.0 * lambda + 2.0 * mu > 0.0))
      throw std::invalid_argument("LameElastic: need mu > 0 Pa and lambda > -2 mu / 3");
  }
  [[nodiscard]] bool symmetric_tangent() const { return true; }
  [[nodiscard]] bool is_linear() const { return true; }

  /// The built-in law of the same constants: E = mu (3 lambda + 2 mu) / (lambda + mu) [Pa],
  /// nu = lambda / (2 (lambda + mu)) [-].
  [[nodiscard]] cn::LinearElastic builtin() const {
    return {mu * (3 * lambda + 2 * mu) / (lambda + mu), lambda / (2 * (lambda + mu))};
  }
};

/// Static displacement [m] of the loaded 1 m cube of 2 x 2 x 2 hex20 with `material`.
Eigen::VectorXd block_displacement(const cn::Material& material, std::size_t& elements) {
  cn::BoxMeshSpec spec;
  spec.nx = spec.ny = spec.nz = 2;
  cn::Model model(cn::make_box_mesh(spec), {cn::Region{material, 2000.0}});
  model.fix_node_set("z_min", {true, true, true});
  Eigen::VectorXd f_ext = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_traction(model.face_set("z_max"), Eigen::Vector3d(5e3, 2e3, -1e4), f_ext);
  cn::StaticSolver solver(model);
  solver.solve(f_ext);
  elements = model.mesh().elements.size();
  return solver.displacement();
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

  // 2. The block solved with the user law in the Model and with the built-in one.
  std::size_t elements = 0;
  const Eigen::VectorXd u_user = block_displacement(law, elements);
  const Eigen::VectorXd u_builtin = block_displacement(law.builtin(), elements);
  const double block_error = (u_user - u_builtin).norm() / u_builtin.norm();
  const auto e = law.builtin();
  std::printf(
      "user_material: Lame (%.3g, %.3g) Pa = E %.6g Pa, nu %.6g; Gauss point: relative "
      "difference %.2e; block of %zu hex20 (top displacement %.6g m): displacement "
      "relative difference %.2e\n",
      law.lambda, law.mu, e.youngs_modulus, e.poisson_ratio, point_error, elements,
      u_builtin.lpNorm<Eigen::Infinity>(), block_error);
  if (!(point_error < 1e-12) || !(block_error < 1e-12) || !(u_builtin.norm() > 0.0)) {
    std::printf("user_material: FAILED: the user law differs from the built-in one\n");
    return 1;
  }
  return 0;
}
