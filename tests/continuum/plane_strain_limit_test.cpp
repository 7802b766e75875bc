// The default Drucker–Prager cone (the plane-strain match, material.hpp) at the
// default integration (full, 3x3x3) against closed forms: a few hex20 elements in
// plane strain (roller y-faces), confined by a constant lateral pressure p0 on
// x = lx and compressed vertically under displacement control, go to the
// plane-strain limit state, where the vertical stress s1 (compression positive)
// is known in closed form. The field is homogeneous, so the FE solution is the
// material's: the reaction on the loaded face is s1 times its area at every
// integration order, and what this test measures is the cone.
//
// Limit state: the stress stops changing, so the plastic strain rate carries all
// of the strain rate, and the out-of-plane one is zero (eps_yy = 0): the flow
// potential g = sqrt(J2) + eta_bar p gives s_yy = -(2/3) eta_bar sqrt(J2). With
// t = (sigma_xx - sigma_zz)/2 and m = (sigma_xx + sigma_zz)/2 (tension positive),
// sqrt(J2) = t / sqrt(1 - eta_bar^2/3) and p = m - eta_bar sqrt(J2)/3, so f = 0 gives
//   t = k (xi c - eta m),   k = sqrt(1 - eta_bar^2/3) / (1 - eta eta_bar/3),
// hence, with sigma_xx = -p0, sigma_zz = -s1:
//   s1 = (p0 (1 + k eta) + 2 k xi c) / (1 - k eta).
// For associated flow (psi = phi) the plane-strain match makes k eta = sin(phi) and
// k xi = cos(phi): Mohr–Coulomb's s1 = p0 N_phi + 2 c sqrt(N_phi),
// N_phi = (1 + sin phi)/(1 - sin phi) — the definition of the match
// (de Souza Neto, Peric & Owen, §6.4.2).
#include "fem_box_mesh.hpp"
#include "trackbed/continuum/material.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/static_solver.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

using namespace trackbed::continuum;
using trackbed::continuum::testing::box_mesh;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kE = 25e6, kNu = 0.3, kC = 10e3, kPhi = 30 * kDeg, kP0 = 50e3;
constexpr double kLx = 1.0, kLy = 0.5, kLz = 1.0;

/// The plane-strain limit s1 of a cone (eta, xi) with dilatancy eta_bar (header).
double plane_strain_limit(double eta, double xi, double eta_bar, double c, double p0) {
  const double k = std::sqrt(1 - eta_bar * eta_bar / 3) / (1 - eta * eta_bar / 3);
  return (p0 * (1 + k * eta) + 2 * k * xi * c) / (1 - k * eta);
}

double plane_strain_limit(const DruckerPrager& dp, double p0) {
  return plane_strain_limit(dp.eta(), dp.xi(), dp.eta_bar(), dp.cohesion, p0);
}

struct Biaxial {
  std::vector<double> s1;  ///< vertical stress per level, compression positive [Pa]
  double max_sxx_error = 0.0, max_eyy = 0.0, max_spread = 0.0;
  int plastic_points = 0, points = 0;
};

/// Plane-strain biaxial compression of a 2 x 1 x 2 element box at the model's
/// default options: lateral pressure p0 (and the isotropic initial stress -p0, in
/// equilibrium with it), vertical shortening in `levels` equal steps to `strain`.
Biaxial run_biaxial(const DruckerPrager& dp, double strain, int levels) {
  Model model(box_mesh(2, 1, 2, kLx, kLy, kLz), {Region{dp, 0.0}});  // ModelOptions{}: Full
  model.set_initial_stress((Voigt() << -kP0, -kP0, -kP0, 0, 0, 0).finished());
  model.fix_node_set("xmin", {true, false, false});
  model.fix_node_set("ymin", {false, true, false});
  model.fix_node_set("ymax", {false, true, false});
  model.fix_node_set("zmin", {false, false, true});
  Eigen::VectorXd f = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_pressure(model.face_set("xmax"), kP0, f);
  NewtonOptions opt;
  opt.residual_tolerance = 1e-11;
  opt.max_iterations = 40;
  StaticSolver solver(model, opt);
  Biaxial out;
  for (int l = 1; l <= levels; ++l) {
    for (auto n : model.node_set("zmax")) model.fix(n, 2, -strain * kLz * l / levels);
    solver.solve(f, 1);
    const Eigen::VectorXd r = solver.reactions();
    double fz = 0.0;
    for (auto n : model.node_set("zmax")) fz += r[3 * n + 2];
    out.s1.push_back(-fz / (kLx * kLy));
  }
  const auto& pts = model.material_points();
  out.points = static_cast<int>(pts.size());
  for (const auto& p : pts) {
    out.plastic_points += p.mode == YieldMode::Cone;
    out.max_sxx_error = std::max(out.max_sxx_error, std::abs(p.stress[0] + kP0));
    out.max_eyy = std::max(out.max_eyy, std::abs(p.strain[1]));
    out.max_spread = std::max(out.max_spread, (p.stress - pts.front().stress).norm());
  }
  return out;
}

}  // namespace

