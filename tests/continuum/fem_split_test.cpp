// The fast paths of the FE solvers against the plain ones:
// - split evaluation (linear-elastic blocks by K_lin, only nonlinear elements
//   in the Gauss loop) equals the full evaluation to 1e-12 (force, tangent,
//   Gauss-point states), in a single evaluation and over plastic Newmark runs,
//   with a bit-exact save/restore;
// - the free-DOF factorisation equals the symmetric elimination to 1e-12 for
//   every fill ordering and follows a changed constraint set;
// - the Broyden-accelerated modified Newton reaches the full-Newton solution
//   in fewer iterations than plain modified Newton, and the tangent switch
//   rescues a stalled modified Newton;
// - the partial commit of the deferred regime and the stored geometry of the
//   nonlinear elements change no bit.
#include "fem_box_mesh.hpp"
#include "model_solver_access.hpp"
#include "trackbed/continuum/newmark.hpp"
#include "trackbed/continuum/sparse_factorization.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

using namespace trackbed::continuum;
using trackbed::continuum::detail::ModelSolverAccess;
using trackbed::continuum::testing::box_mesh;
using trackbed::continuum::testing::two_block_model;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

/// A smooth displacement field large enough to yield the Drucker–Prager layer.
Eigen::VectorXd yielding_field(const Model& model) {
  Eigen::VectorXd u(static_cast<Eigen::Index>(model.dof_count()));
  for (std::size_t n = 0; n < model.node_count(); ++n) {
    const Eigen::Vector3d& x = model.mesh().nodes[n];
    const auto i = static_cast<Eigen::Index>(3 * n);
    u[i] = 2e-3 * std::sin(3.0 * x.x() + x.z()) * x.z();
    u[i + 1] = 5e-4 * std::cos(2.0 * x.y() + x.x());
    u[i + 2] = -3e-3 * x.z() * x.z() * (1.0 + x.x());
  }
  return u;
}

double max_abs(const SparseMatrix& a) {
  return Eigen::Map<const Eigen::VectorXd>(a.valuePtr(), a.nonZeros()).cwiseAbs().maxCoeff();
}

}  // namespace

TEST(SplitEvaluation, EqualsFullEvaluation) {
  Model full = two_block_model(), split = two_block_model();
  const Eigen::VectorXd u = yielding_field(full);
  Eigen::VectorXd f_full, f_lin, f_nl;
  SparseMatrix k_full, k_split;
  full.evaluate(u, f_full, &k_full);
  full.commit();
  ModelSolverAccess::evaluate_linear(split, u, f_lin);
  ModelSolverAccess::evaluate_nonlinear(split, u, f_nl, &k_split);
  split.commit();
  int yielded = 0;
  for (const auto& p : full.material_points()) yielded += p.mode != YieldMode::Elastic;
  ASSERT_GT(yielded, 10) << "the field must yield the Drucker–Prager layer";
  EXPECT_LT((f_lin + f_nl - f_full).norm(), 1e-12 * f_full.norm());
  ASSERT_EQ(k_full.nonZeros(), k_split.nonZeros());
  const Eigen::Map<const Eigen::VectorXd> kf(k_full.valuePtr(), k_full.nonZeros()),
      ks(k_split.valuePtr(), k_split.nonZeros());
  EXPECT_LT((kf - ks).cwiseAbs().maxCoeff(), 1e-12 * max_abs(k_full));
  // K_lin u reproduces the linear blocks' force (zero initial stress).
  EXPECT_LT((ModelSolverAccess::linear_stiffness_compressed(split) * u - f_lin).norm(),
            1e-12 * f_lin.norm());
  EXPECT_LT((ModelSolverAccess::linear_stiffness(split) * u - f_lin).norm(), 1e-12 * f_lin.norm());
  // States: the linear blocks' points evaluated by evaluate_linear, the
  // nonlinear ones by evaluate_nonlinear, all equal to the full evaluation.
  const auto& pf = full.material_points();
  const auto& ps = split.material_points();
  double smax = 0.0;
  for (const auto& p : pf) smax = std::max(smax, p.stress.cwiseAbs().maxCoeff());
  for (std::size_t q = 0; q < pf.size(); ++q) {
    EXPECT_LT((pf[q].stress - ps[q].stress).cwiseAbs().maxCoeff(), 1e-12 * smax) << q;
    EXPECT_EQ(pf[q].mode, ps[q].mode) << q;
  }
}

