#include "trackbed/continuum/static_solver.hpp"

#include "newton.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace trackbed::continuum {
namespace {

void zero_constrained(Eigen::VectorXd& r, const std::vector<std::uint8_t>& c) {
  for (std::size_t i = 0; i < c.size(); ++i)
    if (c[i]) r[static_cast<Eigen::Index>(i)] = 0.0;
}

void check_size(const Model& model, const Eigen::VectorXd& f, const char* who) {
  if (f.size() != static_cast<Eigen::Index>(model.dof_count()))
    throw std::invalid_argument(
        fmt::format("{}: the load vector has {} entries, expected {} (3 per node)", who, f.size(),
                    model.dof_count()));
}

}  // namespace

Eigen::VectorXd solve_linear_static(Model& model, const Eigen::VectorXd& f_ext) {
  if (!model.is_linear())
    throw std::invalid_argument(
        "solve_linear_static: the model has a nonlinear material; use StaticSolver");
  check_size(model, f_ext, "solve_linear_static");
  const auto& c = model.constrained();
  Eigen::VectorXd u = Eigen::VectorXd::Zero(f_ext.size());
  for (std::size_t i = 0; i < c.size(); ++i)
    if (c[i]) u[static_cast<Eigen::Index>(i)] = model.prescribed()[static_cast<Eigen::Index>(i)];
  // One Newton step from the committed state is exact for a linear model; the
  // internal force includes any initial (geostatic) stress.
  Eigen::VectorXd f_int;
  model.evaluate(u, f_int, nullptr);
  Eigen::VectorXd r = f_ext - f_int;
  zero_constrained(r, c);
  // Only the free-DOF block is factorised (no copy, no identity rows).
  const SparseMatrix& k = model.elastic_stiffness();
  SparseFactorization factor;
  factor.factorize(k, c, true);
  const Eigen::VectorXd du = factor.solve(r);
  // A semi-definite matrix (missing constraints) may pass Cholesky with tiny
  // pivots: check the solution on the free rows.
  Eigen::VectorXd check = k * du - r;
  zero_constrained(check, c);
  const double err = check.norm();
  if (!(err <= 1e-6 * std::max(r.norm(), 1e-300)) && r.norm() > 0.0)
    throw std::runtime_error(fmt::format(
        "solve_linear_static: the stiffness matrix is singular (relative residual {:.3g}); "
        "constrain every rigid-body motion",
        err / r.norm()));
  u += du;
  model.evaluate(u, f_int, nullptr);
  model.commit();
  return u;
}

Eigen::VectorXd static_reactions(Model& model, const Eigen::VectorXd& u,
                                 const Eigen::VectorXd& f_ext) {
  check_size(model, f_ext, "static_reactions");
  Eigen::VectorXd f_int;
  model.evaluate(u, f_int, nullptr);
  model.revert();
  return f_int - f_ext;
}

StaticSolver::StaticSolver(Model& model, NewtonOptions options) : model_(model), options_(options) {
  if (options_.max_iterations < 1 || !(options_.residual_tolerance > 0.0) ||
      options_.energy_tolerance < 0.0 || options_.max_cutbacks < 0)
    throw std::invalid_argument(
        "StaticSolver: need max_iterations >= 1, residual_tolerance > 0, energy_tolerance >= 0, "
        "max_cutbacks >= 0");
  u_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  f_ = u_;
}

Eigen::VectorXd StaticSolver::reactions() { return static_reactions(model_, u_, f_); }

namespace detail {

/// The static residual r(u) = f - f_int(u) (free DOFs) of one load increment
/// and its solves, as an operator of the model for NewtonSolver (newton.hpp):
/// the tangent refactorised in every iteration, or (modified Newton, linear
/// models) the elastic stiffness factorised once per solve().
class StaticResidual {
 public:
  /// The residual against the load f [N] (kept by reference).
  StaticResidual(Model& model, const Eigen::VectorXd& f, bool tangent, SparseFactorization& factor,
                 bool& elastic_factor_ready)
      : model_(model),
        f_(f),
        tangent_(tangent),
        factor_(factor),
        elastic_factor_ready_(elastic_factor_ready) {}
  /// A static increment has no solution known without its residual.
  bool solved(const Eigen::VectorXd&, int, bool, StepReport&) { return false; }
  /// r = f - f_int(u) (free DOFs, the tangent assembled with it); the reference
  /// is max(|f|, |f_int|) [N].
  double residual(const Eigen::VectorXd& u, int, bool, Eigen::VectorXd& r) {
    model_.evaluate(u, f_int_, tangent_ ? &k_ : nullptr);
    r = f_ - f_int_;
    zero_constrained(r, model_.constrained());
    return std::max({f_.norm(), f_int_.norm(), 1e-300});
  }
  /// (No switch: the matrix is chosen for the whole solve.)
  void switch_to_tangent(const Eigen::VectorXd&) {}
  /// The tangent, or the elastic stiffness once; false if singular (the
  /// increment is cut back).
  bool prepare(bool, StepReport&) {
    const auto& c = model_.constrained();
    try {
      if (tangent_) {
        factor_.factorize(k_, c, model_.symmetric());
        elastic_factor_ready_ = false;
      } else if (!elastic_factor_ready_) {
        factor_.factorize(model_.elastic_stiffness(), c, true);
        elastic_factor_ready_ = true;
      }
    } catch (const std::runtime_error& e) {
      spdlog::debug("StaticSolver: factorisation failed: {}", e.what());
      return false;
    }
    return true;
  }
  /// The correction K^-1 r.
  [[nodiscard]] Eigen::VectorXd solve(const Eigen::VectorXd& r, bool) const {
    return factor_.solve(r);
  }

