// Newmark / generalized-alpha time integration (DESIGN.md §4, issue 4):
// SDOF period elongation and zero amplitude decay of the average-acceleration
// rule, second-order convergence (also across save/restore), numerical
// dissipation of generalized-alpha, and the wave front of a confined column.
#include "trackbed/continuum/newmark.hpp"
#include "fem_box_mesh.hpp"

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include <cmath>
#include <numbers>
#include <sstream>

using namespace trackbed::continuum;
using trackbed::continuum::testing::box_mesh;

namespace {

/// One hex20 cube clamped at its base: the fundamental mode is a genuine SDOF
/// system, because linear Newmark keeps the modes of (M, K) decoupled.
struct Mode {
  Eigen::VectorXd shape;  // full-size, M-normalised, zero at constrained DOFs
  double omega = 0.0;     // rad/s
};

Model clamped_cube() {
  Model model(box_mesh(1, 1, 1, 1.0, 1.0, 1.0), {Region{LinearElastic{1e6, 0.25}, 1000.0}});
  model.fix_node_set("zmin", {true, true, true});
  return model;
}

Mode fundamental_mode(Model& model) {
  const auto& c = model.constrained();
  std::vector<Eigen::Index> free;
  for (std::size_t i = 0; i < c.size(); ++i)
    if (!c[i]) free.push_back(static_cast<Eigen::Index>(i));
  const Eigen::MatrixXd kd(model.elastic_stiffness()), md(model.mass());
  const auto nf = static_cast<Eigen::Index>(free.size());
  Eigen::MatrixXd kf(nf, nf), mf(nf, nf);
  for (Eigen::Index i = 0; i < nf; ++i)
    for (Eigen::Index j = 0; j < nf; ++j) {
      kf(i, j) = kd(free[static_cast<std::size_t>(i)], free[static_cast<std::size_t>(j)]);
      mf(i, j) = md(free[static_cast<std::size_t>(i)], free[static_cast<std::size_t>(j)]);
    }
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(kf, mf);
  Mode m;
  m.omega = std::sqrt(es.eigenvalues()[0]);
  m.shape = Eigen::VectorXd::Zero(kd.rows());
  for (Eigen::Index i = 0; i < nf; ++i)
    m.shape[free[static_cast<std::size_t>(i)]] = es.eigenvectors()(i, 0);
  return m;
}

/// Modal coordinate q = phi^T M u (phi M-normalised).
double modal(const Model& model, const Mode& m, const Eigen::VectorXd& u) {
  return m.shape.dot(model.mass() * u);
}

}  // namespace

TEST(Newmark, AverageAccelerationPeriodElongationAndNoAmplitudeDecay) {
  Model model = clamped_cube();
  const Mode mode = fundamental_mode(model);
  const double period = 2 * std::numbers::pi / mode.omega;
  const double big_omega = 0.3;  // omega * dt
  const double dt = big_omega / mode.omega;
  // Known result: the rule is the trapezoidal (Cayley) map, a rotation by
  // theta = 2 atan(Omega/2) per step in (omega q, v): T_num/T = Omega / theta.
  const double theta = 2 * std::atan(0.5 * big_omega);
  const double elongation = big_omega / theta;
  EXPECT_GT(elongation - 1.0, 7e-3);  // a visible effect: ~0.75 % here
  Newmark nm(model, DynamicOptions{});
  nm.initialize(0.0, 1e-3 * mode.shape);
  double max_phase_err = 0, max_amp_err = 0;
  const int steps = static_cast<int>(10 * period / dt);
  for (int n = 1; n <= steps; ++n) {
    nm.step(dt);
    const double q = modal(model, mode, nm.displacement()) / 1e-3;
    const double qd = modal(model, mode, nm.velocity()) / 1e-3;
    max_phase_err = std::max(max_phase_err, std::abs(q - std::cos(n * theta)));
    // Amplitude (energy) of the mode: q^2 + (qdot/omega)^2 = 1 for ever.
    max_amp_err = std::max(max_amp_err, std::abs(std::hypot(q, qd / mode.omega) - 1.0));
    // The mode stays pure (no leakage to other DOFs).
    EXPECT_LT((nm.displacement() - q * 1e-3 * mode.shape).norm(), 1e-9 * 1e-3 * mode.shape.norm());
  }
  EXPECT_LT(max_phase_err, 1e-9);
  EXPECT_LT(max_amp_err, 1e-10);
  // After 10 numerical periods the exact solution has drifted: a rule with the
  // exact period would fail the phase check above.
  EXPECT_GT(std::abs(std::cos(steps * big_omega) - std::cos(steps * theta)), 0.1);
}

