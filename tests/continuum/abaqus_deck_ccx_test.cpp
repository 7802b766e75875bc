// Two static CalculiX decks run as they are (read_abaqus_deck + solve_static)
// against CalculiX 2.20's own results for them, stored next to the decks
// (tests/data/ccx: make_decks.py writes the decks; <deck>.dat is ccx's output).
// The same elements, Gauss rules and loads give the same discrete solution, so
// the only difference is round-off and the 7 significant digits of the .dat.
#include "trackbed/continuum/abaqus_deck.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

namespace tc = trackbed::continuum;

namespace {

const std::string kDir = std::string(TRACKBED_TEST_DATA_DIR) + "/ccx/";

/// CalculiX's *NODE PRINT blocks of a .dat: node id -> (x, y, z) for
/// "displacements" and for "forces".
struct CcxResult {
  std::map<long long, Eigen::Vector3d> u, rf;
};

CcxResult read_dat(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in) << path;
  CcxResult r;
  std::map<long long, Eigen::Vector3d>* block = nullptr;
  std::string line;
  while (std::getline(in, line)) {
    if (line.find("displacements") != std::string::npos) {
      block = &r.u;
      continue;
    }
    if (line.find("forces") != std::string::npos) {
      block = &r.rf;
      continue;
    }
    std::istringstream s(line);
    long long id = 0;
    Eigen::Vector3d v;
    if (block != nullptr && (s >> id >> v[0] >> v[1] >> v[2])) (*block)[id] = v;
  }
  return r;
}

/// Largest |ours - ccx| over every node and component, relative to the largest
/// |ccx| (the .dat rounds each value to 7 significant digits: 5e-7 of itself).
struct Difference {
  double max_relative = 0.0;  ///< max |d| / max |ccx|
  double max_ccx = 0.0;
  std::size_t compared = 0;
};

Difference compare(const tc::Mesh& mesh, const Eigen::VectorXd& ours,
                   const std::map<long long, Eigen::Vector3d>& ccx) {
  Difference d;
  for (const auto& [id, v] : ccx) d.max_ccx = std::max(d.max_ccx, v.cwiseAbs().maxCoeff());
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n) {
    const auto it = ccx.find(tc::node_id(mesh, static_cast<std::int64_t>(n)));
    if (it == ccx.end()) continue;
    const Eigen::Vector3d mine = ours.segment<3>(3 * static_cast<Eigen::Index>(n));
    d.max_relative =
        std::max(d.max_relative, (mine - it->second).cwiseAbs().maxCoeff() / d.max_ccx);
    ++d.compared;
  }
  return d;
}

struct Solved {
  tc::AbaqusDeck deck;
  tc::AbaqusStaticSolution solution;
};

Solved solve(const std::string& name) {
  tc::AbaqusDeck deck = tc::read_abaqus_deck(kDir + name + ".inp");
  tc::AbaqusStaticSolution s = tc::solve_static(deck);
  return {std::move(deck), std::move(s)};
}

}  // namespace

