#include "trackbed/continuum/newmark.hpp"

#include "huge_pages.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <istream>
#include <ostream>
#include <stdexcept>
#include <utility>

namespace trackbed::continuum {
namespace {

void zero_constrained(Eigen::VectorXd& r, const std::vector<std::uint8_t>& c) {
  for (std::size_t i = 0; i < c.size(); ++i)
    if (c[i]) r[static_cast<Eigen::Index>(i)] = 0.0;
}

/// out = a * A + b * B on the common pattern (values only).
void combine(const SparseMatrix& a_mat, double a, const SparseMatrix& b_mat, double b,
             SparseMatrix& out) {
  if (out.nonZeros() != a_mat.nonZeros()) detail::zero_like(a_mat, out);
  const double* av = a_mat.valuePtr();
  const double* bv = b_mat.valuePtr();
  double* ov = out.valuePtr();
  const auto n = a_mat.nonZeros();
  for (Eigen::Index i = 0; i < n; ++i) ov[i] = a * av[i] + b * bv[i];
}

}  // namespace

NewmarkScheme NewmarkScheme::hht(double alpha) {
  if (!(alpha >= -1.0 / 3.0 && alpha <= 0.0))
    throw std::invalid_argument(
        fmt::format("NewmarkScheme::hht: alpha must lie in [-1/3, 0], got {}", alpha));
  return {0.25 * (1.0 - alpha) * (1.0 - alpha), 0.5 - alpha, 0.0, -alpha};
}

NewmarkScheme NewmarkScheme::generalized_alpha(double rho) {
  if (!(rho >= 0.0 && rho <= 1.0))
    throw std::invalid_argument(
        fmt::format("NewmarkScheme::generalized_alpha: rho_inf must lie in [0, 1], got {}", rho));
  const double am = (2.0 * rho - 1.0) / (rho + 1.0), af = rho / (rho + 1.0);
  const double g = 0.5 - am + af;
  return {0.25 * (1.0 - am + af) * (1.0 - am + af), g, am, af};
}

void NewmarkScheme::validate() const {
  if (!(beta > 0.0))
    throw std::invalid_argument(
        fmt::format("NewmarkScheme: beta must be > 0 for the implicit solver, got {}", beta));
  if (!(gamma >= 0.5))
    throw std::invalid_argument(
        fmt::format("NewmarkScheme: gamma must be >= 1/2 (else amplitude growth), got {}", gamma));
  if (alpha_m == 0.0 && alpha_f == 0.0) {
    // Plain Newmark: conditional stability is allowed (linear acceleration, Fox–Goodwin).
    return;
  }
  if (!(alpha_m <= alpha_f && alpha_f <= 0.5))
    throw std::invalid_argument(fmt::format(
        "NewmarkScheme: generalized-alpha needs alpha_m <= alpha_f <= 1/2, got alpha_m = {}, "
        "alpha_f = {}",
        alpha_m, alpha_f));
  if (!(beta >= 0.25 + 0.5 * (alpha_f - alpha_m) - 1e-14))
    throw std::invalid_argument(fmt::format(
        "NewmarkScheme: generalized-alpha needs beta >= 1/4 + (alpha_f - alpha_m)/2, got {}",
        beta));
}

Newmark::Newmark(Model& model, DynamicOptions options) : model_(model), options_(options) {
  options_.scheme.validate();
  if (!(options_.damping.mass >= 0.0 && options_.damping.stiffness >= 0.0))
    throw std::invalid_argument("Newmark: Rayleigh damping coefficients must be >= 0");
  const auto n = static_cast<Eigen::Index>(model.dof_count());
  extra_ = Eigen::VectorXd::Zero(n);
  state_.u = state_.v = state_.a = state_.f_ext = state_.f_int = Eigen::VectorXd::Zero(n);
}

void Newmark::set_extra_force(const Eigen::VectorXd& f) {
  if (f.size() != extra_.size())
    throw std::invalid_argument(fmt::format(
        "Newmark::set_extra_force: {} entries, expected {} (3 per node)", f.size(), extra_.size()));
  extra_ = f;
}

void Newmark::external(double t, Eigen::VectorXd& f) const {
  f.setZero(extra_.size());
  if (load_) load_(t, f);
  if (f.size() != extra_.size())
    throw std::invalid_argument("Newmark: the load function changed the size of f");
}

const SymmetricProduct& Newmark::product(SymmetricProduct& p, const SparseMatrix& a) {
  // The model's matrices are assembled once and never move or change: bound
  // (and checked for exact symmetry) on first use.
  if (p.matrix() != &a) p = SymmetricProduct(a);
  return p;
}

void Newmark::damping_times(const Eigen::VectorXd& v, Eigen::VectorXd& out) const {
  out.setZero(v.size());
  if (options_.damping.mass == 0.0 && options_.damping.stiffness == 0.0) return;
  Eigen::VectorXd t;
  if (options_.damping.mass != 0.0) {
    product(mass_product_, model_.mass()).apply(v, t);
    out.noalias() += options_.damping.mass * t;
  }
  if (options_.damping.stiffness != 0.0) {
    product(stiffness_product_, model_.elastic_stiffness()).apply(v, t);
    out.noalias() += options_.damping.stiffness * t;
  }
}

void Newmark::initialize(double t0, const Eigen::VectorXd& u0, const Eigen::VectorXd& v0) {
  const auto n = extra_.size();
  if ((u0.size() != 0 && u0.size() != n) || (v0.size() != 0 && v0.size() != n))
    throw std::invalid_argument(
        fmt::format("Newmark::initialize: u0 and v0 need {} entries (or none)", n));
  const auto& c = model_.constrained();
  state_.time = t0;
  state_.step = 0;
  state_.u = u0.size() ? u0 : Eigen::VectorXd::Zero(n);
  state_.v = v0.size() ? v0 : Eigen::VectorXd::Zero(n);
  for (std::size_t i = 0; i < c.size(); ++i)
    if (c[i]) {
      state_.u[static_cast<Eigen::Index>(i)] = model_.prescribed()[static_cast<Eigen::Index>(i)];
      state_.v[static_cast<Eigen::Index>(i)] = 0.0;
    }
  (void)model_.elastic_stiffness();  // assemble once (damping, linear steps)
  state_.linear_u = state_.u;
  if (split()) {
    Eigen::VectorXd f_nl;
    model_.evaluate_linear(state_.u, state_.linear_f);
    model_.evaluate_nonlinear(state_.u, f_nl, nullptr);
    state_.f_int = state_.linear_f + f_nl;
  } else {
    model_.evaluate(state_.u, state_.f_int, nullptr);
    state_.linear_f = state_.f_int;
  }
  model_.commit();
  external(t0, state_.f_ext);
  Eigen::VectorXd cv;
  damping_times(state_.v, cv);
  state_.extra_applied = extra_;
  mass_factor_ = SparseFactorization();  // the constraints may have changed
  mass_components_ = ComponentwiseFactorization();
  mass_mirror_ = SymmetryAdaptedFactorization();
  state_.a_force.resize(0);
  acceleration_valid_ = false;
  Eigen::VectorXd rhs = state_.f_ext + extra_ - cv - state_.f_int;
  zero_constrained(rhs, c);
  state_.a = Eigen::VectorXd::Zero(n);
  if (rhs.norm() > 0.0) {
    SparseFactorization mf;
    try {
      mf.factorize(model_.mass(), c, true);
    } catch (const std::runtime_error&) {
      throw std::runtime_error(
          "Newmark::initialize: the mass matrix is singular (a region with zero density?); the "
          "initial acceleration cannot be computed");
    }
    state_.a = mf.solve(rhs);
  }
  factor_dt_ = -1.0;
  initialized_ = true;
}

const std::vector<MirrorPlane>& Newmark::mirror_planes() const {
  if (!mirror_searched_) {
    mirror_planes_ = find_mirror_planes(model_.mesh());
    mirror_searched_ = true;
  }
  return mirror_planes_;
}

Eigen::VectorXd Newmark::mass_solve(const Eigen::VectorXd& f) const {
  const auto& c = model_.constrained();
  if (!mass_factor_.ready() && !mass_components_.ready() && !mass_mirror_.ready()) {
    try {
      // By mirror symmetry where the mesh has it (the blocks of m (x) I_3 stay
      // decoupled by component), else three scalar factors of m (x) I_3.
      const bool mirror = options_.mirror_symmetry && !mirror_planes().empty() &&
                          mass_mirror_.factorize(model_.mass(), c, mirror_planes_);
      if (!mirror && !mass_components_.factorize(model_.mass(), c))
        mass_factor_.factorize(model_.mass(), c, true);
    } catch (const std::runtime_error&) {
      throw std::runtime_error(
          "Newmark: the mass matrix is singular (a region with zero density?); "
          "ExtraForceSampling::HeldConstant needs a positive definite mass");
    }
  }
  Eigen::VectorXd rhs = f;
  zero_constrained(rhs, c);  // the solves return b at constrained DOFs
  return mass_mirror_.ready()       ? mass_mirror_.solve(rhs)
         : mass_components_.ready() ? mass_components_.solve(rhs)
                                    : mass_factor_.solve(rhs);
}

const Eigen::VectorXd& Newmark::acceleration() const {
  if (state_.a_force.size() == 0 || state_.a_force.cwiseAbs().maxCoeff() == 0.0) return state_.a;
  if (!acceleration_valid_) {
    acceleration_ = state_.a + mass_solve(state_.a_force);
    acceleration_valid_ = true;
  }
  return acceleration_;
}

bool Newmark::split() const {
  return options_.split_linear && !model_.is_linear() && model_.has_linear_blocks();
}

void Newmark::internal_force(const Eigen::VectorXd& u, Eigen::VectorXd& f, SparseMatrix* kt) {
  if (model_.is_linear()) {
    product(stiffness_product_, model_.elastic_stiffness()).apply(u - state_.linear_u, f);
    f += state_.linear_f;
  } else if (split()) {
    model_.evaluate_nonlinear(u, f, kt);
    Eigen::VectorXd kd;
    product(linear_product_, model_.linear_stiffness_compressed()).apply(u - state_.linear_u, kd);
    f += kd;
    f += state_.linear_f;
  } else {
    model_.evaluate(u, f, kt);
  }
}

StepReport Newmark::step(double dt) {
  if (!initialized_) initialize();
  if (!(dt > 0.0) || !std::isfinite(dt))
    throw std::invalid_argument(fmt::format("Newmark::step: dt must be > 0, got {}", dt));
  const auto& s = options_.scheme;
  const auto& c = model_.constrained();
  const bool linear = model_.is_linear();
  const bool modified = options_.newton.modified || linear;
  const double am = s.alpha_m, af = s.alpha_f, beta = s.beta, gamma = s.gamma;
  const double t1 = state_.time + dt;
  const double c0 = 1.0 / (beta * dt * dt);
  // Jacobian dR/du_{n+1} = cm M + ck0 K_0 + (1 - af) K_t  (C = a_M M + a_K K_0).
  const double cg = (1.0 - af) * gamma / (beta * dt);
  const double cm = (1.0 - am) * c0 + cg * options_.damping.mass;
  const double ck0 = cg * options_.damping.stiffness;
  const SparseMatrix& k0 = model_.elastic_stiffness();
  const SparseMatrix& m = model_.mass();

  Eigen::VectorXd f1;
  external(t1, f1);
  acceleration_valid_ = false;
  // gamma = 2 beta: v_{n+1} does not depend on a_n (its coefficient 1 - gamma /
  // (2 beta) vanishes), so HeldConstant's acceleration jumps can be deferred.
  const bool defer = gamma == 2.0 * beta;
  if (options_.extra_force_sampling == ExtraForceSampling::HeldConstant) {
    // The extra force changes at t_n: the acceleration there jumps so that the
    // balance at t_n holds with the new force, M (a_n' - a_n) = f_new - f_old.
    if (state_.extra_applied.size() != extra_.size()) state_.extra_applied = extra_;
    Eigen::VectorXd jump = extra_ - state_.extra_applied;
    zero_constrained(jump, c);
    if (jump.cwiseAbs().maxCoeff() > 0.0) {
      if (defer) {
        if (state_.a_force.size() != jump.size())
          state_.a_force = Eigen::VectorXd::Zero(jump.size());
        state_.a_force += jump;
      } else {
        state_.a += mass_solve(jump);
      }
    }
    state_.extra_applied = extra_;
  }
  // The deferred jumps G (a_n = a + M^-1 G): a_{n+1} = a1 - (1/(2 beta) - 1) M^-1 G,
  // v_{n+1} = v1 + dt (1 - gamma / (2 beta)) M^-1 G = v1, and the inertia force
  // M ((1 - am) a_{n+1} + am a_n) = M ((1 - am) a1 + am a) + g_inertia G.
  const bool deferred =
      state_.a_force.size() == state_.a.size() && state_.a_force.cwiseAbs().maxCoeff() > 0.0;
  if (deferred && !defer) {  // a state saved by the deferring scheme, stepped by another
    state_.a += mass_solve(state_.a_force);
    state_.a_force.resize(0);
  }
  const double g_inertia = am - (1.0 - am) * (0.5 / beta - 1.0);
  const Eigen::VectorXd f_alpha = (1.0 - af) * f1 + af * state_.f_ext + extra_;
  const Eigen::VectorXd& un = state_.u;
  const Eigen::VectorXd& vn = state_.v;
  const Eigen::VectorXd& an = state_.a;
  Eigen::VectorXd u = un, a1, v1, f_int, cv, r;
  for (std::size_t i = 0; i < c.size(); ++i)
    if (c[i]) u[static_cast<Eigen::Index>(i)] = model_.prescribed()[static_cast<Eigen::Index>(i)];

  if (modified && factor_dt_ != dt) {
    SparseMatrix j;
    combine(m, cm, k0, ck0 + (1.0 - af), j);
    mirror_used_ = options_.mirror_symmetry && !mirror_planes().empty() &&
                   mirror_factor_.factorize(j, c, mirror_planes_);
    if (!mirror_used_) factor_.factorize(j, c, true);
    factor_dt_ = dt;
  }
  SparseMatrix kt, j;
  StepReport rep;
  rep.load_factor = t1;
  double energy0 = 0.0, rn_prev = 0.0;
  // Full Newton: the tangent in every iteration. Modified Newton: the reused
  // elastic factor, until its linear rate predicts too many iterations.
  bool tangent = !modified;
  const int switch_after = options_.newton.tangent_switch_iterations;
  // Broyden history (Kelley, Iterative Methods for Linear and Nonlinear
  // Equations, SIAM 1995, §7.3 brsol, full steps): the steps s_k and |s_k|^2.
  const bool broyden = modified && !linear && options_.newton.broyden;
  std::vector<Eigen::VectorXd> steps;
  std::vector<double> step_norms2;
  // The internal force at the start u = u_n (prescribed values unchanged) is
  // the stored f_int(u_n) of the last converged state: a linear model's first
  // residual then needs no product with K_0, and a modified-Newton step of a
  // nonlinear one no element evaluation (its Gauss points' trial states are
  // the committed ones until the first correction is evaluated).
  bool start_is_un = (linear || modified) && state_.f_int.size() == un.size();
  bool evaluated = false;  // some element evaluation set the Gauss points' trial states
  for (std::size_t i = 0; i < c.size() && start_is_un; ++i)
    if (c[i]) start_is_un = u[static_cast<Eigen::Index>(i)] == un[static_cast<Eigen::Index>(i)];
  // Elastic steps: after the first plain correction of the elastic factor, no
  // element evaluated yet, the step is linear if no nonlinear point can yield.
  const bool elastic_candidate = options_.elastic_steps && !linear && modified && start_is_un;
  bool elastic_step = false;
  for (int it = 0;; ++it) {
    a1 = c0 * (u - un - dt * vn) - (0.5 / beta - 1.0) * an;
    v1 = vn + dt * ((1.0 - gamma) * an + gamma * a1);
    if (elastic_candidate && it == 1 && !evaluated && !tangent && rep.tangent_iterations == 0 &&
        model_.nonlinear_stays_elastic(u)) {
      // The residual is linear in u with the reused factor's matrix as its exact
      // Jacobian: one solve is exact (its residual is round-off), and the internal
      // force of the new state is the elastic extrapolation from u_n.
      product(stiffness_product_, k0).apply(u - un, f_int);
      f_int += state_.f_int;
      rep.converged = true;
      rep.elastic = true;
      elastic_step = true;
      break;
    }
    if (linear && it == 1) {
      // One direct solve is exact for a linear model: its residual now is
      // round-off, so only the internal force of the new state is evaluated
      // (no inertia, damping and residual products).
      internal_force(u, f_int, nullptr);
      rep.converged = true;
      break;
    }
    if (it == 0 && start_is_un && (linear || !tangent)) {
      f_int = state_.f_int;
    } else {
      internal_force(u, f_int, tangent && !linear ? &kt : nullptr);
      evaluated = true;
    }
    damping_times((1.0 - af) * v1 + af * vn, cv);
    Eigen::VectorXd inertia = product(mass_product_, m) * ((1.0 - am) * a1 + am * an);
    if (state_.a_force.size() == inertia.size()) inertia += g_inertia * state_.a_force;
    const Eigen::VectorXd fint_alpha = (1.0 - af) * f_int + af * state_.f_int;
    r = f_alpha - inertia - cv - fint_alpha;
    zero_constrained(r, c);
    const double rn = r.norm();
    rep.residual_norms.push_back(rn);
    if (!std::isfinite(rn))
      throw std::runtime_error(fmt::format("Newmark: non-finite residual at t = {} s", t1));
    const double ref = std::max({f_alpha.norm(), inertia.norm(), fint_alpha.norm(), 1e-300});
    const double tol = options_.newton.residual_tolerance * ref;
    // Energy criterion |du_k . r_k| <= etol |du_0 . r_0|. The energy of the
    // correction the current residual would give scales as (r / r_0)^2 times
    // the first one, so a residual below sqrt(etol) r_0 satisfies it without
    // that extra iteration (an elastic step then converges after one solve).
    const double etol = options_.newton.energy_tolerance;
    const bool energy_ok = etol <= 0.0 || rep.energy_norms.empty() ||
                           rep.energy_norms.back() <= etol * energy0 ||
                           rn <= std::sqrt(etol) * rep.residual_norms.front();
    // (A linear model stops above, after its one direct solve.)
    if ((rn <= tol && (energy_ok || linear)) || rn == 0.0) {
      rep.converged = true;
      break;
    }
    if (it >= options_.newton.max_iterations)
      throw std::runtime_error(fmt::format(
          "Newmark: Newton did not converge at t = {} s in {} iterations (residual {:.3e} N, "
          "reference {:.3e} N); reduce dt or raise NewtonOptions::max_iterations",
          t1, it, rn, ref));
    if (modified && !linear && !tangent && switch_after > 0 && it >= (broyden ? 3 : 2)) {
      // Linear convergence at rate q = r_k / r_{k-1}: about
      // log(tol / r_k) / log(q) more iterations.
      const double q = rn / rn_prev;
      // A non-symmetric tangent (non-associated plasticity) is factorised by
      // SparseLU, which costs far more than the switch's rule of thumb (a
      // Cholesky of the tangent ~ 10 modified iterations): measured on the
      // reference mesh 2-3 s against 11 ms per modified iteration. There the
      // switch waits until the modified iterations diverge or would run out of
      // max_iterations.
      const double budget = model_.symmetric()
                                ? static_cast<double>(switch_after)
                                : static_cast<double>(options_.newton.max_iterations - it);
      const bool slow = q >= 1.0 || (rn > tol && std::log(tol / rn) / std::log(q) > budget);
      if (slow) {
        tangent = true;
        internal_force(u, f_int, &kt);  // same trial state, now with its tangent
      }
    }
    rn_prev = rn;
    SparseFactorization* solver = &factor_;
    if (tangent && !linear) {
      combine(m, cm, k0, ck0, j);
      const double* kv = kt.valuePtr();
      double* jv = j.valuePtr();
      for (Eigen::Index i = 0; i < j.nonZeros(); ++i) jv[i] += (1.0 - af) * kv[i];
      if (modified) {
        tangent_factor_.factorize(j, c, model_.symmetric());
        solver = &tangent_factor_;
      } else {
        factor_.factorize(j, c, model_.symmetric());
        factor_dt_ = -1.0;  // the reused factor is gone
        mirror_used_ = false;
      }
      ++rep.tangent_iterations;
    }
    // The reused factor may be held by symmetry blocks.
    auto solve = [&](const Eigen::VectorXd& rhs) {
      return solver == &factor_ && mirror_used_ ? mirror_factor_.solve(rhs) : solver->solve(rhs);
    };
    Eigen::VectorXd du = solve(r);
    if (broyden && !tangent) {
      // du = -B0^-1 F (F = -r); the inverse of the Broyden-updated matrix
      // applied to F through the stored steps.
      if (static_cast<int>(steps.size()) >= std::max(1, options_.newton.broyden_memory)) {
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
          du = solve(r);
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
  if (!linear) {
    // Converged at u_n without an evaluation: the state is the committed one.
    if (evaluated) {
      model_.commit();
    } else {
      model_.revert();
    }
    if (elastic_step) model_.defer_nonlinear_points(u);
    if (split()) model_.defer_linear_points(u);
  }
  if (state_.a_force.size() == a1.size()) state_.a_force *= -(0.5 / beta - 1.0);
  // (un, vn, an refer to these; they are not used below.)
  state_.u = std::move(u);
  state_.v = std::move(v1);
  state_.a = std::move(a1);
  state_.f_ext = std::move(f1);
  state_.f_int = std::move(f_int);
  state_.extra_applied = extra_;
  state_.time = t1;
  ++state_.step;
  return rep;
}

Eigen::VectorXd Newmark::reactions() const {
  Eigen::VectorXd cv;
  damping_times(state_.v, cv);
  return product(mass_product_, model_.mass()) * acceleration() + cv + state_.f_int - state_.f_ext -
         extra_;
}

void Newmark::update_material_points() {
  if (!model_.is_linear()) return;
  Eigen::VectorXd f;
  model_.evaluate(state_.u, f, nullptr);
  model_.commit();
}

DynamicState Newmark::save() const {
  DynamicState s = state_;
  s.extra_force = extra_;
  s.points = model_.held_points();
  s.points_u = model_.held_points_displacement();
  return s;
}

void Newmark::restore(const DynamicState& s) {
  const auto n = extra_.size();
  if (s.u.size() != n || s.v.size() != n || s.a.size() != n || s.f_ext.size() != n ||
      s.f_int.size() != n || s.extra_force.size() != n || s.linear_u.size() != n ||
      s.linear_f.size() != n || (s.extra_applied.size() != 0 && s.extra_applied.size() != n) ||
      s.points.size() != model_.held_points().size())
    throw std::invalid_argument(
        "Newmark::restore: the saved state does not belong to a model of this size");
  if ((s.a_force.size() != 0 && s.a_force.size() != n) ||
      (s.points_u.size() != 0 && s.points_u.size() != n))
    throw std::invalid_argument(
        "Newmark::restore: the saved state does not belong to a model of this size");
  state_ = s;
  state_.points.clear();
  state_.points_u.resize(0);
  acceleration_valid_ = false;
  extra_ = s.extra_force;
  if (state_.extra_applied.size() == 0) state_.extra_applied = extra_;
  model_.restore_held_points(s.points, s.points_u, s.u);
  (void)model_.elastic_stiffness();
  factor_dt_ = -1.0;
  initialized_ = true;
}

namespace {
constexpr char kMagic[8] = {'T', 'B', 'F', 'E', 'M', 'S', 'T', '4'};
constexpr char kMagicV3[8] = {'T', 'B', 'F', 'E', 'M', 'S', 'T', '3'};  // without points_u
constexpr char kMagicV2[8] = {'T', 'B', 'F', 'E', 'M', 'S', 'T', '2'};  // without a_force
constexpr char kMagicV1[8] = {'T', 'B', 'F', 'E', 'M', 'S', 'T', '1'};  // without extra_applied

void put(std::ostream& o, const void* p, std::size_t n) {
  o.write(static_cast<const char*>(p), static_cast<std::streamsize>(n));
}
void get(std::istream& i, void* p, std::size_t n) {
  i.read(static_cast<char*>(p), static_cast<std::streamsize>(n));
  if (!i) throw std::runtime_error("Newmark::read: truncated state stream");
}
void put_vec(std::ostream& o, const Eigen::VectorXd& v) {
  const std::int64_t n = v.size();
  put(o, &n, sizeof n);
  put(o, v.data(), sizeof(double) * static_cast<std::size_t>(n));
}
void get_vec(std::istream& i, Eigen::VectorXd& v, std::int64_t expect) {
  std::int64_t n = 0;
  get(i, &n, sizeof n);
  if (n != expect)
    throw std::runtime_error(
        fmt::format("Newmark::read: vector of {} entries, this model has {}", n, expect));
  v.resize(static_cast<Eigen::Index>(n));
  get(i, v.data(), sizeof(double) * static_cast<std::size_t>(n));
}
}  // namespace

void Newmark::write(std::ostream& out) const {
  const DynamicState s = save();
  put(out, kMagic, sizeof kMagic);
  put(out, &s.time, sizeof s.time);
  put(out, &s.step, sizeof s.step);
  for (const auto* v :
       {&s.u, &s.v, &s.a, &s.f_ext, &s.f_int, &s.extra_force, &s.linear_u, &s.linear_f})
    put_vec(out, *v);
  put_vec(out, s.extra_applied.size() ? s.extra_applied : s.extra_force);
  // + 0.0 turns -0.0 into +0.0: the corrector's a_force *= -(1/(2 beta) - 1)
  // makes negative zeros of a zero jump, which an uninterrupted run holding no
  // jumps (empty a_force, written as +0.0) does not have; equal values, but a
  // resumed run's state must be the same bytes.
  put_vec(out, s.a_force.size() ? Eigen::VectorXd(s.a_force.array() + 0.0)
                                : Eigen::VectorXd::Zero(s.a.size()));
  const std::int64_t np = static_cast<std::int64_t>(s.points.size());
  put(out, &np, sizeof np);
  for (const auto& p : s.points) {
    put(out, p.stress.data(), 6 * sizeof(double));
    put(out, p.strain.data(), 6 * sizeof(double));
    put(out, p.plastic_strain.data(), 6 * sizeof(double));
    put(out, &p.eq_plastic_strain, sizeof(double));
    const auto mode = static_cast<std::uint8_t>(p.mode);
    put(out, &mode, 1);
  }
  const std::int64_t has_points_u = s.points_u.size() != 0 ? 1 : 0;
  put(out, &has_points_u, sizeof has_points_u);
  if (has_points_u) put_vec(out, s.points_u);
  if (!out) throw std::runtime_error("Newmark::write: stream error");
}

void Newmark::read(std::istream& in) {
  char magic[8];
  get(in, magic, sizeof magic);
  const bool v1 = std::memcmp(magic, kMagicV1, sizeof magic) == 0;
  const bool v2 = std::memcmp(magic, kMagicV2, sizeof magic) == 0;
  const bool v3 = std::memcmp(magic, kMagicV3, sizeof magic) == 0;
  if (!v1 && !v2 && !v3 && std::memcmp(magic, kMagic, sizeof magic) != 0)
    throw std::runtime_error("Newmark::read: not a trackbed FE state (bad magic)");
  DynamicState s;
  get(in, &s.time, sizeof s.time);
  get(in, &s.step, sizeof s.step);
  const auto n = static_cast<std::int64_t>(extra_.size());
  for (auto* v : {&s.u, &s.v, &s.a, &s.f_ext, &s.f_int, &s.extra_force, &s.linear_u, &s.linear_f})
    get_vec(in, *v, n);
  if (!v1) get_vec(in, s.extra_applied, n);
  if (!v1 && !v2) get_vec(in, s.a_force, n);
  std::int64_t np = 0;
  get(in, &np, sizeof np);
  if (np != static_cast<std::int64_t>(model_.held_points().size()))
    throw std::runtime_error(fmt::format("Newmark::read: {} Gauss points, this model has {}", np,
                                         model_.held_points().size()));
  s.points.resize(static_cast<std::size_t>(np));
  for (auto& p : s.points) {
    get(in, p.stress.data(), 6 * sizeof(double));
    get(in, p.strain.data(), 6 * sizeof(double));
    get(in, p.plastic_strain.data(), 6 * sizeof(double));
    get(in, &p.eq_plastic_strain, sizeof(double));
    std::uint8_t mode = 0;
    get(in, &mode, 1);
    if (mode > 2) throw std::runtime_error("Newmark::read: bad yield mode");
    p.mode = static_cast<YieldMode>(mode);
  }
  if (!v1 && !v2 && !v3) {
    std::int64_t has_points_u = 0;
    get(in, &has_points_u, sizeof has_points_u);
    if (has_points_u != 0 && has_points_u != 1)
      throw std::runtime_error("Newmark::read: bad points_u flag");
    if (has_points_u) get_vec(in, s.points_u, n);
  }
  restore(s);
}

}  // namespace trackbed::continuum
