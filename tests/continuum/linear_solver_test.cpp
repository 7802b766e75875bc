// LinearSolver: every path chosen at set-up (mirror blocks, components, whole)
// solves the same free-DOF system as the whole factorisation, its reference: the
// mass of a mirror-symmetric box (m (x) I_3, two mirror planes of its footprint)
// and its stiffness, against SparseFactorization to 1e-12 and by the residual of
// the free block; the path and its block count; the errors before factorize().
#include "fem_box_mesh.hpp"

#include "random_vector.hpp"
#include "trackbed/continuum/linear_solver.hpp"
#include "trackbed/continuum/mirror_symmetry.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/sparse_factorization.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <utility>
#include <vector>

namespace tc = trackbed::continuum;

namespace {

/// A 4 x 4 x 2 box, its base fixed: mirror-symmetric about x and y mid-planes.
tc::Model symmetric_box() {
  tc::Model model(tc::testing::box_mesh(4, 4, 2, 2.0, 2.0, 1.0),
                  {tc::Region{tc::LinearElastic{100e6, 0.25}, 2000.0}});
  model.fix_node_set("zmin", {true, true, true});
  return model;
}

/// The mesh's mirror planes normal to x and y (the fixed base breaks z's).
std::vector<tc::MirrorPlane> side_planes(const tc::Model& model) {
  std::vector<tc::MirrorPlane> planes;
  for (auto& p : tc::find_mirror_planes(model.mesh()))
    if (p.axis != 2) planes.push_back(std::move(p));
  return planes;
}

/// Relative difference of x from ref on the free DOFs; x_i == b_i at constrained ones.
double free_difference(const tc::Model& model, const Eigen::VectorXd& x, const Eigen::VectorXd& ref,
                       const Eigen::VectorXd& b) {
  double d2 = 0.0, r2 = 0.0;
  for (Eigen::Index i = 0; i < b.size(); ++i) {
    if (model.constrained()[static_cast<std::size_t>(i)]) {
      EXPECT_EQ(x[i], b[i]) << "constrained DOF " << i;
      continue;
    }
    d2 += (x[i] - ref[i]) * (x[i] - ref[i]);
    r2 += ref[i] * ref[i];
  }
  return std::sqrt(d2 / r2);
}

/// ||A_ff x_f - b_f|| / ||b||.
double free_residual(const tc::Model& model, const tc::SparseMatrix& a, const Eigen::VectorXd& x,
                     const Eigen::VectorXd& b) {
  Eigen::VectorXd xf = x;
  const auto& c = model.constrained();
  for (std::size_t i = 0; i < c.size(); ++i)
    if (c[i]) xf[static_cast<Eigen::Index>(i)] = 0.0;
  Eigen::VectorXd r = a * xf - b;
  for (std::size_t i = 0; i < c.size(); ++i)
    if (c[i]) r[static_cast<Eigen::Index>(i)] = 0.0;
  return r.norm() / b.norm();
}

}  // namespace

TEST(LinearSolver, EveryPathOfTheMassEqualsTheWholeFactorisation) {
  tc::Model model = symmetric_box();
  const tc::SparseMatrix& m = model.mass();
  const auto planes = side_planes(model);
  ASSERT_EQ(planes.size(), 2u);
  tc::SparseFactorization whole;
  whole.factorize(m, model.constrained(), true);
  const Eigen::VectorXd b = tc::test::random_vector(m.cols(), 7);
  const Eigen::VectorXd ref = whole.solve(b);

  struct Case {
    tc::LinearSolverStructure structure;
    tc::LinearSolver::Path path;
    int blocks;
  };
  for (const Case& k : {Case{{true, true}, tc::LinearSolver::Path::MirrorBlocks, 4},
                        Case{{false, true}, tc::LinearSolver::Path::Components, 3},
                        Case{{false, false}, tc::LinearSolver::Path::Whole, 1}}) {
    tc::LinearSolver solver(k.structure);
    EXPECT_FALSE(solver.ready());
    EXPECT_EQ(solver.blocks(), 0);
    solver.factorize(m, model.constrained(), true, planes);
    EXPECT_EQ(solver.path(), k.path);
    EXPECT_EQ(solver.blocks(), k.blocks);
    const Eigen::VectorXd x = solver.solve(b);
    EXPECT_LT(free_difference(model, x, ref, b), 1e-12) << k.blocks << " blocks";
    EXPECT_LT(free_residual(model, m, x, b), 1e-12) << k.blocks << " blocks";
  }
}

TEST(LinearSolver, TheStiffnessTakesTheMirrorOrTheWholePath) {
  tc::Model model = symmetric_box();
  const tc::SparseMatrix& k = model.elastic_stiffness();
  const auto planes = side_planes(model);
  tc::SparseFactorization whole;
  whole.factorize(k, model.constrained(), true);
  const Eigen::VectorXd b = tc::test::random_vector(k.cols(), 11);
  const Eigen::VectorXd ref = whole.solve(b);
  // K_0 is not m (x) I_3: the component path declines it and the whole one takes it.
  tc::LinearSolver components(tc::LinearSolverStructure{false, true});
  components.factorize(k, model.constrained(), true, planes);
  EXPECT_EQ(components.path(), tc::LinearSolver::Path::Whole);
  EXPECT_LT(free_difference(model, components.solve(b), ref, b), 1e-12);
  tc::LinearSolver mirror(tc::LinearSolverStructure{true, false});
  mirror.factorize(k, model.constrained(), true, planes);
  EXPECT_EQ(mirror.path(), tc::LinearSolver::Path::MirrorBlocks);
  EXPECT_EQ(mirror.blocks(), 4);
  EXPECT_LT(free_difference(model, mirror.solve(b), ref, b), 1e-12);
  EXPECT_LT(free_residual(model, k, mirror.solve(b), b), 1e-10);
  EXPECT_EQ(mirror.factorizations(), 1);
  // A non-symmetric request takes the whole path whatever the structure.
  mirror.factorize(k, model.constrained(), false, planes);
  EXPECT_EQ(mirror.path(), tc::LinearSolver::Path::Whole);
  EXPECT_LT(free_difference(model, mirror.solve(b), ref, b), 1e-12);
  EXPECT_EQ(mirror.factorizations(), 2);
  mirror.clear();
  EXPECT_FALSE(mirror.ready());
  EXPECT_EQ(mirror.factorizations(), 0);
  EXPECT_THROW((void)mirror.solve(b), std::logic_error);
}
