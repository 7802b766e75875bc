#include "trackbed/app/simulation.hpp"

#include <fmt/format.h>

#include <stdexcept>

namespace trackbed::app {

std::unique_ptr<Simulation> make_simulation(const Scenario& s, const SimulationContext&) {
  throw std::runtime_error(fmt::format(
      "scenario kind '{}' cannot run yet: the DEM engine and FE solver of trackbed are not "
      "committed; `trackbed check` validates the scenario",
      s.kind));
}

int run_clumps_command(int, int, std::uint64_t, const std::string&) {
  throw std::runtime_error(
      "trackbed clumps: the clump generator of trackbed::granular is not there yet");
}

}  // namespace trackbed::app
