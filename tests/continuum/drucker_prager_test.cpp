// Drucker–Prager (DESIGN.md §4): return mapping, consistent tangent vs finite
// differences, single-element triaxial compression against the Mohr–Coulomb
// closed form, quadratic Newton convergence.
#include "fem_box_mesh.hpp"
#include "trackbed/continuum/material.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/static_solver.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

using namespace trackbed::continuum;
using trackbed::continuum::testing::box_mesh;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

DruckerPrager soil(double psi_deg, MohrCoulombMatch m = MohrCoulombMatch::PlaneStrain) {
  return DruckerPrager{25e6, 0.3, 10e3, 15 * kDeg, psi_deg * kDeg, m};
}

/// Central finite-difference tangent of the stress update; relative error of the
/// consistent tangent against it.
double tangent_error(const DruckerPrager& dp, const MaterialPoint& old, const Voigt& strain,
                     YieldMode expect) {
  MaterialPoint out;
  Tangent d;
  dp.update(strain, old, out, d);
  EXPECT_EQ(out.mode, expect);
  Tangent fd;
  const double h = 1e-8 * std::max(1e-4, strain.cwiseAbs().maxCoeff());
  for (int j = 0; j < 6; ++j) {
    Voigt a = strain, b = strain;
    a[j] += h;
    b[j] -= h;
    MaterialPoint pa, pb;
    Tangent dummy;
    dp.update(a, old, pa, dummy);
    dp.update(b, old, pb, dummy);
    fd.col(j) = (pa.stress - pb.stress) / (2 * h);
  }
  // The apex tangent is zero: measure against the elastic stiffness there.
  const double scale = std::max({d.norm(), fd.norm(), 1e-3 * dp.elasticity().norm()});
  return (d - fd).norm() / scale;
}

}  // namespace

TEST(DruckerPrager, ConeCoefficientsMatchMohrCoulomb) {
  const double phi = 15 * kDeg, s = std::sin(phi);
  const DruckerPrager c = soil(15, MohrCoulombMatch::Compression);
  EXPECT_NEAR(c.eta(), 6 * s / (std::sqrt(3.0) * (3 - s)), 1e-15);
  // Plane strain: eta = 3 tan(phi)/sqrt(9 + 12 tan^2 phi); for phi = 15 deg about 0.2582.
  const DruckerPrager p = soil(15);
  const double t = std::tan(phi);
  EXPECT_NEAR(p.eta(), 3 * t / std::sqrt(9 + 12 * t * t), 1e-15);
  EXPECT_NEAR(p.xi(), 3 / std::sqrt(9 + 12 * t * t), 1e-15);
  EXPECT_THROW(soil(20).validate(), std::invalid_argument);  // psi > phi
  EXPECT_THROW((DruckerPrager{25e6, 0.3, -1.0, 0.2, 0.0}.validate()), std::invalid_argument);
}

TEST(DruckerPrager, ReturnMappingLandsOnTheCone) {
  for (double psi : {0.0, 5.0, 15.0}) {
    const DruckerPrager dp = soil(psi);
    MaterialPoint old;
    old.stress << -50e3, -40e3, -60e3, 0, 0, 0;  // compressive initial state
    Voigt strain;
    strain << -4e-3, 1e-3, 2e-3, 3e-3, -1e-3, 2e-3;
    MaterialPoint out;
    Tangent d;
    dp.update(strain, old, out, d);
    ASSERT_EQ(out.mode, YieldMode::Cone);
    EXPECT_NEAR(dp.yield_function(out.stress), 0.0, 1e-9 * 10e3);
    EXPECT_GT(out.eq_plastic_strain, 0.0);
    // Plastic volumetric strain = dgamma * eta_bar; deviatoric flow normal to the cone.
    const double dg = out.eq_plastic_strain / dp.xi();
    EXPECT_NEAR(out.plastic_strain.head<3>().sum(), dg * dp.eta_bar(), 1e-12);
  }
}

