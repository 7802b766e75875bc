// The two-way supernodal substitution of SparseFactorization::solve against
// CHOLMOD's serial cholmod_solve (solve_serial) on the same factor: the
// reference mesh's Newmark matrix (free DOFs, node METIS) and a small box
// mesh: 1e-12 relative, repeatable bit for bit on 2 threads, cholmod_solve
// itself on 1 thread; the residual of the solution; the fallback where the
// tree does not split.
#include "fem_box_mesh.hpp"

#include "random_vector.hpp"
#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/sparse_factorization.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <random>

namespace tc = trackbed::continuum;

namespace {

using trackbed::continuum::test::random_vector;

/// J = c0 M + K_0 of a linear Newmark step (dt = 1 ms), free-DOF factor.
tc::SparseMatrix newmark_matrix(tc::Model& model) {
  const double c0 = 4.0 / (1e-3 * 1e-3);
  tc::SparseMatrix j = model.elastic_stiffness();
  const double* mv = model.mass().valuePtr();
  double* jv = j.valuePtr();
  for (Eigen::Index k = 0; k < j.nonZeros(); ++k) jv[k] += c0 * mv[k];
  return j;
}

bool same_bits(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return a.size() == b.size() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<std::size_t>(a.size())) == 0;
}

/// solve() vs solve_serial() and the residual; returns the relative difference.
double compare(tc::Model& model, const char* name, bool expect_two_way) {
  const tc::SparseMatrix j = newmark_matrix(model);
  tc::SparseFactorization f;
  f.factorize(j, model.constrained(), true);
  EXPECT_TRUE(f.is_cholesky()) << name;
  Eigen::VectorXd b = random_vector(j.cols(), 11);
  const int saved = omp_get_max_threads();
  omp_set_num_threads(2);
  EXPECT_EQ(f.two_way_solve(), expect_two_way) << name;
  const Eigen::VectorXd x2 = f.solve(b);
  const Eigen::VectorXd x2_again = f.solve(b);
  omp_set_num_threads(1);
  EXPECT_FALSE(f.two_way_solve()) << name;
  const Eigen::VectorXd x1 = f.solve(b);
  const Eigen::VectorXd ref = f.solve_serial(b);
  omp_set_num_threads(2);
  const Eigen::VectorXd ref2 = f.solve_serial(b);
  omp_set_num_threads(saved);
  EXPECT_TRUE(same_bits(x2, x2_again)) << name << ": two runs on 2 threads differ";
  EXPECT_TRUE(same_bits(x1, ref)) << name << ": 1 thread is not cholmod_solve";
  EXPECT_TRUE(same_bits(ref, ref2)) << name;
  const double diff = (x2 - ref).norm() / ref.norm();
  EXPECT_LT(diff, 1e-12) << name;
  // Constrained DOFs keep b; the free block's residual J_ff x_f - b_f is
  // round-off, no larger than that of CHOLMOD's solution (1.5x for noise).
  auto free_residual = [&](Eigen::VectorXd x) {
    for (std::size_t i = 0; i < model.constrained().size(); ++i)
      if (model.constrained()[i]) x[static_cast<Eigen::Index>(i)] = 0.0;
    Eigen::VectorXd r = j * x - b;
    for (std::size_t i = 0; i < model.constrained().size(); ++i)
      if (model.constrained()[i]) r[static_cast<Eigen::Index>(i)] = 0.0;
    return r.norm();
  };
  for (std::size_t i = 0; i < model.constrained().size(); ++i) {
    if (model.constrained()[i]) {
      EXPECT_EQ(x2[static_cast<Eigen::Index>(i)], b[static_cast<Eigen::Index>(i)]);
    }
  }
  const double r2 = free_residual(x2), rref = free_residual(ref);
  EXPECT_LE(r2, 1.5 * rref + 1e-14 * b.norm()) << name;
  EXPECT_LT(rref, 1e-9 * b.norm()) << name;
  auto time = [&](auto&& solve) {
    double best = 1e300;
    for (int k = 0; k < 5; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      const Eigen::VectorXd x = solve(b);
      best = std::min(best,
                      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      b[0] += 1e-3 * x[0];  // keep the solves from being folded together
    }
    return best;
  };
  const double ts = time([&](const Eigen::VectorXd& v) { return f.solve_serial(v); });
  const double tp = time([&](const Eigen::VectorXd& v) { return f.solve(v); });
  std::printf(
      "%s: %ld unknowns, %.3g factor nonzeros, two-way %d, |x - x_cholmod|/|x| = %.2e, "
      "cholmod_solve %.3f ms, solve %.3f ms (%d threads)\n",
      name, static_cast<long>(f.factor_size()), f.factor_nonzeros(), f.two_way_solve(), diff,
      1e3 * ts, 1e3 * tp, saved);
  return diff;
}

}  // namespace

TEST(SupernodalSolve, ReferenceMeshEqualsCholmodSolve) {
  tc::Model model = tc::testing::linear_reference_model();
  compare(model, "reference mesh", true);
}

TEST(SupernodalSolve, SmallBoxEqualsCholmodSolve) {
  tc::Model model(tc::testing::box_mesh(8, 4, 4, 2.0, 1.0, 1.0),
                  {tc::Region{tc::LinearElastic{100e6, 0.25}, 2000.0}});
  model.fix_node_set("zmin", {true, true, true});
  compare(model, "8x4x4 box", true);
}

TEST(SupernodalSolve, TinyProblemFallsBackToCholmod) {
  // One element: too few supernodes to split; solve() is cholmod_solve.
  tc::Model model(tc::testing::box_mesh(1, 1, 1, 1.0, 1.0, 1.0),
                  {tc::Region{tc::LinearElastic{100e6, 0.25}, 2000.0}});
  model.fix_node_set("zmin", {true, true, true});
  const tc::SparseMatrix j = newmark_matrix(model);
  tc::SparseFactorization f;
  f.factorize(j, model.constrained(), true);
  const int saved = omp_get_max_threads();
  omp_set_num_threads(2);
  EXPECT_FALSE(f.two_way_solve());
  const Eigen::VectorXd b = random_vector(j.cols(), 5);
  EXPECT_TRUE(same_bits(f.solve(b), f.solve_serial(b)));
  omp_set_num_threads(saved);
}
