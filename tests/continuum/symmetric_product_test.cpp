// SymmetricProduct (the mass through its scalar node matrix m, M = m (x) I_3;
// K_0 and K_lin through their upper block triangle) against Eigen's serial
// product A * x on the reference mesh's mass, elastic stiffness and
// linear-block stiffness; exact symmetry of the assembled matrices;
// bit-identical results for 1, 2 and 3 threads; exact integer products on a
// box-mesh pattern; fallback for a non-symmetric matrix.
#include "trackbed/continuum/symmetric_product.hpp"
#include "model_solver_access.hpp"
#include "random_vector.hpp"
#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <random>
#include <vector>

namespace tc = trackbed::continuum;

namespace {

tc::Model reference_model() {
  const double deg = std::numbers::pi / 180.0;
  std::vector<tc::Region> regions(2);
  regions[0] = {tc::LinearElastic{300e6, 0.3}, 27e3 / 9.81};
  regions[1] = {tc::DruckerPrager{25e6, 0.3, 10e3, 15 * deg, 15 * deg}, 20e3 / 9.81};
  return tc::Model(tc::make_track_substructure_mesh(), regions);
}

using trackbed::continuum::test::random_vector;

/// max |y - A x| / max |A x| over the rows, and the bit-identity of 1 and 2 threads.
void check_against_eigen(const tc::SparseMatrix& a, const char* name) {
  ASSERT_TRUE(tc::is_node_blocked(a)) << name;
  ASSERT_TRUE(tc::is_exactly_symmetric(a)) << name;
  const tc::SymmetricProduct p(a);
  ASSERT_TRUE(p.gather()) << name;
  const bool scalar = p.scalar_blocks();
  EXPECT_EQ(scalar, tc::has_scalar_blocks(a)) << name;
  const Eigen::VectorXd x = random_vector(a.cols(), 7);
  const Eigen::VectorXd ref = a * x;
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  const Eigen::VectorXd y1 = p * x;
  omp_set_num_threads(2);
  const Eigen::VectorXd y2 = p * x;
  const Eigen::VectorXd y2_again = p * x;
  omp_set_num_threads(3);  // another partition of the columns
  const Eigen::VectorXd y3 = p * x;
  omp_set_num_threads(saved);
  const double scale = ref.cwiseAbs().maxCoeff();
  ASSERT_GT(scale, 0.0);
  const double err = (y2 - ref).cwiseAbs().maxCoeff() / scale;
  EXPECT_LT(err, 1e-14) << name;
  const auto bytes = sizeof(double) * static_cast<std::size_t>(y1.size());
  // The sums' order does not depend on the thread count or the partition.
  EXPECT_EQ(0, std::memcmp(y1.data(), y2.data(), bytes)) << name;
  EXPECT_EQ(0, std::memcmp(y2.data(), y2_again.data(), bytes)) << name;
  EXPECT_EQ(0, std::memcmp(y2.data(), y3.data(), bytes)) << name;
  // Timing (printed, not asserted): Eigen's serial product vs the gather.
  auto time = [&](auto&& f) {
    double best = 1e300;
    for (int r = 0; r < 5; ++r) {
      const auto t0 = std::chrono::high_resolution_clock::now();
      f();
      best = std::min(
          best,
          std::chrono::duration<double>(std::chrono::high_resolution_clock::now() - t0).count());
    }
    return best;
  };
  Eigen::VectorXd y;
  const double te = time([&] { y.noalias() = a * x; });
  const double tg = time([&] { p.apply(x, y); });
  std::printf(
      "%s: %ld nonzeros, relative difference %.2e, Eigen %.3f ms, %s %.3f ms (%d threads)\n", name,
      static_cast<long>(a.nonZeros()), err, 1e3 * te, scalar ? "scalar copy" : "half-stored",
      1e3 * tg, saved);
}

}  // namespace

TEST(SymmetricProduct, ReferenceMatricesEqualEigenProduct) {
  tc::Model model = reference_model();
  EXPECT_TRUE(tc::has_scalar_blocks(model.mass()));
  EXPECT_FALSE(tc::has_scalar_blocks(model.elastic_stiffness()));
  EXPECT_FALSE(
      tc::has_scalar_blocks(tc::detail::ModelSolverAccess::linear_stiffness_compressed(model)));
  check_against_eigen(model.mass(), "mass");
  check_against_eigen(model.elastic_stiffness(), "elastic stiffness");
  check_against_eigen(tc::detail::ModelSolverAccess::linear_stiffness_compressed(model),
                      "linear-block stiffness");
}