TEST(SplitEvaluation, DeferredLinearPointsAreComputedWhenRead) {
  Model full = two_block_model(), split = two_block_model();
  const Eigen::VectorXd u = yielding_field(full);
  Eigen::VectorXd f;
  full.evaluate(u, f, nullptr);
  full.commit();
  ModelSolverAccess::evaluate_nonlinear(split, u, f, nullptr);
  split.commit();
  ModelSolverAccess::defer_linear_points(split, u);
  const auto& pf = full.material_points();
  const auto& ps = split.material_points();  // linear blocks computed here
  double smax = 0.0;
  for (const auto& p : pf) smax = std::max(smax, p.stress.cwiseAbs().maxCoeff());
  for (std::size_t q = 0; q < pf.size(); ++q) {
    EXPECT_LT((pf[q].stress - ps[q].stress).cwiseAbs().maxCoeff(), 1e-12 * smax) << q;
    EXPECT_LT((pf[q].strain - ps[q].strain).cwiseAbs().maxCoeff(),
              1e-12 * pf[q].strain.norm() + 1e-18);
  }
}

namespace {

struct SplitRun {
  Eigen::VectorXd u;
  std::vector<MaterialPoint> points;
  int iterations = 0;
  int tangent_iterations = 0;
};

SplitRun newmark_run(DynamicOptions opt, int steps, int split_at = -1, double psi_deg = 15.0,
                     double pressure = 150e3) {
  auto make = [&] { return two_block_model(psi_deg); };
  Model model = make();
  std::vector<FaceRef> load_faces;
  for (const auto& f : model.face_set("zmax"))
    if (f.element % 2 == 0) load_faces.push_back(f);
  Eigen::VectorXd top = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_pressure(load_faces, pressure, top);
  auto load = [top](double t, Eigen::VectorXd& f) { f = std::min(1.0, t / 0.01) * top; };
  Newmark nm(model, opt);
  nm.set_load(load);
  nm.initialize();
  SplitRun r;
  for (int s = 0; s < steps; ++s) {
    if (s == split_at) {
      std::stringstream buf;
      nm.write(buf);
      Model fresh = make();
      Newmark nm2(fresh, opt);
      nm2.set_load(load);
      nm2.read(buf);
      for (int k = s; k < steps; ++k) r.iterations += nm2.step(1e-3).iterations;
      r.u = nm2.displacement();
      r.points = fresh.material_points();
      return r;
    }
    const StepReport rep = nm.step(1e-3);
    r.iterations += rep.iterations;
    r.tangent_iterations += rep.tangent_iterations;
  }
  r.u = nm.displacement();
  r.points = model.material_points();
  return r;
}

DynamicOptions tight(bool modified) {
  DynamicOptions opt;
  opt.newton.modified = modified;
  opt.newton.max_iterations = 200;
  opt.newton.residual_tolerance = 1e-11;
  opt.newton.energy_tolerance = 0.0;
  return opt;
}

}  // namespace

