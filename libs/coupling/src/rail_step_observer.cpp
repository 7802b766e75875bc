#include "trackbed/coupling/rail_step_observer.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace trackbed::coupling {

void RailStepObserver::dem_step_done(const granular::Engine& engine, double dt) {
  // Half a step of slack: the two clocks add the same dt's, but a rail built at
  // a rounded time is still the right one.
  if (!(std::abs(rail_.time() + dt - engine.time()) <= 0.5 * dt))
    throw std::logic_error(fmt::format(
        "rail step observer: the rail is at t = {} s, the engine's step of {} s ended at "
        "t = {} s: build the rail at the engine's time (after the model's start()) and advance "
        "it by this observer alone",
        rail_.time(), dt, engine.time()));
  if (dt != rail_.time_step()) rail_.set_time_step(dt);
  rail_.advance();
  if (next_ != nullptr) next_->dem_step_done(engine, dt);
}

void RailStepObserver::coupled_step_done(const CoupledStepReport& report) {
  if (next_ != nullptr) next_->coupled_step_done(report);
}

}  // namespace trackbed::coupling
