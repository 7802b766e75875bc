// SymmetricProduct (parallel node-block gather y = A^T x = A x) against Eigen's
// serial scatter product A * x on the reference mesh's mass, elastic stiffness
// and linear-block stiffness; exact symmetry of the assembled matrices;
// bit-identical results for 2 and 3 threads, Eigen's own product on 1;
// fallback for a non-symmetric matrix.
#include "trackbed/continuum/symmetric_product.hpp"
#include "random_vector.hpp"
#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <chrono>
#include <cstdio>
#include <numbers>
#include <random>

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
  // One thread: Eigen's own product, bit for bit.
  EXPECT_EQ(0, std::memcmp(y1.data(), ref.data(), bytes)) << name;
  // Two or more: the row sums' order does not depend on the partition.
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
      "%s: %ld nonzeros, relative difference %.2e, Eigen %.3f ms, gather %.3f ms (%d threads)\n",
      name, static_cast<long>(a.nonZeros()), err, 1e3 * te, 1e3 * tg, saved);
}

}  // namespace

TEST(SymmetricProduct, ReferenceMatricesEqualEigenProduct) {
  tc::Model model = reference_model();
  check_against_eigen(model.mass(), "mass");
  check_against_eigen(model.elastic_stiffness(), "elastic stiffness");
  check_against_eigen(model.linear_stiffness_compressed(), "linear-block stiffness");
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