TEST(SplitEvaluation, NewmarkSplitMatchesFullAndRestoresBitExact) {
  DynamicOptions with = tight(false), without = tight(false);
  without.split_linear = false;
  const SplitRun a = newmark_run(with, 16), b = newmark_run(without, 16);
  double eq = 0.0, smax = 0.0;
  for (const auto& p : b.points) {
    eq = std::max(eq, p.eq_plastic_strain);
    smax = std::max(smax, p.stress.cwiseAbs().maxCoeff());
  }
  ASSERT_GT(eq, 1e-4) << "the load must yield the soil";
  EXPECT_LT((a.u - b.u).norm(), 1e-9 * b.u.norm());
  for (std::size_t q = 0; q < a.points.size(); ++q)
    EXPECT_LT((a.points[q].stress - b.points[q].stress).cwiseAbs().maxCoeff(), 1e-8 * smax) << q;
  // Save half-way, restore into a fresh model: bit-identical continuation of
  // the solver state (u and the Drucker–Prager points). The linear blocks'
  // points are derived from u when read, from whichever state they were last
  // computed in, so they agree to round-off only.
  const SplitRun c = newmark_run(with, 16, 8);
  EXPECT_TRUE((a.u.array() == c.u.array()).all());
  const std::size_t linear_points = 2 * 27;  // elements 0 and 1 (block 0)
  for (std::size_t q = 0; q < a.points.size(); ++q) {
    if (q < linear_points)
      EXPECT_LT((a.points[q].stress - c.points[q].stress).cwiseAbs().maxCoeff(), 1e-12 * smax);
    else
      EXPECT_TRUE((a.points[q].stress.array() == c.points[q].stress.array()).all()) << q;
  }
}

TEST(ModifiedNewton, BroydenReachesFullNewtonSolutionInFewerIterations) {
  DynamicOptions broyden = tight(true), plain = tight(true);
  broyden.newton.tangent_switch_iterations = 0;  // pure (accelerated) modified Newton
  plain.newton.tangent_switch_iterations = 0;
  plain.newton.broyden = false;
  const SplitRun full = newmark_run(tight(false), 20);
  const SplitRun b = newmark_run(broyden, 20);
  const SplitRun p = newmark_run(plain, 20);
  EXPECT_EQ(b.tangent_iterations, 0);
  EXPECT_LT((b.u - full.u).norm(), 1e-8 * full.u.norm());
  EXPECT_LT((p.u - full.u).norm(), 1e-8 * full.u.norm());
  std::printf("iterations over 20 steps: full Newton %d, Broyden %d, plain modified %d\n",
              full.iterations, b.iterations, p.iterations);
  EXPECT_LT(b.iterations, p.iterations);
}

TEST(ModifiedNewton, TangentSwitchRescuesAStalledIteration) {
  // Plain modified Newton capped at 12 iterations per step cannot reach
  // 1e-11 under this load; with the tangent switch it converges, uses the
  // tangent in some iterations and matches full Newton.
  DynamicOptions capped = tight(true);
  capped.newton.broyden = false;
  capped.newton.max_iterations = 12;
  capped.newton.tangent_switch_iterations = 0;
  EXPECT_THROW(newmark_run(capped, 20), std::runtime_error);
  capped.newton.tangent_switch_iterations = 4;
  const SplitRun s = newmark_run(capped, 20);
  const SplitRun full = newmark_run(tight(false), 20);
  EXPECT_GT(s.tangent_iterations, 0);
  EXPECT_LT((s.u - full.u).norm(), 1e-8 * full.u.norm());
}

