#pragma once
/// \file
/// The rail on DEM sleepers (rail_on_sleepers.hpp) in a coupled model's steps
/// (coupled_model.hpp): a CoupledStepObserver that advances the rail after each
/// DEM sub-step and then forwards every call to a second observer (a
/// CoupledModel holds one observer, and the driver has its own bookkeeping, as
/// the app's impulses of its loads and walls).
///
/// Why dem_step_done is the place. RailOnSleepers::advance needs the sleepers'
/// poses complete at the step's end t_n. The sub-steps of an FE step run in one
/// Engine::step(n, hook) (CoupledModel's DEM side), whose fused clump pass
/// leaves the clumps half a step on at the hook; but the sleepers are free
/// RigidWall boundaries, whose second half kick (end_step) runs before the hook
/// and whose next kick and drift (begin_step) after it (granular
/// engine_step.cpp). At the hook they are at t_n exactly: the state that
/// Engine::step(n, hook) gives the Winkler test bed, on which the rail is
/// verified (tests/coupling/rail_step_observer_test.cpp: the same numbers, bit
/// for bit). The single-step path (DEM side's advance(dt)) calls the observer
/// after a whole Engine::step(), the same numbers again (Engine::step).
///
/// Use: build the coupled model, start() it (which fixes the DEM step), build
/// the rail on sleepers that are boundaries of the model's engine at the
/// engine's time with layout.time_step = engine.time_step(), then
/// model.set_observer(&observer). One virtual call and one rail step per DEM
/// step; no allocation.

#include "trackbed/coupling/coupled_step_observer.hpp"
#include "trackbed/coupling/rail_on_sleepers.hpp"

namespace trackbed::coupling {

/// Drives a RailOnSleepers from a CoupledModel's DEM sub-steps (file comment).
/// Invariant: the rail is at the engine's time before each DEM step.
class RailStepObserver final : public CoupledStepObserver {
 public:
  /// Drives `rail`, then calls `next` (nullptr: none); both kept by reference.
  explicit RailStepObserver(RailOnSleepers& rail, CoupledStepObserver* next = nullptr)
      : rail_(rail), next_(next) {}

  /// Steps the rail to engine.time() (RailOnSleepers::advance; first
  /// set_time_step(dt) where the engine's step dt [s] differs from the rail's),
  /// then forwards. Throws std::logic_error naming both times if the rail was
  /// not at engine.time() - dt (built at another time, or driven elsewhere too).
  void dem_step_done(const granular::Engine& engine, double dt) override;
  /// Forwards to the next observer.
  void coupled_step_done(const CoupledStepReport& report) override;

  /// Sets the observer to forward to (nullptr: none).
  void set_next(CoupledStepObserver* next) { next_ = next; }
  /// The observer forwarded to, or nullptr.
  [[nodiscard]] CoupledStepObserver* next() const { return next_; }
  /// The rail driven.
  [[nodiscard]] RailOnSleepers& rail() const { return rail_; }

 private:
  RailOnSleepers& rail_;
  CoupledStepObserver* next_;
};

}  // namespace trackbed::coupling