TEST(DruckerPrager, PrecomputedConstantsGiveTheSameUpdateBitForBit) {
  // update(..., constants()) (what the element kernel calls, the constants
  // once per element) against update(...) for the elastic, cone and apex
  // branches and every cone match: every output bit for bit.
  const MohrCoulombMatch matches[] = {MohrCoulombMatch::PlaneStrain, MohrCoulombMatch::Compression,
                                      MohrCoulombMatch::Extension};
  for (const auto m : matches)
    for (const double psi : {0.0, 5.0, 15.0}) {
      const DruckerPrager dp = soil(psi, m);
      const DruckerPrager::Constants c = dp.constants();
      EXPECT_EQ(c.eta, dp.eta());
      EXPECT_EQ(c.xi, dp.xi());
      EXPECT_EQ(c.eta_bar, dp.eta_bar());
      MaterialPoint old;
      old.stress << -50e3, -40e3, -60e3, 2e3, 0, -1e3;
      old.strain << 1e-4, -2e-4, 0, 0, 1e-4, 0;
      Voigt elastic, cone, apex;
      elastic << -1e-5, 1e-5, 2e-5, 0, 1e-5, 0;
      cone << -4e-3, 1e-3, 2e-3, 3e-3, -1e-3, 2e-3;
      apex << 5e-2, 5e-2, 5e-2, 0, 0, 0;
      const std::pair<Voigt, YieldMode> cases[] = {
          {elastic, YieldMode::Elastic}, {cone, YieldMode::Cone}, {apex, YieldMode::Apex}};
      for (const auto& [strain, mode] : cases) {
        MaterialPoint a, b;
        Tangent da, db;
        dp.update(strain, old, a, da);
        dp.update(strain, old, b, db, c);
        EXPECT_EQ(a.mode, mode);
        EXPECT_EQ(b.mode, mode);
        for (int i = 0; i < 6; ++i) {
          EXPECT_EQ(a.stress[i], b.stress[i]);
          EXPECT_EQ(a.strain[i], b.strain[i]);
          EXPECT_EQ(a.plastic_strain[i], b.plastic_strain[i]);
          for (int j = 0; j < 6; ++j) EXPECT_EQ(da(i, j), db(i, j));
        }
        EXPECT_EQ(a.eq_plastic_strain, b.eq_plastic_strain);
      }
    }
}

TEST(DruckerPrager, ConsistentTangentMatchesFiniteDifferences) {
  MaterialPoint old;
  old.stress << -50e3, -40e3, -60e3, 2e3, 0, -1e3;
  Voigt strain;
  strain << -4e-3, 1e-3, 2e-3, 3e-3, -1e-3, 2e-3;
  for (double psi : {15.0, 5.0, 0.0}) {
    for (auto m : {MohrCoulombMatch::PlaneStrain, MohrCoulombMatch::Compression}) {
      const double err = tangent_error(soil(psi, m), old, strain, YieldMode::Cone);
      EXPECT_LT(err, 1e-6) << "psi " << psi;
    }
  }
  // Elastic state: the tangent is De exactly.
  Voigt small = strain * 1e-4;
  EXPECT_LT(tangent_error(soil(10), old, small, YieldMode::Elastic), 1e-6);
  // Apex (hydrostatic tension): the perfectly plastic apex stress is constant.
  Voigt tension;
  tension << 2e-3, 2e-3, 2e-3, 0, 0, 0;
  MaterialPoint out;
  Tangent d;
  soil(10).update(tension, MaterialPoint{}, out, d);
  EXPECT_EQ(out.mode, YieldMode::Apex);
  EXPECT_NEAR(mean_stress(out.stress), soil(10).xi() * 10e3 / soil(10).eta(), 1e-9);
  EXPECT_NEAR(sqrt_j2(out.stress), 0.0, 1e-9);
  EXPECT_LT(tangent_error(soil(10), MaterialPoint{}, tension, YieldMode::Apex), 1e-6);
}

namespace {

struct Triaxial {
  double plateau = 0.0;             // axial stress magnitude on the plateau [Pa]
  double last = 0.0;                // at the final strain
  std::vector<double> axial;        // axial stress per step
  std::vector<StepReport> reports;  // Newton records
};

/// One hex20 unit cube: symmetry planes x=0, y=0, z=0 on rollers, lateral faces
/// x=1, y=1 under confining pressure s3, top z=1 displaced downwards. Initial
/// stress -s3 I (the isotropic consolidation stage).
Triaxial run_triaxial(const DruckerPrager& dp, double s3, double final_strain, int steps) {
  Mesh mesh = box_mesh(1, 1, 1, 1.0, 1.0, 1.0);
  Model model(mesh, {Region{dp, 0.0}});
  model.set_initial_stress((Voigt() << -s3, -s3, -s3, 0, 0, 0).finished());
  model.fix_node_set("xmin", {true, false, false});
  model.fix_node_set("ymin", {false, true, false});
  model.fix_node_set("zmin", {false, false, true});
  Eigen::VectorXd f = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_pressure(model.face_set("xmax"), s3, f);
  model.add_face_pressure(model.face_set("ymax"), s3, f);
  StaticSolver solver(model);
  Triaxial out;
  const auto& top = model.node_set("zmax");
  for (int s = 1; s <= steps; ++s) {
    for (auto n : top) model.fix(n, 2, -final_strain * s / steps);
    auto rep = solver.solve(f, 1);
    out.reports.insert(out.reports.end(), rep.begin(), rep.end());
    const Eigen::VectorXd r = solver.reactions();
    double fz = 0;
    for (auto n : top) fz += r[3 * n + 2];
    out.axial.push_back(-fz);  // reaction on the top pushes down: axial compression
  }
  out.last = out.axial.back();
  return out;
}

}  // namespace