TEST(FreeDofFactorization, MatchesSymmetricEliminationForEveryOrdering) {
  Model model(box_mesh(3, 2, 2, 1.5, 1.0, 1.0), {Region{LinearElastic{1e3, 0.25}, 1.0}});
  model.fix_node_set("zmin", {true, true, true});
  model.fix_node_set("xmax", {true, false, false});
  const auto& c = model.constrained();
  const SparseMatrix& k = model.elastic_stiffness();
  Eigen::VectorXd b = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_gravity({0.3, -0.2, -9.81}, b);
  for (std::size_t i = 0; i < c.size(); ++i)
    if (c[i]) b[static_cast<Eigen::Index>(i)] = 0.01 * static_cast<double>(i % 7);
  SparseMatrix ke = k;
  eliminate_constraints(ke, c);
  SparseFactorization reference;
  reference.factorize(ke, true);
  const Eigen::VectorXd x_ref = reference.solve(b);
  for (const auto ordering : {FillOrdering::Automatic, FillOrdering::Amd, FillOrdering::Metis,
                              FillOrdering::Nesdis, FillOrdering::NodeAmd}) {
    SparseFactorization f(ordering);
    f.factorize(k, c, true);
    ASSERT_TRUE(f.is_cholesky());
    const Eigen::VectorXd x = f.solve(b);
    EXPECT_LT((x - x_ref).norm(), 1e-12 * x_ref.norm()) << static_cast<int>(ordering);
    for (std::size_t i = 0; i < c.size(); ++i)
      if (c[i]) {
        EXPECT_EQ(x[static_cast<Eigen::Index>(i)], b[static_cast<Eigen::Index>(i)]);
      }
    EXPECT_LT(f.factor_size(), static_cast<Eigen::Index>(model.dof_count()));
    // The LU path (non-symmetric flag) gives the same solution.
    SparseFactorization lu(ordering);
    lu.factorize(k, c, false);
    EXPECT_LT((lu.solve(b) - x_ref).norm(), 1e-10 * x_ref.norm());
  }
  // A changed constraint set is noticed: the reduced pattern is rebuilt.
  SparseFactorization f;
  f.factorize(k, c, true);
  model.fix_node_set("ymin", {false, true, false});
  SparseMatrix ke2 = k;
  eliminate_constraints(ke2, model.constrained());
  SparseFactorization reference2;
  reference2.factorize(ke2, true);
  f.factorize(k, model.constrained(), true);
  Eigen::VectorXd b2 = b;
  for (std::size_t i = 0; i < c.size(); ++i)
    if (model.constrained()[i]) b2[static_cast<Eigen::Index>(i)] = 0.0;
  const Eigen::VectorXd x2 = reference2.solve(b2);
  EXPECT_LT((f.solve(b2) - x2).norm(), 1e-12 * x2.norm());
}

TEST(ExtraForce, HeldConstantEqualsAConstantLoadFromTheStart) {
  // A linear column at rest; the force F on its top is (a) a load present
  // from t = 0 (M a0 = F), (b) an extra force set before the first step and
  // held constant (acceleration jump M^-1 F at t = 0): the same motion; (c) the
  // default end-of-step sampling ramps it over the first step instead.
  auto make = [] {
    Model m(box_mesh(1, 1, 4, 0.5, 0.5, 4.0), {Region{LinearElastic{30e6, 0.0}, 2000.0}});
    trackbed::continuum::testing::fix_box_rollers(m);
    return m;
  };
  Model ma = make(), mb = make(), mc = make();
  Eigen::VectorXd f = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(ma.dof_count()));
  ma.add_face_pressure(ma.face_set("zmax"), 1e5, f);
  Newmark a(ma);
  a.set_load([f](double, Eigen::VectorXd& out) { out = f; });
  a.initialize();
  DynamicOptions held;
  held.extra_force_sampling = ExtraForceSampling::HeldConstant;
  Newmark b(mb, held), c(mc);
  b.initialize();
  c.initialize();
  for (int s = 0; s < 30; ++s) {
    b.set_extra_force(f);
    c.set_extra_force(f);
    a.step(2e-4);
    b.step(2e-4);
    c.step(2e-4);
    EXPECT_LT((a.displacement() - b.displacement()).norm(), 1e-10 * a.displacement().norm()) << s;
    EXPECT_LT((a.velocity() - b.velocity()).norm(), 1e-10 * a.velocity().norm()) << s;
  }
  // The ramp of the default: half the first step's impulse is missing.
  EXPECT_GT((a.displacement() - c.displacement()).norm(), 1e-3 * a.displacement().norm());
  // Save/restore keeps the held force's bookkeeping: continuing is identical.
  std::stringstream buf;
  b.write(buf);
  Model md = make();
  Newmark d(md, held);
  d.read(buf);
  Eigen::VectorXd f2 = 0.5 * f;
  b.set_extra_force(f2);
  d.set_extra_force(f2);
  b.step(2e-4);
  d.step(2e-4);
  EXPECT_TRUE((b.displacement().array() == d.displacement().array()).all());
}