 private:
  Model& model_;
  const Eigen::VectorXd& f_;
  const bool tangent_;
  SparseFactorization& factor_;
  bool& elastic_factor_ready_;
  Eigen::VectorXd f_int_;
  SparseMatrix k_;
};

}  // namespace detail

bool StaticSolver::increment(const Eigen::VectorXd& f_target, const Eigen::VectorXd& uc_target,
                             StepReport& report) {
  const auto& c = model_.constrained();
  for (std::size_t i = 0; i < c.size(); ++i)
    if (c[i]) u_[static_cast<Eigen::Index>(i)] = uc_target[static_cast<Eigen::Index>(i)];
  detail::NewtonSettings settings;
  settings.options = options_;
  settings.tangent = !(options_.modified || model_.is_linear());
  detail::StaticResidual residual(model_, f_target, settings.tangent, factor_,
                                  elastic_factor_ready_);
  return detail::NewtonSolver(settings).solve(residual, u_, report).status ==
         detail::NewtonStatus::Converged;
}

std::vector<StepReport> StaticSolver::solve(const Eigen::VectorXd& f_ext, int steps) {
  check_size(model_, f_ext, "StaticSolver::solve");
  if (steps < 1)
    throw std::invalid_argument(
        fmt::format("StaticSolver::solve: steps must be >= 1, got {}", steps));
  const auto& c = model_.constrained();
  const Eigen::VectorXd f0 = f_;
  Eigen::VectorXd uc0 = u_, uc1 = u_;
  for (std::size_t i = 0; i < c.size(); ++i)
    if (c[i]) uc1[static_cast<Eigen::Index>(i)] = model_.prescribed()[static_cast<Eigen::Index>(i)];
  // The constraint set may have changed since the last solve: refactorise.
  elastic_factor_ready_ = false;
  std::vector<StepReport> reports;
  double lambda = 0.0, dlambda = 1.0 / steps;
  int cutbacks = 0;
  while (lambda < 1.0 - 1e-12) {
    dlambda = std::min(dlambda, 1.0 - lambda);
    const double l1 = (1.0 - lambda - dlambda < 1e-12) ? 1.0 : lambda + dlambda;
    const Eigen::VectorXd f1 = f0 + l1 * (f_ext - f0);
    const Eigen::VectorXd ucl = uc0 + l1 * (uc1 - uc0);
    const Eigen::VectorXd u_save = u_;
    StepReport rep;
    rep.load_factor = l1;
    if (increment(f1, ucl, rep)) {
      model_.commit();
      f_ = f1;
      lambda = l1;
      reports.push_back(std::move(rep));
    } else {
      model_.revert();
      u_ = u_save;
      if (++cutbacks > options_.max_cutbacks)
        throw std::runtime_error(fmt::format(
            "StaticSolver: no convergence at load factor {:.6g} after {} cut-backs (last residual "
            "{:.3e} N); the load may exceed the limit load, or increase max_iterations / steps",
            l1, options_.max_cutbacks,
            rep.residual_norms.empty() ? 0.0 : rep.residual_norms.back()));
      dlambda *= 0.5;
      spdlog::debug("StaticSolver: cut-back to increment {:.3g}", dlambda);
    }
  }
  return reports;
}

Eigen::VectorXd geostatic_initialize(Model& model, const Eigen::Vector3d& g, int steps,
                                     NewtonOptions options) {
  Eigen::VectorXd f = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_gravity(g, f);
  StaticSolver solver(model, options);
  solver.solve(f, steps);
  model.reset_strains_keep_stress();
  return f;
}

}  // namespace trackbed::continuum