namespace {

/// Error |q(T_end) - cos(omega T_end)| of the fundamental mode after `steps` steps
/// over a fixed horizon; with `split`, the run is saved half-way to a binary
/// stream and continued in a fresh model + solver restored from it.
double horizon_error(const NewmarkScheme& scheme, int steps, bool split, Eigen::VectorXd* u_end) {
  Model model = clamped_cube();
  const Mode mode = fundamental_mode(model);
  // 2.3 periods: not a multiple of the period, where the phase error's first
  // term would vanish and the error look higher-order.
  const double t_end = 2.3 * 2 * std::numbers::pi / mode.omega;
  const double dt = t_end / steps;
  DynamicOptions opt;
  opt.scheme = scheme;
  Newmark nm(model, opt);
  nm.initialize(0.0, 1e-3 * mode.shape);
  const int half = split ? steps / 2 : steps;
  for (int n = 0; n < half; ++n) nm.step(dt);
  Eigen::VectorXd u;
  if (split) {
    std::stringstream buf;
    nm.write(buf);
    Model model2 = clamped_cube();
    Newmark nm2(model2, opt);
    nm2.read(buf);
    for (int n = half; n < steps; ++n) nm2.step(dt);
    u = nm2.displacement();
  } else {
    u = nm.displacement();
  }
  if (u_end) *u_end = u;
  return std::abs(modal(model, mode, u) / 1e-3 - std::cos(mode.omega * t_end));
}

}  // namespace

TEST(Newmark, SecondOrderConvergenceAlsoAcrossSaveRestore) {
  for (const auto& [name, scheme] :
       {std::pair{"average acceleration", NewmarkScheme::average_acceleration()},
        std::pair{"generalized-alpha rho=0.8", NewmarkScheme::generalized_alpha(0.8)},
        std::pair{"HHT alpha=-0.1", NewmarkScheme::hht(-0.1)}}) {
    double prev = 0;
    for (int steps : {40, 80, 160, 320}) {
      Eigen::VectorXd u_split, u_plain;
      const double e = horizon_error(scheme, steps, true, &u_split);
      const double e_plain = horizon_error(scheme, steps, false, &u_plain);
      // Save/restore is bit-exact: the split run equals the uninterrupted one.
      EXPECT_TRUE((u_split.array() == u_plain.array()).all()) << name;
      EXPECT_EQ(e, e_plain);
      if (prev > 0) {
        const double order = std::log2(prev / e);
        EXPECT_NEAR(order, 2.0, 0.1)
            << name << " steps " << steps << " errors " << prev << " " << e;
      }
      prev = e;
    }
  }
}

TEST(Newmark, GeneralizedAlphaDampsHighFrequencies) {
  Model model = clamped_cube();
  const Mode mode = fundamental_mode(model);
  const double dt = 1000.0 / mode.omega;  // Omega = 1000: "infinite" frequency
  for (double rho : {0.0, 0.5}) {
    DynamicOptions opt;
    opt.scheme = NewmarkScheme::generalized_alpha(rho);
    Newmark nm(model, opt);
    nm.initialize(0.0, 1e-3 * mode.shape);
    for (int n = 0; n < 30; ++n) nm.step(dt);
    const double q = std::abs(modal(model, mode, nm.displacement())) / 1e-3;
    EXPECT_LT(q, std::max(1e-6, 40 * std::pow(rho, 30) * 30 * 30)) << "rho " << rho;
  }
  // The average-acceleration rule keeps the amplitude of the same mode.
  Newmark nm(model, DynamicOptions{});
  nm.initialize(0.0, 1e-3 * mode.shape);
  double amp = 0;
  for (int n = 0; n < 30; ++n) {
    nm.step(dt);
    amp = std::max(amp, std::abs(modal(model, mode, nm.displacement())) / 1e-3);
  }
  EXPECT_GT(amp, 0.99);
  EXPECT_THROW(NewmarkScheme::generalized_alpha(1.5), std::invalid_argument);
  EXPECT_THROW((Newmark(model, DynamicOptions{NewmarkScheme{0.25, 0.4, 0, 0}, {}, {}})),
               std::invalid_argument);
}

