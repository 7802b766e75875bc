#pragma once
/// \file
/// Static solution (DESIGN.md §4): linear static and nonlinear static with load
/// steps, Newton–Raphson (residual and energy norms, iteration cap) and step
/// cut-back on divergence; geostatic initialisation.

#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/sparse_factorization.hpp"

#include <vector>

namespace trackbed::continuum {

/// Newton–Raphson controls shared by the static and dynamic solvers.
struct NewtonOptions {
  int max_iterations = 25;  ///< iteration cap per step
  /// Converged when ||r_free|| <= residual_tolerance * max(||f_ext_free||, ||reactions||,
  /// ||f_int||)
  double residual_tolerance = 1e-8;
  /// ... and |du . r| <= energy_tolerance * (first iteration's |du . r|); <= 0 disables
  /// the energy check.
  double energy_tolerance = 1e-14;
  /// Modified Newton: reuse the elastic (initial-stiffness) factorisation in every
  /// iteration and step instead of refactorising the consistent tangent.
  bool modified = false;
  int max_cutbacks = 6;  ///< halvings of a load increment before giving up
  /// Modified Newton in Newmark steps: when the observed linear rate
  /// r_k / r_{k-1} predicts more than this many further iterations to reach the
  /// tolerance (or the residual grows), the step switches to the consistent
  /// tangent (full Newton, refactorised each iteration) for its remaining
  /// iterations; the elastic factorisation is kept for the next steps. <= 0:
  /// pure modified Newton. A symmetric tangent (associated flow) is factorised
  /// by CHOLMOD and costs about 10 modified iterations on the reference mesh;
  /// a non-symmetric one (Drucker–Prager with psi != phi) needs an LU costing
  /// ~200, so the switch to it is taken only when the modified iterations
  /// diverge or would run out of max_iterations.
  int tangent_switch_iterations = 10;
  /// Modified Newton in Newmark steps: accelerate the iterations with the
  /// reused elastic factor by Broyden's rank-one updates of the inverse Jacobian
  /// (Kelley's brsol: the elastic factor is the initial matrix, the update
  /// needs only the stored steps): superlinear instead of linear convergence
  /// at one solve and a few vector operations per iteration; restarted after
  /// `broyden_memory` updates. false: plain modified Newton.
  bool broyden = true;
  int broyden_memory = 20;  ///< stored steps before a restart (>= 1)
};

/// Convergence record of one load step / time step.
struct StepReport {
  double load_factor = 0.0;            ///< static: lambda reached; dynamic: time [s]
  int iterations = 0;                  ///< Newton iterations
  bool converged = false;              ///< convergence reached
  std::vector<double> residual_norms;  ///< ||r_free|| before each iteration [N]
  std::vector<double> energy_norms;    ///< |du . r| of each iteration [J]
  /// Iterations that used a consistent-tangent factorisation (full Newton, or
  /// modified Newton after its switch).
  int tangent_iterations = 0;
};

/// Linear static solve of a linear model: K u = f with the model's constraints
/// (prescribed values included). Returns the full displacement vector [m].
/// Throws std::invalid_argument if the model is not linear or f has the wrong size.
Eigen::VectorXd solve_linear_static(Model& model, const Eigen::VectorXd& f_ext);

/// Reactions r = f_int(u) - f_ext [N] (full size; nonzero only at constrained
/// DOFs in equilibrium) from the model's committed state.
Eigen::VectorXd static_reactions(Model& model, const Eigen::VectorXd& u,
                                 const Eigen::VectorXd& f_ext);

/// Nonlinear static solver with load stepping. Stateful: each solve() starts
/// from the current displacement and applied load and ramps linearly to the
/// new load vector and the model's prescribed values.
class StaticSolver {
 public:
  /// Binds the solver to a model (kept by reference; it must outlive the solver).
  explicit StaticSolver(Model& model, NewtonOptions options = {});

  /// Ramps from the current load to f_ext [N] (and the current displacements at
  /// constrained DOFs to the model's prescribed values) in `steps` equal
  /// increments, halving an increment on divergence. Throws std::runtime_error
  /// if an increment cannot converge after the allowed cut-backs.
  std::vector<StepReport> solve(const Eigen::VectorXd& f_ext, int steps = 1);

  /// Current displacement [m].
  [[nodiscard]] const Eigen::VectorXd& displacement() const { return u_; }
  /// Currently applied external load [N].
  [[nodiscard]] const Eigen::VectorXd& load() const { return f_; }
  /// Reactions at the current state [N] (f_int - f_ext, full size).
  [[nodiscard]] Eigen::VectorXd reactions();
  /// Sets the displacement to zero keeping the load (used by the geostatic step).
  void reset_displacement() { u_.setZero(); }

 private:
  bool increment(const Eigen::VectorXd& f_target, const Eigen::VectorXd& uc_target,
                 StepReport& report);
  Model& model_;
  NewtonOptions options_;
  Eigen::VectorXd u_, f_;
  SparseFactorization factor_;
  bool elastic_factor_ready_ = false;
};

/// Geostatic initialisation (DESIGN.md §4): the self-weight under gravity g
/// [m/s^2] is applied in `steps` load steps (nonlinear static), then the
/// displacements and strains are reset to zero and the stresses kept, so that
/// traffic loading starts from the real stress state. Returns the gravity load
/// vector [N], which must stay applied in the analyses that follow.
Eigen::VectorXd geostatic_initialize(Model& model, const Eigen::Vector3d& g, int steps = 1,
                                     NewtonOptions options = {});

}  // namespace trackbed::continuum
