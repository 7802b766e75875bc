// ComponentwiseFactorization: the consistent mass m (x) I_3 solved as three scalar
// systems equals the factorisation of the whole matrix, with under half the factor.
#include "fem_box_mesh.hpp"

#include "random_vector.hpp"
#include "trackbed/continuum/componentwise_factorization.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/sparse_factorization.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace tc = trackbed::continuum;

TEST(ComponentwiseFactorization, MassSolveEqualsTheWholeFactorisation) {
  tc::Model model = tc::testing::linear_reference_model();
  const tc::SparseMatrix& m = model.mass();
  tc::ComponentwiseFactorization cf;
  ASSERT_TRUE(cf.factorize(m, model.constrained()));
  ASSERT_TRUE(cf.ready());
  tc::SparseFactorization whole;
  whole.factorize(m, model.constrained(), true);
  const Eigen::VectorXd b = trackbed::continuum::test::random_vector(m.cols(), 3);
  const Eigen::VectorXd x = cf.solve(b), ref = whole.solve(b);
  double d2 = 0.0, r2 = 0.0;
  for (Eigen::Index i = 0; i < b.size(); ++i) {
    if (model.constrained()[static_cast<std::size_t>(i)]) {
      EXPECT_EQ(x[i], b[i]) << "constrained DOF " << i;
      continue;
    }
    d2 += (x[i] - ref[i]) * (x[i] - ref[i]);
    r2 += ref[i] * ref[i];
  }
  EXPECT_LT(std::sqrt(d2 / r2), 1e-12);
  // The residual of the free block: M_ff x_f = b_f.
  Eigen::VectorXd xf = x, bf = b;
  for (std::size_t i = 0; i < model.constrained().size(); ++i)
    if (model.constrained()[i]) xf[static_cast<Eigen::Index>(i)] = 0.0;
  Eigen::VectorXd r = m * xf - bf;
  for (std::size_t i = 0; i < model.constrained().size(); ++i)
    if (model.constrained()[i]) r[static_cast<Eigen::Index>(i)] = 0.0;
  EXPECT_LT(r.norm(), 1e-12 * b.norm());
  // Under half the factor entries (each component's is the node graph's).
  EXPECT_LT(cf.factor_nonzeros(), 0.5 * whole.factor_nonzeros());
  std::printf("factor nonzeros: whole %.3g, three components %.3g\n", whole.factor_nonzeros(),
              cf.factor_nonzeros());
}

TEST(ComponentwiseFactorization, OtherMatricesAreDeclined) {
  tc::Model model(tc::testing::box_mesh(2, 2, 2, 1.0, 1.0, 1.0),
                  {tc::Region{tc::LinearElastic{100e6, 0.25}, 2000.0}});
  model.fix_node_set("zmin", {true, true, true});
  tc::ComponentwiseFactorization cf;
  EXPECT_FALSE(cf.factorize(model.elastic_stiffness(), model.constrained()));
  EXPECT_FALSE(cf.ready());
  EXPECT_THROW((void)cf.solve(Eigen::VectorXd::Zero(3)), std::logic_error);
  EXPECT_TRUE(cf.factorize(model.mass(), model.constrained()));
  std::vector<std::uint8_t> wrong(model.constrained().size() + 3, 0);
  EXPECT_THROW((void)cf.factorize(model.mass(), wrong), std::invalid_argument);
  EXPECT_FALSE(cf.ready());
}