TEST(DruckerPrager, TriaxialCompressionYieldsAtMohrCoulombClosedForm) {
  // The compression cone coincides with Mohr–Coulomb on the triaxial
  // compression meridian: sigma_1 = sigma_3 N_phi + 2 c sqrt(N_phi),
  // N_phi = (1 + sin phi) / (1 - sin phi), compressions as magnitudes.
  const double c = 10e3, phi = 15 * kDeg;
  const double nphi = (1 + std::sin(phi)) / (1 - std::sin(phi));
  for (double s3 : {0.0, 20e3, 100e3}) {
    const DruckerPrager dp{25e6, 0.3, c, phi, 5 * kDeg, MohrCoulombMatch::Compression};
    const double s1 = s3 * nphi + 2 * c * std::sqrt(nphi);
    // Elastic axial strain to yield: (s1 - s3)/E; go to 3x that.
    const double eps_y = (s1 - s3) / 25e6;
    const Triaxial t = run_triaxial(dp, s3, 3.0 * eps_y, 12);
    // Elastic branch: axial stress = s3 + E * eps (lateral stress constant).
    EXPECT_NEAR(t.axial[1], s3 + 25e6 * 3.0 * eps_y * 2 / 12, 1e-6 * s1) << "s3 " << s3;
    // Plateau: the last four steps (eps >= 2.25 eps_y) sit on sigma_1.
    for (std::size_t k = 8; k < 12; ++k)
      EXPECT_NEAR(t.axial[k], s1, 0.005 * s1) << "s3 " << s3 << " step " << k;
    EXPECT_NEAR(t.last, s1, 1e-8 * s1);  // the exact return of the homogeneous element
  }
}

TEST(DruckerPrager, NewtonConvergesQuadratically) {
  // Plastic steps of the triaxial element with associated flow: the residual
  // sequence of full Newton with the consistent tangent falls quadratically,
  // r_{k+1} <= C r_k^2 with C r_k << 1 (asymptotically 2 correct digits per digit).
  const DruckerPrager dp{25e6, 0.3, 10e3, 15 * kDeg, 15 * kDeg, MohrCoulombMatch::Compression};
  Mesh mesh = box_mesh(1, 1, 1, 1.0, 1.0, 1.0);
  // A non-homogeneous problem: top displaced with a tilt, so that Gauss points
  // yield at different load levels.
  Model model(mesh, {Region{dp, 0.0}});
  model.set_initial_stress((Voigt() << -30e3, -30e3, -30e3, 0, 0, 0).finished());
  model.fix_node_set("zmin", {true, true, true});
  Eigen::VectorXd f = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_pressure(model.face_set("xmax"), 30e3, f);
  model.add_face_pressure(model.face_set("xmin"), 30e3, f);
  model.add_face_pressure(model.face_set("ymax"), 30e3, f);
  model.add_face_pressure(model.face_set("ymin"), 30e3, f);
  for (auto n : model.node_set("zmax")) {
    model.fix(n, 0, 0.0);
    model.fix(n, 1, 0.0);
    model.fix(n, 2, -4e-3 * (1.0 + 0.5 * mesh.nodes[static_cast<std::size_t>(n)][0]));
  }
  NewtonOptions opt;
  opt.residual_tolerance = 1e-11;
  opt.energy_tolerance = 0.0;
  StaticSolver solver(model, opt);
  const auto reps = solver.solve(f, 1);
  ASSERT_EQ(reps.size(), 1u);
  const auto& r = reps[0].residual_norms;
  ASSERT_GE(r.size(), 4u);
  std::string seq;
  for (double x : r) seq += std::to_string(x) + " ";
  RecordProperty("newton_residuals", seq);
  std::printf("Newton residual norms [N]: %s\n", seq.c_str());
  int plastic = 0;
  for (const auto& p : model.material_points()) plastic += p.mode != YieldMode::Elastic;
  EXPECT_GT(plastic, 0) << "no plastic Gauss point: the test would not test plasticity";
  // Quadratic: once in the asymptotic range (r_k / r_0 < 1e-2), each ratio
  // log(r_{k+1}/r0) / log(r_k/r0) is close to 2.
  int checked = 0;
  for (std::size_t k = 1; k + 1 < r.size(); ++k) {
    const double a = r[k] / r[0], b = r[k + 1] / r[0];
    if (a > 1e-2 || b < 1e-10) continue;
    EXPECT_GT(std::log(b) / std::log(a), 1.8) << "residuals: " << seq;
    ++checked;
  }
  EXPECT_GE(checked, 1) << "residuals: " << seq;
  EXPECT_LE(reps[0].iterations, 8) << seq;
}