TEST(SplitEvaluation, PartialCommitKeepsWhatTheFullCopyKept) {
  // Model::commit()/revert() copy only the Drucker–Prager elements' points
  // while the linear blocks' states are deferred. Against a run that reads
  // material_points() after every step (which computes the linear points and
  // makes the next commit a full copy): u and every Drucker–Prager point bit
  // for bit, the linear points to round-off (computed from other committed
  // states).
  auto run = [](bool read_every_step) {
    Model model = two_block_model();
    std::vector<FaceRef> load_faces;
    for (const auto& f : model.face_set("zmax"))
      if (f.element % 2 == 0) load_faces.push_back(f);
    Eigen::VectorXd top = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
    model.add_face_pressure(load_faces, 150e3, top);
    Newmark nm(model, tight(true));
    nm.set_load([top](double t, Eigen::VectorXd& f) { f = std::min(1.0, t / 0.01) * top; });
    nm.initialize();
    double eq = 0.0;
    for (int s = 0; s < 16; ++s) {
      nm.step(1e-3);
      if (read_every_step)
        for (const auto& p : model.material_points()) eq = std::max(eq, p.eq_plastic_strain);
    }
    SplitRun r;
    r.u = nm.displacement();
    r.points = model.material_points();
    r.iterations = eq > 1e-4 ? 1 : 0;  // (the read run: the load yielded the soil)
    return r;
  };
  const SplitRun plain = run(false), read = run(true);
  ASSERT_EQ(read.iterations, 1) << "the load must yield the soil";
  EXPECT_TRUE((plain.u.array() == read.u.array()).all());
  double smax = 0.0;
  for (const auto& p : read.points) smax = std::max(smax, p.stress.cwiseAbs().maxCoeff());
  const std::size_t linear_points = 2 * 27;  // elements 0 and 1 (block 0)
  for (std::size_t q = 0; q < plain.points.size(); ++q) {
    const MaterialPoint &a = plain.points[q], &b = read.points[q];
    if (q < linear_points) {
      EXPECT_LT((a.stress - b.stress).cwiseAbs().maxCoeff(), 1e-12 * smax) << q;
      continue;
    }
    EXPECT_TRUE((a.stress.array() == b.stress.array()).all()) << q;
    EXPECT_TRUE((a.strain.array() == b.strain.array()).all()) << q;
    EXPECT_TRUE((a.plastic_strain.array() == b.plastic_strain.array()).all()) << q;
    EXPECT_EQ(a.eq_plastic_strain, b.eq_plastic_strain) << q;
    EXPECT_EQ(a.mode, b.mode) << q;
  }
}

TEST(SplitEvaluation, StoredGeometryOfNonlinearElementsIsTheComputedOne) {
  // Drucker–Prager elements use the stored dN/dx and det J; linear elements
  // compute them in the kernel. A Drucker–Prager block that stays elastic
  // (cohesion 1 GPa) updates its stresses with the same formula as
  // LinearElastic, so force and tangent must equal the linear model's bit for
  // bit (any difference in the stored geometry would show).
  Mesh mesh = box_mesh(2, 1, 2, 1.0, 0.25, 0.5);
  Model lin(mesh, {Region{LinearElastic{25e6, 0.3}, 2000.0}});
  Model dp(mesh, {Region{DruckerPrager{25e6, 0.3, 1e9, 15 * kDeg, 15 * kDeg}, 2000.0}});
  const Eigen::VectorXd u = 1e-3 * yielding_field(lin);
  Eigen::VectorXd f_lin, f_dp;
  SparseMatrix k_lin, k_dp;
  lin.evaluate(u, f_lin, &k_lin);
  dp.evaluate(u, f_dp, &k_dp);
  for (const auto& p : dp.material_points()) ASSERT_EQ(p.mode, YieldMode::Elastic);
  EXPECT_GT(f_lin.norm(), 0.0);
  EXPECT_TRUE((f_lin.array() == f_dp.array()).all());
  ASSERT_EQ(k_lin.nonZeros(), k_dp.nonZeros());
  EXPECT_TRUE(std::equal(k_lin.valuePtr(), k_lin.valuePtr() + k_lin.nonZeros(), k_dp.valuePtr()));
  // Twice (the second evaluation reads the stored geometry built by the first).
  dp.evaluate(u, f_dp, &k_dp);
  EXPECT_TRUE((f_lin.array() == f_dp.array()).all());
}
