#pragma once
/// \file
/// A hook into the steps of a coupled model (coupled_model.hpp): what a driver
/// books per DEM sub-step or per coupled step (impulses of its own loads and
/// walls, time series) without re-implementing the subdomain adapters.
/// Called once per step, never per contact.

#include "trackbed/coupling/subcycling.hpp"
#include "trackbed/granular/engine.hpp"

namespace trackbed::coupling {

/// Observer of a CoupledModel's steps; the defaults do nothing.
class CoupledStepObserver {
 public:
  virtual ~CoupledStepObserver();
  /// After each DEM sub-step of `dt` [s]; `engine` is at the step's end time
  /// (engine.time()), its boundaries' force() are those of that step. The
  /// sub-steps of an FE step run in one Engine::step(n), so the clumps may
  /// already be half a step further (Engine::step): read their state in
  /// coupled_step_done. The boundaries, free walls included, are at the step's
  /// end: their end_step (a free wall's second half kick) runs before this call,
  /// their next begin_step after it (rail_step_observer.hpp relies on it).
  virtual void dem_step_done(const granular::Engine& engine, double dt);
  /// After each coupled (FE) step, with its diagnostics (SubcyclingDriver::step).
  virtual void coupled_step_done(const CoupledStepReport& report);
};

}  // namespace trackbed::coupling
