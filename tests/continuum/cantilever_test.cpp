// Cantilever (issue 4): length 10, 1 x 1 section, E = 1000, nu = 0, clamped at
// x = 0, end shear P on x = L. Timoshenko: w = P L^3 / (3 E I) + P L / (k G A),
// k = 10 (1 + nu) / (12 + 11 nu) = 5/6 for a rectangle.
#include "fem_box_mesh.hpp"
#include "trackbed/continuum/static_solver.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

using namespace trackbed::continuum;
using trackbed::continuum::testing::box_mesh;

namespace {

double tip_deflection(int nx, int ny, int nz, Integration rule) {
  const double length = 10.0, e = 1000.0, p = 1.0;
  ModelOptions opt;
  opt.integration = rule;
  Model model(box_mesh(nx, ny, nz, length, 1.0, 1.0), {Region{LinearElastic{e, 0.0}, 0.0}}, opt);
  model.fix_node_set("xmin", {true, true, true});
  Eigen::VectorXd f = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_traction(model.face_set("xmax"), {0.0, 0.0, -p}, f);  // area 1: P = 1
  const Eigen::VectorXd u = solve_linear_static(model, f);
  // Deflection of the beam axis at the tip (the probe interpolates the hex20 field).
  return -model.probe(Eigen::Vector3d(length, 0.5, 0.5), u).displacement[2];
}

}  // namespace

TEST(Cantilever, TipDeflectionConvergesToTimoshenko) {
  const double length = 10.0, e = 1000.0, g = 500.0, inertia = 1.0 / 12.0, k = 5.0 / 6.0;
  const double exact = length * length * length / (3 * e * inertia) + length / (k * g);
  std::vector<double> err;
  for (auto [nx, n] : {std::pair{2, 1}, std::pair{5, 1}, std::pair{10, 2}, std::pair{20, 2}}) {
    const double w = tip_deflection(nx, n, n, Integration::Full);
    err.push_back(std::abs(w - exact) / exact);
    std::printf("cantilever %2d x %d x %d hex20: tip %.6f  Timoshenko %.6f  rel. error %.3e\n", nx,
                n, n, w, exact, err.back());
  }
  // Convergence under refinement, and the refined mesh within 1 %.
  for (std::size_t i = 1; i < err.size(); ++i) EXPECT_LE(err[i], err[i - 1] * 1.001) << i;
  EXPECT_LT(err.back(), 0.01);
  EXPECT_GT(err.front(), err.back());  // the coarse mesh is visibly worse
  // Reduced 2x2x2 integration on the refined mesh is also within 1 %.
  EXPECT_NEAR(tip_deflection(20, 2, 2, Integration::Reduced), exact, 0.01 * exact);
}
