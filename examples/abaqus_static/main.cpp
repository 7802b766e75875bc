// Static FE solve of an imported Abaqus/CalculiX deck, built against the installed
// package (continuum component only). column.inp is a static CalculiX deck: a soil
// column of two C3D20 elements on rollers (bottom and the symmetry planes x = 0,
// y = 0) under a uniform pressure p on its top. read_abaqus_inp imports its mesh,
// node sets and surfaces; its *MATERIAL, *BOUNDARY and *DLOAD are re-entered below
// (the reader skips them today, issue 19 §6). The column is in uniaxial stress, which
// hex20 elements represent exactly: the top settles by p H / E and the side x = L moves
// out by nu p L / E. Prints both against the closed form and exits non-zero if either
// is off by more than 1e-6 (relative).
#include <trackbed/continuum/abaqus.hpp>
#include <trackbed/continuum/model.hpp>
#include <trackbed/continuum/static_solver.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <utility>

namespace cn = trackbed::continuum;

int main(int argc, char** argv) {
  try {
    const char* deck = argc > 1 ? argv[1] : ABAQUS_STATIC_DECK;
    cn::Mesh mesh = cn::read_abaqus_inp(deck);
    // The deck's *ELASTIC, *DENSITY and *DLOAD values.
    constexpr double kE = 5.0e7;       // Young's modulus [Pa]
    constexpr double kNu = 0.3;        // Poisson's ratio [-]
    constexpr double kRho = 2000.0;    // density [kg/m^3] (no gravity in this step)
    constexpr double kPressure = 2e4;  // on surface TOPFACE [Pa]
    double height = 0.0, width = 0.0;  // H and L [m], from the nodes
    for (const auto& x : mesh.nodes) {
      height = std::max(height, x.z());
      width = std::max(width, x.x());
    }
    cn::Model model(std::move(mesh), {cn::Region{cn::LinearElastic{kE, kNu}, kRho}});
    // *BOUNDARY: BOTTOM 3,3; XSYM 1,1; YSYM 2,2.
    model.fix_node_set("BOTTOM", {false, false, true});
    model.fix_node_set("XSYM", {true, false, false});
    model.fix_node_set("YSYM", {false, true, false});
    Eigen::VectorXd f = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
    model.add_face_pressure(model.face_set("TOPFACE"), kPressure, f);  // *DLOAD P2

    cn::StaticSolver solver(model);  // *STEP, *STATIC
    solver.solve(f);
    const Eigen::VectorXd& u = solver.displacement();

    // The top corner (x = L, y = 0, z = H); probe() throws if it is outside the mesh.
    const cn::Probe probe = model.probe(Eigen::Vector3d(width, 0.0, height), u);
    const double settlement = -probe.displacement.z(), bulge = probe.displacement.x();
    const double settlement_exact = kPressure * height / kE,
                 bulge_exact = kNu * kPressure * width / kE;
    std::printf(
        "abaqus_static: %s, %zu nodes, %zu elements: top settlement %.9g m (p H / E = "
        "%.9g), side bulge %.9g m (nu p L / E = %.9g), stress zz %.6g Pa\n",
        deck, model.node_count(), model.mesh().elements.size(), settlement, settlement_exact, bulge,
        bulge_exact, probe.stress[2]);
    if (!(std::abs(settlement / settlement_exact - 1.0) < 1e-6) ||
        !(std::abs(bulge / bulge_exact - 1.0) < 1e-6)) {
      std::printf("abaqus_static: FAILED: off the closed form by more than 1e-6\n");
      return 1;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "abaqus_static: %s\n", e.what());
    return 1;
  }
}
