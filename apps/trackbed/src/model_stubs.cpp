// Kinds whose library pieces are not committed yet: refused with what is missing.
#include "model_kinds.hpp"

#include <fmt/format.h>

#include <stdexcept>

namespace trackbed::app::detail {

std::unique_ptr<Simulation> make_fem_simulation(const Scenario&, const SimulationContext&) {
  throw std::runtime_error(
      "scenario kind 'fem' cannot run yet: the FE model and Newmark solver of trackbed::continuum "
      "(model.hpp, newmark.hpp) are not committed; `trackbed check` validates the scenario");
}
std::unique_ptr<Simulation> make_track_simulation(const Scenario&, const SimulationContext&) {
  throw std::runtime_error(
      "scenario kind 'track' cannot run yet: it needs the FE model and Newmark solver of "
      "trackbed::continuum (model.hpp, newmark.hpp), which are not committed; `trackbed check` "
      "validates the scenario");
}

}  // namespace trackbed::app::detail
