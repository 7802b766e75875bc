#pragma once
// Internal: the builders of each scenario kind (model_*.cpp).

#include "trackbed/app/simulation.hpp"

namespace trackbed::app::detail {

/// DEM-only model from [dem] primitives.
std::unique_ptr<Simulation> make_dem_simulation(const Scenario& s, const SimulationContext& ctx);
/// FEM-only model from [fem] primitives.
std::unique_ptr<Simulation> make_fem_simulation(const Scenario& s, const SimulationContext& ctx);
/// The coupled track model of DESIGN.md §6.
std::unique_ptr<Simulation> make_track_simulation(const Scenario& s, const SimulationContext& ctx);

}  // namespace trackbed::app::detail
