#pragma once
// Test helper: a structured hex20 mesh of a box [0,lx]x[0,ly]x[0,lz] with
// nx x ny x nz elements, node sets and face sets named xmin, xmax, ymin, ymax,
// zmin, zmax. (The library's generator is engineer mesh's; tests of the FE core
// build their own small meshes so they depend only on mesh.hpp.)

#include "trackbed/continuum/hex20.hpp"
#include "trackbed/continuum/mesh.hpp"
#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"

#include <map>
#include <numbers>
#include <tuple>

namespace trackbed::continuum::testing {

inline Mesh box_mesh(int nx, int ny, int nz, double lx, double ly, double lz) {
  Mesh m;
  std::map<std::tuple<int, int, int>, std::int32_t> id;
  const int gx = 2 * nx, gy = 2 * ny, gz = 2 * nz;
  for (int k = 0; k <= gz; ++k)
    for (int j = 0; j <= gy; ++j)
      for (int i = 0; i <= gx; ++i) {
        if ((i % 2) + (j % 2) + (k % 2) >= 2) continue;  // face / body centres: not hex20 nodes
        id[{i, j, k}] = static_cast<std::int32_t>(m.nodes.size());
        m.nodes.emplace_back(lx * i / gx, ly * j / gy, lz * k / gz);
        auto add = [&](const char* s, bool on) {
          if (on) m.node_sets[s].push_back(static_cast<std::int32_t>(m.nodes.size() - 1));
        };
        add("xmin", i == 0);
        add("xmax", i == gx);
        add("ymin", j == 0);
        add("ymax", j == gy);
        add("zmin", k == 0);
        add("zmax", k == gz);
      }
  for (int ez = 0; ez < nz; ++ez)
    for (int ey = 0; ey < ny; ++ey)
      for (int ex = 0; ex < nx; ++ex) {
        Hex20Nodes c{};
        for (int a = 0; a < 20; ++a) {
          const auto& nc = hex20::kNodeCoords[static_cast<std::size_t>(a)];
          c[static_cast<std::size_t>(a)] =
              id.at({2 * ex + 1 + static_cast<int>(nc[0]), 2 * ey + 1 + static_cast<int>(nc[1]),
                     2 * ez + 1 + static_cast<int>(nc[2])});
        }
        const auto e = static_cast<std::int32_t>(m.elements.size());
        m.elements.push_back(c);
        m.element_block.push_back(0);
        if (ez == 0) m.face_sets["zmin"].push_back({e, 0});
        if (ez == nz - 1) m.face_sets["zmax"].push_back({e, 1});
        if (ey == 0) m.face_sets["ymin"].push_back({e, 2});
        if (ex == nx - 1) m.face_sets["xmax"].push_back({e, 3});
        if (ey == ny - 1) m.face_sets["ymax"].push_back({e, 4});
        if (ex == 0) m.face_sets["xmin"].push_back({e, 5});
      }
  m.block_names = {"block"};
  return m;
}

/// The box's supports: rollers on the x and y faces (normal component fixed), the
/// bottom (zmin) fixed in all three components.
inline void fix_box_rollers(Model& model) {
  model.fix_node_set("xmin", {true, false, false});
  model.fix_node_set("xmax", {true, false, false});
  model.fix_node_set("ymin", {false, true, false});
  model.fix_node_set("ymax", {false, true, false});
  model.fix_node_set("zmin", {true, true, true});
}

/// 2x1x2 box of 1 m x 0.25 m x 0.5 m: bottom layer linear elastic (block 0,
/// 300 MPa), top layer Drucker–Prager (block 1: 25 MPa, nu 0.3, c = 10 kPa,
/// phi = 15 deg, the given dilation angle); rollers on the x and y faces, the
/// bottom fixed.
inline Model two_block_model(double psi_deg = 15.0) {
  constexpr double kDeg = std::numbers::pi / 180.0;
  Mesh mesh = box_mesh(2, 1, 2, 1.0, 0.25, 0.5);
  for (std::size_t e = 0; e < mesh.elements.size(); ++e) mesh.element_block[e] = e < 2 ? 0 : 1;
  mesh.block_names = {"foundation", "embankment"};
  Model model(mesh, {Region{LinearElastic{300e6, 0.3}, 2700.0},
                     Region{DruckerPrager{25e6, 0.3, 10e3, 15 * kDeg, psi_deg * kDeg}, 2000.0}});
  fix_box_rollers(model);
  return model;
}

/// The reference track substructure mesh (DESIGN.md §6) with the foundation linear
/// elastic (300 MPa) and the given embankment region, and the reference rollers: x
/// fixed on the x faces, y on the y faces, z at the bottom (the three components' free
/// sets differ).
inline Model reference_model(const Region& embankment) {
  Model model(make_track_substructure_mesh(),
              {Region{LinearElastic{300e6, 0.3}, 27e3 / 9.81}, embankment});
  model.fix_node_set("x_min", {true, false, false});
  model.fix_node_set("x_max", {true, false, false});
  model.fix_node_set("y_min", {false, true, false});
  model.fix_node_set("y_max", {false, true, false});
  model.fix_node_set("bottom", {false, false, true});
  return model;
}

/// The same, linear elastic (embankment 25 MPa).
inline Model linear_reference_model() {
  return reference_model(Region{LinearElastic{25e6, 0.3}, 20e3 / 9.81});
}

}  // namespace trackbed::continuum::testing
