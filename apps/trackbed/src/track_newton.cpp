#include "trackbed/app/track_newton.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace trackbed::app {

continuum::NewtonOptions track_newton_options(const TimeControl& t) {
  const double tol = t.newton_tolerance;
  if (!(tol > 0.0 && tol <= 1e-3) || !std::isfinite(tol))
    throw std::invalid_argument(
        fmt::format("time.newton_tolerance = {} is out of range; give 0 < x <= 1e-3 (default "
                    "1e-5)",
                    tol));
  continuum::NewtonOptions o;
  o.modified = true;  // reuse the elastic factorisation (one per step size)
  // The FE load is the DEM's sub-step average, noisy at ~1e-3 of the force
  // scale. 1e-5 stays a hundred times below that noise: on the reference
  // model's loaded stage it takes 2.89 modified-Newton iterations per step
  // against 3.30 at 1e-6, with the sleeper's settlement after 718 FE steps
  // within 3e-7 m of 1e-6's, while both differ from 1e-9's by 7e-6 m (the
  // DEM's own amplification of rounding); 1e-4 (2.35 iterations) moves it by
  // 1.7e-5 m, above that floor (DESIGN.md §6.7).
  o.residual_tolerance = tol;
  // |du . r| <= tol^2 |du_0 . r_0|: the energy of a correction scales as the
  // square of the residual, so this asks the same of it as the residual test.
  o.energy_tolerance = tol * tol;
  o.max_iterations = 60;
  return o;
}

}  // namespace trackbed::app
