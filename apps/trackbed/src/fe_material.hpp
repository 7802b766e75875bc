#pragma once
// The FE constitutive model of a scenario material (shared by the FEM-only and
// the track models, so both read a [materials.X] table the same way).

#include "trackbed/app/scenario.hpp"

#include <trackbed/continuum/material.hpp>

namespace trackbed::app {

/// Drucker–Prager when the scenario says so, linear elastic otherwise.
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

}  // namespace trackbed::app
