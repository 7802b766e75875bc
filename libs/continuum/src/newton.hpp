#pragma once
/// \file
/// The Newton–Raphson iteration shared by the static and the dynamic solvers
/// (DESIGN.md §4; not installed): residual and energy norms, the iteration cap,
/// modified Newton with the switch to the consistent tangent when its linear
/// rate is too slow, and Broyden's rank-one updates of the reused factor's
/// inverse. The problem is an operator (a template parameter: no virtual call
/// in the iteration) that evaluates its residual and solves with its Jacobian;
/// the solver owns only the iteration's logic.
///
/// The operator `P` provides
///   bool solved(const Eigen::VectorXd& u, int it, bool tangent, StepReport& rep):
///       called first in each iteration with the current iterate; true when the
///       problem knows u to be its solution without another residual (a linear
///       model after one direct solve; it may mark that in rep). It may update its own state from u
///       (the dynamic kinematics).
///   double residual(const Eigen::VectorXd& u, int it, bool tangent, Eigen::VectorXd& r):
///       r = the residual at u, zero at constrained DOFs [N] (the tangent at u
///       assembled when `tangent`); returns the reference force norm [N] of
///       the relative tolerance.
///   void switch_to_tangent(const Eigen::VectorXd& u): re-evaluates the state
///       at u with its tangent (modified Newton switching to the tangent).
///   bool prepare(bool tangent, StepReport& rep): factorises what the next
///       solve needs (the tangent when `tangent`); false if that failed.
///   Eigen::VectorXd solve(const Eigen::VectorXd& r, bool tangent): the
///       correction J^-1 r with the prepared factor.

#include "trackbed/continuum/static_solver.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <vector>

namespace trackbed::continuum::detail {

/// What the iteration may do, fixed per solve.
struct NewtonSettings {
  NewtonOptions options;  ///< tolerances, caps, Broyden and switch controls
  /// Start with (and keep) the consistent tangent; false: the reused factor.
  bool tangent = false;
  /// Modified Newton may switch to the tangent (NewtonOptions::tangent_switch_iterations).
  bool tangent_switch = false;
  /// Broyden updates of the reused factor's inverse (NewtonOptions::broyden).
  bool broyden = false;
  /// The tangent is symmetric (the switch's budget, see NewtonOptions).
  bool symmetric = true;
  /// The energy test counts as met when the residual is below sqrt(energy
  /// tolerance) times the first one (the next correction's energy would meet it).
  bool energy_estimate = false;
  /// Every solve is exact (a linear problem): the energy test is not needed.
  bool exact = false;
};

/// How an iteration ended.
enum class NewtonStatus { Converged, NonFinite, IterationLimit, FactorizationFailed };

/// The end of NewtonSolver::solve: status, last iteration, residual and reference.
struct NewtonOutcome {
  NewtonStatus status = NewtonStatus::Converged;  ///< how it ended
  int iteration = 0;                              ///< index of the last iteration
  double residual = 0.0;                          ///< last ||r_free|| [N]
  double reference = 0.0;                         ///< its reference norm [N]
};

/// Newton–Raphson on an operator P (see the file comment).
class NewtonSolver {
 public:
  /// The iteration's controls.
  explicit NewtonSolver(const NewtonSettings& settings) : s_(settings) {}

  /// Iterates from u (updated in place) until converged or failed; the record
  /// goes into `rep` (residual and energy norms, iterations, converged).
  template <class P>
  NewtonOutcome solve(P& problem, Eigen::VectorXd& u, StepReport& rep) const;