// A 1 x 0.1 x 0.2 m steel cantilever of 5 x 1 x 2 C3D20, clamped, under three
// *CLOADs at its tip (a node set and two single nodes); the step's *BOUNDARY moves
// the clamp by 10 um in x (a DOF given again keeps the later value, in CalculiX too).
TEST(AbaqusDeckCcx, CantileverUnderTipLoadsMatchesCalculix) {
  auto [deck, s] = solve("cantilever");
  EXPECT_EQ(deck.model.gauss_points_per_element(), 27);
  ASSERT_TRUE(s.reports.back().converged);
  const CcxResult ccx = read_dat(kDir + "cantilever.dat");
  const tc::Mesh& mesh = deck.model.mesh();
  const Difference du = compare(mesh, s.displacement, ccx.u);
  EXPECT_EQ(du.compared, mesh.nodes.size());
  // 7 printed digits: each value within 5e-7 of itself, so 1e-6 of the largest.
  EXPECT_LT(du.max_relative, 1e-6) << "largest |u| " << du.max_ccx << " m";
  std::printf("u: max |ours - ccx| / max |ccx| = %.3g\n", du.max_relative);
  EXPECT_GT(du.max_ccx, 1e-5);  // the tip deflection, not a trivial zero
  for (const std::int32_t n : deck.model.node_set("CLAMP")) {
    EXPECT_EQ(s.displacement[3 * n], 1e-5);
    EXPECT_EQ(s.displacement.segment<2>(3 * n + 1).norm(), 0.0);
  }
  // CalculiX's RF is the internal nodal force f_int = reactions + f_ext.
  const Eigen::VectorXd f_int = s.reactions + deck.load;
  const Difference dr = compare(mesh, f_int, ccx.rf);
  EXPECT_EQ(dr.compared, mesh.nodes.size());
  EXPECT_LT(dr.max_relative, 1e-6) << "largest |RF| " << dr.max_ccx << " N";
  std::printf("RF: max |ours - ccx| / max |ccx| = %.3g\n", dr.max_relative);
  // Equilibrium: the reactions balance the 12 x 100 N + 250 N + 1 kN of the tip.
  Eigen::Vector3d total = Eigen::Vector3d::Zero();
  for (Eigen::Index n = 0; n < s.reactions.size() / 3; ++n) total += s.reactions.segment<3>(3 * n);
  const int tip_nodes = static_cast<int>(deck.model.node_set("TIP").size());
  EXPECT_NEAR(total.x(), -1000.0, 1e-6);
  EXPECT_NEAR(total.y(), -250.0, 1e-6);
  EXPECT_NEAR(total.z(), 100.0 * tip_nodes, 1e-6);
}

// A 1 m soil cube of 2 x 2 x 2 C3D20R in two layers of two materials: bottom
// clamped, rollers on y = 0, the face x = 1 pushed in by a prescribed 1 mm;
// gravity, 20 kPa on the top (*DLOAD P2), 5 kPa on x = 0 (P6) and 3 kPa on y = 1
// (*DSLOAD on a *SURFACE). ccx reports 8 integration points per element.
TEST(AbaqusDeckCcx, BlockUnderGravityPressureAndPrescribedDisplacementMatchesCalculix) {
  auto [deck, s] = solve("block");
  EXPECT_EQ(deck.model.gauss_points_per_element(), 8);  // C3D20R: 2x2x2
  ASSERT_EQ(deck.model.mesh().block_names, (std::vector<std::string>{"LOWER", "UPPER"}));
  ASSERT_TRUE(s.reports.back().converged);
  const CcxResult ccx = read_dat(kDir + "block.dat");
  const tc::Mesh& mesh = deck.model.mesh();
  const Difference du = compare(mesh, s.displacement, ccx.u);
  EXPECT_EQ(du.compared, mesh.nodes.size());
  EXPECT_LT(du.max_relative, 1e-6) << "largest |u| " << du.max_ccx << " m";
  std::printf("u: max |ours - ccx| / max |ccx| = %.3g\n", du.max_relative);
  EXPECT_GT(du.max_ccx, 1e-3);  // settlement, beyond the 1 mm push
  for (const std::int32_t n : deck.model.node_set("PUSHED"))
    EXPECT_EQ(s.displacement[3 * n], -1e-3) << "node " << tc::node_id(mesh, n);
  const Eigen::VectorXd f_int = s.reactions + deck.load;
  const Difference dr = compare(mesh, f_int, ccx.rf);
  EXPECT_EQ(dr.compared, mesh.nodes.size());
  EXPECT_LT(dr.max_relative, 1e-6) << "largest |RF| " << dr.max_ccx << " N";
  std::printf("RF: max |ours - ccx| / max |ccx| = %.3g\n", dr.max_relative);
  // The load vector itself: weight 9.81 (0.5 1900 + 0.5 2100) N down, 20 kN
  // down on the top, 5 kN in +x on x = 0, 3 kN in -y on y = 1.
  Eigen::Vector3d total = Eigen::Vector3d::Zero();
  for (Eigen::Index n = 0; n < deck.load.size() / 3; ++n) total += deck.load.segment<3>(3 * n);
  EXPECT_NEAR(total.x(), 5e3, 1e-8);
  EXPECT_NEAR(total.y(), -3e3, 1e-8);
  EXPECT_NEAR(total.z(), -2e4 - 9.81 * 2000.0, 1e-8);
}
