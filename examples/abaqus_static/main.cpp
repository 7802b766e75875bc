// Static FE solve of an Abaqus/CalculiX deck as it is, built against the installed
// package (continuum component only). column.inp is a static CalculiX deck: a soil
// column of two C3D20 elements on rollers (bottom and the symmetry planes x = 0,
// y = 0) under a uniform pressure p on its top. read_abaqus_deck reads its mesh,
// *MATERIAL, *SOLID SECTION, *BOUNDARY, *STEP/*STATIC and *DLOAD; solve_static
// solves the step. The column is in uniaxial stress, which hex20 elements represent
// exactly: the top settles by p H / E and the side x = L moves out by nu p L / E.
// Prints both against the closed form (E, nu and p taken from the model the deck
// built) and exits non-zero if either is off by more than 1e-6 (relative).
#include <trackbed/continuum/abaqus_deck.hpp>
#include <trackbed/continuum/mesh_lookup.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>

namespace cn = trackbed::continuum;

int main(int argc, char** argv) {
  try {
    const char* path = argc > 1 ? argv[1] : ABAQUS_STATIC_DECK;
    cn::AbaqusDeck deck = cn::read_abaqus_deck(path);
    const cn::AbaqusStaticSolution solution = cn::solve_static(deck);
    const cn::Model& model = deck.model;
    const Eigen::VectorXd& u = solution.displacement;

    // The closed form's data, from what the deck gave the model.
    const cn::LinearElastic* law = model.regions().at(0).material.target<cn::LinearElastic>();
    if (law == nullptr) {
      std::fprintf(stderr, "abaqus_static: the deck's first section is not linear elastic\n");
      return 1;
    }
    const cn::LinearElastic& soil = *law;
    double height = 0.0, width = 0.0;  // H and L [m], from the nodes
    for (const auto& x : model.mesh().nodes) {
      height = std::max(height, x.z());
      width = std::max(width, x.x());
    }
    const double top_area = model.face_area(model.face_set("TOPFACE"));
    double top_force = 0.0;  // the *DLOAD's resultant [N], downwards
    for (std::size_t n = 0; n < model.node_count(); ++n) top_force -= deck.load[3 * n + 2];
    const double pressure = top_force / top_area;

    // The top corner (x = L, y = 0, z = H): its node, and the point located in
    // its element (both throw if nothing lies there).
    const Eigen::Vector3d corner(width, 0.0, height);
    const std::int32_t node = cn::nearest_node(model.mesh(), corner, 1e-9).node;
    const cn::Probe probe = model.probe(corner, u);
    const double settlement = -u[3 * node + 2], bulge = probe.displacement.x();
    const double settlement_exact = pressure * height / soil.youngs_modulus,
                 bulge_exact = soil.poisson_ratio * pressure * width / soil.youngs_modulus;
    std::printf(
        "abaqus_static: %s, %zu nodes, %zu elements, %d Newton iteration(s): top settlement "
        "%.9g m (p H / E = %.9g), side bulge %.9g m (nu p L / E = %.9g), stress zz %.6g Pa\n",
        path, model.node_count(), model.mesh().elements.size(), solution.reports.back().iterations,
        settlement, settlement_exact, bulge, bulge_exact, probe.stress[2]);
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