 private:
  NewtonSettings s_;
};

template <class P>
NewtonOutcome NewtonSolver::solve(P& problem, Eigen::VectorXd& u, StepReport& rep) const {
  const NewtonOptions& o = s_.options;
  bool tangent = s_.tangent;
  double energy0 = 0.0, rn_prev = 0.0;
  // Broyden history (Kelley, Iterative Methods for Linear and Nonlinear
  // Equations, SIAM 1995, §7.3 brsol, full steps): the steps s_k and |s_k|^2.
  std::vector<Eigen::VectorXd> steps;
  std::vector<double> step_norms2;
  Eigen::VectorXd r;
  for (int it = 0;; ++it) {
    if (problem.solved(u, it, tangent, rep)) {
      rep.converged = true;
      return {NewtonStatus::Converged, it, 0.0, 0.0};
    }
    const double ref = problem.residual(u, it, tangent, r);
    const double rn = r.norm();
    rep.residual_norms.push_back(rn);
    if (!std::isfinite(rn)) return {NewtonStatus::NonFinite, it, rn, ref};
    const double tol = o.residual_tolerance * ref;
    // Energy criterion |du_k . r_k| <= etol |du_0 . r_0|. The energy of the
    // correction the current residual would give scales as (r / r_0)^2 times
    // the first one, so a residual below sqrt(etol) r_0 satisfies it without
    // that extra iteration.
    const double etol = o.energy_tolerance;
    const bool energy_ok =
        etol <= 0.0 || rep.energy_norms.empty() || rep.energy_norms.back() <= etol * energy0 ||
        (s_.energy_estimate && rn <= std::sqrt(etol) * rep.residual_norms.front());
    if ((rn <= tol && (energy_ok || s_.exact)) || rn == 0.0) {
      rep.converged = true;
      return {NewtonStatus::Converged, it, rn, ref};
    }
    if (it >= o.max_iterations) return {NewtonStatus::IterationLimit, it, rn, ref};
    if (s_.tangent_switch && !tangent && it >= (s_.broyden ? 3 : 2)) {
      // Linear convergence at rate q = r_k / r_{k-1}: about
      // log(tol / r_k) / log(q) more iterations.
      const double q = rn / rn_prev;
      // A non-symmetric tangent (non-associated plasticity) is factorised by
      // SparseLU, which costs far more than the switch's rule of thumb (a
      // Cholesky of the tangent ~ 10 modified iterations): measured on the
      // reference mesh 2-3 s against 11 ms per modified iteration. There the
      // switch waits until the modified iterations diverge or would run out of
      // max_iterations.
      const double budget = s_.symmetric ? static_cast<double>(o.tangent_switch_iterations)
                                         : static_cast<double>(o.max_iterations - it);
      const bool slow = q >= 1.0 || (rn > tol && std::log(tol / rn) / std::log(q) > budget);
      if (slow) {
        tangent = true;
        problem.switch_to_tangent(u);  // same trial state, now with its tangent
      }
    }
    rn_prev = rn;
    if (!problem.prepare(tangent, rep)) return {NewtonStatus::FactorizationFailed, it, rn, ref};
    Eigen::VectorXd du = problem.solve(r, tangent);
    if (s_.broyden && !tangent) {
      // du = -B0^-1 F (F = -r); the inverse of the Broyden-updated matrix
      // applied to F through the stored steps.
      if (static_cast<int>(steps.size()) >= std::max(1, o.broyden_memory)) {
        steps.clear();
        step_norms2.clear();
      }
      const std::size_t n = steps.size();
      if (n > 0) {
        for (std::size_t k = 0; k + 1 < n; ++k)
          du += steps[k + 1] * (steps[k].dot(du) / step_norms2[k]);
        const double denom = 1.0 - steps[n - 1].dot(du) / step_norms2[n - 1];
        if (std::abs(denom) > 1e-8) {
          du /= denom;
        } else {  // degenerate update: restart from the plain direction
          du = problem.solve(r, tangent);
          steps.clear();
          step_norms2.clear();
        }
      }
      steps.push_back(du);
      step_norms2.push_back(du.squaredNorm());
    }
    u += du;
    const double energy = std::abs(du.dot(r));
    if (rep.energy_norms.empty()) energy0 = energy;
    rep.energy_norms.push_back(energy);
    rep.iterations = it + 1;
  }
}

}  // namespace trackbed::continuum::detail
