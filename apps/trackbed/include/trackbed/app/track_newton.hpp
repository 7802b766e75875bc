#pragma once
/// \file
/// The Newton controls of the track model's FE steps (docs/DESIGN.md §6.7):
/// modified Newton on the reused elastic factor, to a relative residual
/// tolerance of `time.newton_tolerance` and an energy tolerance of its square.

#include "trackbed/app/scenario.hpp"

#include <trackbed/continuum/static_solver.hpp>

namespace trackbed::app {

/// The NewtonOptions of a track scenario's FE steps: modified Newton,
/// residual_tolerance = t.newton_tolerance [-], energy_tolerance = its square
/// [-], 60 iterations at most. Throws std::invalid_argument naming
/// time.newton_tolerance unless 0 < t.newton_tolerance <= 1e-3.
[[nodiscard]] continuum::NewtonOptions track_newton_options(const TimeControl& t);

}  // namespace trackbed::app
