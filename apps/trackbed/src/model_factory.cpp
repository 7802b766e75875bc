#include "model_kinds.hpp"
#include "trackbed/app/simulation.hpp"

#include <fmt/format.h>

#include <stdexcept>

namespace trackbed::app {

std::unique_ptr<Simulation> make_simulation(const Scenario& s, const SimulationContext& ctx) {
  if (s.kind == "dem") return detail::make_dem_simulation(s, ctx);
  if (s.kind == "fem") return detail::make_fem_simulation(s, ctx);
  return detail::make_track_simulation(s, ctx);
}

}  // namespace trackbed::app
