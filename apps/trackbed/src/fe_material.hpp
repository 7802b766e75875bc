#pragma once
// The FE constitutive model of a scenario material (shared by the FEM-only and
// the track models, so both read a [materials.X] table the same way).

#include "trackbed/app/scenario.hpp"

#include <trackbed/continuum/drucker_prager.hpp>
#include <trackbed/continuum/linear_elastic.hpp>
#include <trackbed/continuum/material.hpp>
#include <trackbed/continuum/model.hpp>

#include <array>
#include <string>

namespace trackbed::app {

/// The constitutive law of a scenario material: Drucker–Prager when the
/// scenario says so, linear elastic otherwise (continuum::Material wraps either;
/// a further law plugs in here as another continuum law, material.hpp).
inline continuum::Material fe_material(const Material& m) {
  if (m.model == "drucker_prager") {
    continuum::DruckerPrager dp;
    dp.youngs_modulus = m.young_modulus;
    dp.poisson_ratio = m.poisson_ratio;
    dp.cohesion = m.cohesion;
    dp.friction_angle = m.friction_angle;
    dp.dilation_angle = m.dilation_angle;
    return dp;
  }
  return continuum::LinearElastic{m.young_modulus, m.poisson_ratio};
}

/// The [boundary] table on a model (DESIGN.md §4): each of x_faces, y_faces and
/// bottom is "free", "roller" (fixed along its normal, axis 0, 1, 2) or
/// "fixed" (all components); `bottom_set` names the bottom node set.
inline void apply_boundary_conditions(const BoundaryConditions& b, continuum::Model& model,
                                      const std::string& bottom_set) {
  auto bc = [&](const std::string& kind, std::array<const char*, 2> sets, int axis) {
    if (kind == "free") return;
    std::array<bool, 3> comp{false, false, false};
    if (kind == "fixed") comp = {true, true, true};
    comp[static_cast<std::size_t>(axis)] = true;
    for (const char* set : sets) {
      if (set != nullptr) model.fix_node_set(set, comp);
    }
  };
  bc(b.x_faces, {"x_min", "x_max"}, 0);
  bc(b.y_faces, {"y_min", "y_max"}, 1);
  bc(b.bottom, {bottom_set.c_str(), nullptr}, 2);
}

}  // namespace trackbed::app
