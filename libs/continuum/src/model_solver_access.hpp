#pragma once
/// \file
/// The solver protocol of Model (not installed): what only the solvers'
/// optimisations use, so the public model.hpp shows what a user needs. The split
/// evaluation (linear-elastic blocks by a matrix-vector product,
/// DynamicOptions::split_linear), the elastic steps of the nonlinear elements
/// (DynamicOptions::elastic_steps; docs/notes/fem.md, "elastic steps") and the
/// held Gauss-point states a bit-exact snapshot needs (Newmark::save()).

#include "trackbed/continuum/model.hpp"

#include <vector>

namespace trackbed::continuum::detail {

/// Access of the solvers (Newmark, its residual, tests) to Model's protocol.
class ModelSolverAccess {
 public:
  // ---- split evaluation (linear-elastic blocks by a matrix-vector product) --
  /// True if some element has a linear-elastic material.
  [[nodiscard]] static bool has_linear_blocks(const Model& m) { return m.has_linear_blocks(); }
  /// Stiffness [N/m] of the linear-elastic elements only, on the pattern
  /// (assembled once, lazily). Their internal force is linear in u, so solvers
  /// may evaluate it as f(u_ref) + K_lin (u - u_ref) without the Gauss loop.
  [[nodiscard]] static const SparseMatrix& linear_stiffness(Model& m) {
    return m.linear_stiffness();
  }
  /// The same with only the structurally nonzero entries (rows and columns of
  /// nodes of linear elements): the operand of the matrix-vector product.
  [[nodiscard]] static const SparseMatrix& linear_stiffness_compressed(Model& m) {
    return m.linear_stiffness_compressed();
  }
  /// Internal force [N] of the linear-elastic elements only; updates their
  /// trial Gauss-point states (full Gauss loop over those elements).
  static void evaluate_linear(Model& m, const Eigen::VectorXd& u, Eigen::VectorXd& f_lin) {
    m.evaluate_linear(u, f_lin);
  }
  /// Internal force [N] of the nonlinear-material elements only (their trial
  /// states updated, the linear elements' left alone) and, if `tangent` is
  /// non-null, the consistent tangent of the WHOLE model, K_lin +
  /// K_nonlinear(u), on the pattern. evaluate_linear + evaluate_nonlinear give
  /// Model::evaluate() to round-off.
  static void evaluate_nonlinear(Model& m, const Eigen::VectorXd& u, Eigen::VectorXd& f_nl,
                                 SparseMatrix* tangent) {
    m.evaluate_nonlinear(u, f_nl, tangent);
  }
  /// Records that the committed state of the linear-elastic elements is the one
  /// at displacement u [m] (a solver that used evaluate_nonlinear commits this
  /// way); their Gauss-point states are computed when next read
  /// (material_points(), nodal_stress(), evaluate(), ...).
  static void defer_linear_points(Model& m, const Eigen::VectorXd& u) { m.defer_linear_points(u); }

  // ---- elastic steps of the nonlinear elements ---------------------------------
  /// True if, for the total displacement u [m], every Gauss point of every
  /// nonlinear-material element provably stays elastic from its committed state,
  /// so that the nonlinear elements' internal force is linear in u between the
  /// committed displacement and u (f(u) = f(u_c) + K_0 (u - u_c) on them). A
  /// sufficient test, no Gauss loop: per element, the nodal displacement change
  /// since the committed state less its mean (a translation strains nothing),
  /// against the smallest distance to the yield cone of the committed points
  /// over the Lipschitz bound of the yield function in that change (docs/notes/
  /// fem.md, "elastic steps"). False if some nonlinear material is not
  /// Drucker–Prager, if the displacement of the committed states is not known
  /// (after set_initial_stress(), reset_strains_keep_stress(),
  /// material_points_mutable()) or if a trial state is pending (an evaluation
  /// not yet committed or reverted). Costs about one gather of u per element.
  [[nodiscard]] static bool nonlinear_stays_elastic(Model& m, const Eigen::VectorXd& u) {
    return m.nonlinear_stays_elastic(u);
  }
  /// Records that the nonlinear elements' state is the elastic one at
  /// displacement u [m], from the committed states (a solver that found
  /// nonlinear_stays_elastic(u) and skipped the evaluation commits this way):
  /// the committed states stay as they are (their displacement too, so that the
  /// next test measures from them), material_points() returns the elastic
  /// update at u, and an evaluation starts from them (the same trial stress).
  /// Throws std::logic_error if a trial state is pending or the committed
  /// states' displacement is unknown.
  static void defer_nonlinear_points(Model& m, const Eigen::VectorXd& u) {
    m.defer_nonlinear_points(u);
  }
  /// The committed Gauss-point states as held (the nonlinear elements' at
  /// held_points_displacement(), see defer_nonlinear_points()): with that
  /// displacement, what a bit-exact snapshot needs.
  [[nodiscard]] static const std::vector<MaterialPoint>& held_points(const Model& m) {
    return m.held_points();
  }
  /// Displacement [m] at which the held states of the nonlinear elements were
  /// computed (empty: unknown).
  [[nodiscard]] static const Eigen::VectorXd& held_points_displacement(const Model& m) {
    return m.held_points_displacement();
  }
  /// Restores held states (as held_points(), at displacement `at`, empty if
  /// unknown) for a model now at displacement u [m]: where `at` differs from u
  /// the nonlinear elements' states are deferred to u (defer_nonlinear_points()).
  /// Throws std::invalid_argument on a size mismatch.
  static void restore_held_points(Model& m, const std::vector<MaterialPoint>& points,
                                  const Eigen::VectorXd& at, const Eigen::VectorXd& u) {
    m.restore_held_points(points, at, u);
  }
};

}  // namespace trackbed::continuum::detail