TEST(PlaneStrainLimit, DefaultsAreThePlaneStrainConeAndFullIntegration) {
  EXPECT_EQ(DruckerPrager{}.match, MohrCoulombMatch::PlaneStrain);
  EXPECT_EQ(ModelOptions{}.integration, Integration::Full);
}

// Tolerance: the approach to the limit state is geometric (measured: the gap
// halves with each 1e-3 of vertical strain for psi = phi, 1e-12 left at the 0.04
// reached here; it shrinks 7-fold per 1e-2 for psi = 0, 4e-10 left at 0.1), so the
// limit is asserted to 1e-6 relative: far above that and the Newton tolerance, far
// below what a wrong cone gives: the inner (extension) match is 4.9 % off, the
// outer (compression) one 150 %, and the associated limit for psi = 0 9 % (all
// asserted below).
constexpr double kTolerance = 1e-6;

TEST(PlaneStrainLimit, AssociatedDefaultConeGivesMohrCoulombAtFullIntegration) {
  const DruckerPrager dp{kE, kNu, kC, kPhi, kPhi};  // the default match
  const double s = std::sin(kPhi), nphi = (1 + s) / (1 - s);
  const double mc = kP0 * nphi + 2 * kC * std::sqrt(nphi);   // 184.6 kPa
  EXPECT_NEAR(plane_strain_limit(dp, kP0), mc, 1e-12 * mc);  // the closed form is Mohr–Coulomb's
  for (auto wrong : {MohrCoulombMatch::Extension, MohrCoulombMatch::Compression}) {
    DruckerPrager w = dp;
    w.match = wrong;
    EXPECT_GT(std::abs(plane_strain_limit(w, kP0) / mc - 1), 0.04) << static_cast<int>(wrong);
  }
  // Vertical strain to first yield is about 4e-3; go to 10 times that.
  const Biaxial b = run_biaxial(dp, 0.04, 40);
  std::printf(
      "associated, plane-strain cone, full integration: s1 = %.9g Pa, Mohr-Coulomb %.9g Pa\n",
      b.s1.back(), mc);
  EXPECT_EQ(b.plastic_points, b.points);  // every Gauss point (27 per element) is on the cone
  EXPECT_EQ(b.points, 4 * 27);
  EXPECT_LT(b.max_spread, 1e-6 * mc);  // homogeneous
  EXPECT_LT(b.max_sxx_error, 1e-6 * kP0);
  EXPECT_LT(b.max_eyy, 1e-12);  // plane strain
  for (std::size_t l = 1; l < b.s1.size(); ++l) EXPECT_GE(b.s1[l], b.s1[l - 1] - 1e-9 * mc);
  EXPECT_NEAR(b.s1.back(), mc, kTolerance * mc);
}

TEST(PlaneStrainLimit, NonAssociatedDefaultConeGivesItsClosedFormAtFullIntegration) {
  // psi = 0, the app's default dilation angle (scenario materials): the limit is
  // below Mohr–Coulomb's (k eta < sin phi), by 9 % here.
  const DruckerPrager dp{kE, kNu, kC, kPhi, 0.0};
  const double limit = plane_strain_limit(dp, kP0);
  const double s = std::sin(kPhi), nphi = (1 + s) / (1 - s);
  const double mc = kP0 * nphi + 2 * kC * std::sqrt(nphi);
  EXPECT_GT(1 - limit / mc, 0.05);
  for (auto wrong : {MohrCoulombMatch::Extension, MohrCoulombMatch::Compression}) {
    DruckerPrager w = dp;
    w.match = wrong;
    EXPECT_GT(std::abs(plane_strain_limit(w, kP0) / limit - 1), 0.04) << static_cast<int>(wrong);
  }
  const Biaxial b = run_biaxial(dp, 0.1, 50);
  std::printf("psi = 0, plane-strain cone, full integration: s1 = %.9g Pa, closed form %.9g Pa\n",
              b.s1.back(), limit);
  EXPECT_EQ(b.plastic_points, b.points);
  EXPECT_LT(b.max_spread, 1e-6 * limit);
  EXPECT_LT(b.max_sxx_error, 1e-6 * kP0);
  EXPECT_LT(b.max_eyy, 1e-12);
  EXPECT_NEAR(b.s1.back(), limit, kTolerance * limit);
}
