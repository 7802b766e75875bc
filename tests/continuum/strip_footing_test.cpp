// Strip footing on a weightless c-phi layer (issue 4): the limit pressure of a
// smooth rigid strip approaches Prandtl's q = c N_c, N_c = (N_q - 1) cot(phi),
// N_q = exp(pi tan(phi)) tan^2(45 deg + phi/2). Plane strain (one element thick,
// roller y-faces), associated Drucker–Prager with the plane-strain match
// (de Souza Neto et al.), half model by symmetry.
#include "fem_box_mesh.hpp"
#include "trackbed/continuum/static_solver.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <vector>

using namespace trackbed::continuum;
using trackbed::continuum::testing::box_mesh;

namespace {

/// Piecewise-linear map of a grid coordinate s (in element units) to physical
/// coordinates: `n1` elements of size h1, then elements of size h2.
double graded(double s, int n1, double h1, double h2) {
  return s <= n1 ? s * h1 : n1 * h1 + (s - n1) * h2;
}

}  // namespace

TEST(StripFooting, SlowLimitLoadWithinFifteenPercentOfPrandtl) {
  const double c = 10e3, phi = 15.0 * std::numbers::pi / 180.0;
  const double nq = std::exp(std::numbers::pi * std::tan(phi)) *
                    std::pow(std::tan(std::numbers::pi / 4 + phi / 2), 2);
  const double nc = (nq - 1) / std::tan(phi);
  const double prandtl = c * nc;  // ~ 110 kPa
  // Half footing b = 1 m: x in [0, 1] with 4 elements, then 4 elements to x = 5 m;
  // depth 4 m: top 1 m with 4 elements, then 3 elements.
  const int nx = 8, nz = 7;
  Mesh mesh = box_mesh(nx, 1, nz, nx, 0.25, nz);
  for (auto& x : mesh.nodes) {
    x[0] = graded(x[0], 4, 0.25, 1.0);
    const double depth = graded(nz - x[2], 4, 0.25, 1.0);
    x[2] = 4.0 - depth;
  }
  const DruckerPrager soil{25e6, 0.3, c, phi, phi, MohrCoulombMatch::PlaneStrain};
  // Reduced 2x2x2 integration: full integration of hex20 is over-stiff at
  // plastic collapse (about +15 % on this mesh; reduced: about +5 %).
  ModelOptions mo;
  mo.integration = Integration::Reduced;
  Model model(mesh, {Region{soil, 0.0}}, mo);
  model.fix_node_set("xmin", {true, false, false});
  model.fix_node_set("xmax", {true, false, false});
  model.fix_node_set("ymin", {false, true, false});
  model.fix_node_set("ymax", {false, true, false});
  model.fix_node_set("zmin", {true, true, true});
  std::vector<std::int32_t> footing;
  for (auto n : model.node_set("zmax"))
    if (mesh.nodes[static_cast<std::size_t>(n)][0] <= 1.0 + 1e-9) footing.push_back(n);
  const Eigen::VectorXd f = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  NewtonOptions opt;
  opt.max_iterations = 40;
  opt.residual_tolerance = 1e-6;
  opt.max_cutbacks = 10;
  StaticSolver solver(model, opt);
  std::vector<double> q;
  // Settlement levels [m]: up to several times the elastic settlement at q = c N_c.
  const std::vector<double> levels{0.005, 0.012, 0.02, 0.03, 0.04};
  const int steps = static_cast<int>(levels.size());
  for (int s = 1; s <= steps; ++s) {
    for (auto n : footing) model.fix(n, 2, -levels[static_cast<std::size_t>(s - 1)]);
    const auto reps = solver.solve(f, 1);
    if (std::getenv("TRACKBED_VERBOSE"))
      for (const auto& r : reps)
        std::fprintf(stderr, "step %d: lambda %.3f its %d\n", s, r.load_factor, r.iterations);
    const Eigen::VectorXd r = solver.reactions();
    double fz = 0;
    for (auto n : footing) fz += r[3 * n + 2];
    q.push_back(-fz / (1.0 * 0.25));  // pressure under the half footing of area b x thickness
  }
  std::printf("strip footing: q(last steps) = %.1f %.1f %.1f kPa, Prandtl c Nc = %.1f kPa\n",
              q[steps - 3] / 1e3, q[steps - 2] / 1e3, q[steps - 1] / 1e3, prandtl / 1e3);
  // The load levels off (limit state) ...
  EXPECT_LT(std::abs(q[steps - 1] - q[steps - 2]), 0.02 * q[steps - 1]);
  // ... near Prandtl's value.
  EXPECT_NEAR(q.back(), prandtl, 0.15 * prandtl);
  double max_eq = 0;
  for (const auto& p : model.material_points()) max_eq = std::max(max_eq, p.eq_plastic_strain);
  EXPECT_GT(max_eq, 0.0);
}