TEST(SymmetricProduct, NonSymmetricMatrixFallsBackToEigen) {
  tc::Model model = reference_model();
  tc::SparseMatrix a = model.elastic_stiffness();
  // One off-diagonal entry changed by one ulp: no longer exactly symmetric.
  const int k = a.outerIndexPtr()[300] + 1;
  ASSERT_NE(a.innerIndexPtr()[k], 300);
  a.valuePtr()[k] = std::nextafter(a.valuePtr()[k], 1e300);
  EXPECT_TRUE(tc::is_node_blocked(a));
  EXPECT_FALSE(tc::is_exactly_symmetric(a));
  const tc::SymmetricProduct p(a);
  EXPECT_FALSE(p.gather());
  const Eigen::VectorXd x = random_vector(a.cols(), 3);
  const Eigen::VectorXd ref = a * x;
  const Eigen::VectorXd y = p * x;
  EXPECT_EQ(0,
            std::memcmp(y.data(), ref.data(), sizeof(double) * static_cast<std::size_t>(y.size())));
  // A pattern without the node-block structure is recognised as such.
  tc::SparseMatrix b(6, 6);
  b.insert(0, 0) = 1.0;
  b.insert(1, 1) = 2.0;
  b.makeCompressed();
  EXPECT_FALSE(tc::is_node_blocked(b));
  EXPECT_THROW((void)(tc::SymmetricProduct() * x), std::logic_error);
  EXPECT_THROW((void)(p * Eigen::VectorXd::Zero(5)), std::invalid_argument);
}

TEST(SymmetricProduct, HalfStoredProductIsExactOnIntegers) {
  // The half-stored path (gather of B^T x_m, scatter of B x_n, the second
  // part's scatters through the buffer) on a 6x4x3 box pattern (> 30,000
  // nonzeros: two parts on two threads) filled with symmetric small integers:
  // every sum is exact, so any block missed or counted twice shows.
  tc::BoxMeshSpec spec;
  spec.nx = 6;
  spec.ny = 4;
  spec.nz = 3;
  tc::Model model(tc::make_box_mesh(spec), {tc::Region{tc::LinearElastic{25e6, 0.3}, 0.0}});
  tc::SparseMatrix a = model.pattern();
  ASSERT_GT(a.nonZeros(), 30000);
  for (int j = 0; j < a.outerSize(); ++j)
    for (tc::SparseMatrix::InnerIterator it(a, j); it; ++it) {
      const auto lo = std::min<long>(it.row(), j), hi = std::max<long>(it.row(), j);
      it.valueRef() = static_cast<double>((lo * 7 + hi * 13) % 17) - 8.0;
    }
  ASSERT_TRUE(tc::is_exactly_symmetric(a));
  ASSERT_FALSE(tc::has_scalar_blocks(a));
  const tc::SymmetricProduct p(a);
  ASSERT_TRUE(p.gather());
  ASSERT_FALSE(p.scalar_blocks());
  Eigen::VectorXd x(a.cols());
  for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = static_cast<double>((i * 5) % 11) - 5.0;
  const Eigen::VectorXd ref = a * x;
  const int saved = omp_get_max_threads();
  for (const int t : {1, 2, 3}) {
    omp_set_num_threads(t);
    const Eigen::VectorXd y = p * x;
    for (Eigen::Index i = 0; i < x.size(); ++i)
      ASSERT_EQ(y[i], ref[i]) << t << " threads, row " << i;
  }
  omp_set_num_threads(saved);
}

TEST(SymmetricProduct, ScalarBlocksRecognised) {
  // A 2-node matrix: [[2 I, -I], [-I, 3 I]] is scalar-blocked; one unequal
  // diagonal entry or one off-component nonzero is not.
  auto make = [](double d11, double off) {
    tc::SparseMatrix a(6, 6);
    std::vector<Eigen::Triplet<double>> t;
    for (int c = 0; c < 3; ++c) {
      for (int r = 0; r < 3; ++r)
        for (int bn = 0; bn < 2; ++bn)
          for (int bm = 0; bm < 2; ++bm) {
            double v = 0.0;
            if (r == c) v = bn == bm ? (bn == 0 ? 2.0 : (c == 1 ? d11 : 3.0)) : -1.0;
            if (r != c && bn != bm && ((r == 0 && c == 1) || (r == 1 && c == 0))) v = off;
            t.emplace_back(3 * bm + r, 3 * bn + c, v);
          }
    }
    a.setFromTriplets(t.begin(), t.end());
    a.makeCompressed();
    return a;
  };
  const tc::SparseMatrix good = make(3.0, 0.0), diag = make(3.5, 0.0), off = make(3.0, 0.25);
  for (const auto* a : {&good, &diag, &off}) {
    ASSERT_TRUE(tc::is_node_blocked(*a));
    ASSERT_TRUE(tc::is_exactly_symmetric(*a));
  }
  EXPECT_TRUE(tc::has_scalar_blocks(good));
  EXPECT_FALSE(tc::has_scalar_blocks(diag));
  EXPECT_FALSE(tc::has_scalar_blocks(off));
  const tc::SymmetricProduct p(good);
  EXPECT_TRUE(p.scalar_blocks());
  const Eigen::VectorXd x = (Eigen::VectorXd(6) << 1, 2, 3, 4, 5, 6).finished();
  const Eigen::VectorXd y = p * x;
  const Eigen::VectorXd ref = good * x;  // small integers: exact
  for (int i = 0; i < 6; ++i) EXPECT_EQ(y[i], ref[i]) << i;
}