TEST(Newmark, RayleighMassDampingDecaysAtModalRate) {
  // C = a M: modal damping ratio zeta = a / (2 omega); the amplitude envelope
  // decays as exp(-zeta omega t) (time step small so the rule's error is tiny).
  Model model = clamped_cube();
  const Mode mode = fundamental_mode(model);
  const double zeta = 0.02, a = 2 * zeta * mode.omega;
  DynamicOptions opt;
  opt.damping.mass = a;
  Newmark nm(model, opt);
  nm.initialize(0.0, 1e-3 * mode.shape);
  const double period = 2 * std::numbers::pi / mode.omega;
  const double dt = period / 400;
  for (int n = 0; n < 4 * 400; ++n) nm.step(dt);
  const double q = modal(model, mode, nm.displacement()) / 1e-3;
  const double qd = modal(model, mode, nm.velocity()) / 1e-3;
  const double wd = mode.omega * std::sqrt(1 - zeta * zeta), t = nm.time();
  const double exact = std::exp(-zeta * mode.omega * t) *
                       (std::cos(wd * t) + zeta * mode.omega / wd * std::sin(wd * t));
  EXPECT_NEAR(q, exact, 2e-4);
  (void)qd;
}

TEST(Newmark, ConfinedColumnWaveFrontArrivesAtLOverC) {
  // Column 0.1 x 0.1 x L, lateral faces on rollers (1D strain), bottom fixed,
  // step pressure p on the top at t = 0. The compression front travels at the
  // constrained-modulus speed c = sqrt(E (1-nu) / ((1+nu)(1-2nu)) / rho); at the
  // fixed bottom it reflects and the reaction jumps from 0 to 2 p A.
  const double e = 25e6, nu = 0.3, rho = 2000.0, length = 4.0, p = 10e3, area = 0.01;
  Model model(box_mesh(1, 1, 40, 0.1, 0.1, length), {Region{LinearElastic{e, nu}, rho}});
  model.fix_node_set("xmin", {true, false, false});
  model.fix_node_set("xmax", {true, false, false});
  model.fix_node_set("ymin", {false, true, false});
  model.fix_node_set("ymax", {false, true, false});
  model.fix_node_set("zmin", {false, false, true});
  const double c = std::sqrt(e * (1 - nu) / ((1 + nu) * (1 - 2 * nu)) / rho);
  const double arrival = length / c;
  Eigen::VectorXd top = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_pressure(model.face_set("zmax"), p, top);
  DynamicOptions opt;
  opt.scheme = NewmarkScheme::generalized_alpha(0.6);  // damps the front's ringing
  Newmark nm(model, opt);
  nm.set_load([&](double, Eigen::VectorXd& f) { f = top; });
  nm.initialize();
  const double dt = 0.25 * (length / 40) / c;
  const auto& bottom = model.node_set("zmin");
  double t_cross = -1, prev_r = 0, prev_t = 0, max_before = 0;
  while (nm.time() < 1.4 * arrival) {
    nm.step(dt);
    const Eigen::VectorXd r = nm.reactions();
    double rz = 0;
    for (auto n : bottom) rz += r[3 * n + 2];
    const double rel = rz / (p * area);  // in units of the applied force p A
    if (nm.time() < 0.8 * arrival) max_before = std::max(max_before, std::abs(rel));
    if (t_cross < 0 && std::abs(rel) >= 1.0) {
      // linear interpolation of the crossing of half the reflected jump (2 p A)
      t_cross = prev_t + (nm.time() - prev_t) * (1.0 - std::abs(prev_r)) /
                             (std::abs(rel) - std::abs(prev_r));
    }
    prev_r = rel;
    prev_t = nm.time();
  }
  ASSERT_GT(t_cross, 0.0) << "the wave never reached the bottom";
  EXPECT_NEAR(t_cross, arrival, 0.03 * arrival);
  EXPECT_LT(max_before, 0.05);  // nothing arrives before the front (causality)
}
