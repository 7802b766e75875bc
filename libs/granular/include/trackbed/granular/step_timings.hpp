#pragma once
/// \file
/// Where the wall time of an Engine's steps goes, phase by phase (issue 20): the
/// clump integration, the neighbour-list rebuilds, the boundaries' own per-step
/// work, the force pass's sphere–sphere loop and its boundary contacts, and what
/// is left serial around them. Each phase is timed once per step (steady_clock,
/// a few dozen reads per step, none per contact); the timings never feed back
/// into the state, so a run is the same bit for bit with or without a reader.

#include <cstdint>
#include <vector>

namespace trackbed::granular {

/// Wall times of an Engine's steps by phase [s], accumulated since the engine was
/// built or Engine::reset_step_timings(). Invariants: every time >= 0;
/// sum(part_busy) <= parts x force_pass (a part's busy time is inside the pass);
/// each part's pair_loop <= its part_busy. The force pass's sphere ranges (parts)
/// are one per thread of the engine's team, so part_busy shows the balance
/// between the threads: the force pass waits for the slowest part.
struct StepTimings {
  std::int64_t steps = 0;  ///< steps timed
  /// The clump passes: resultants, local damping, the Verlet kicks and drift, the
  /// NO_SQUISH rotation and the sphere placement (DESIGN.md §3.5) [s].
  double integration = 0.0;
  /// Neighbour-list rebuilds triggered by the half-skin test, with the history
  /// carry-over and the part balance [s].
  double neighbor_builds = 0.0;
  std::int64_t builds = 0;  ///< rebuilds triggered in the timed steps
  /// Per boundary (Engine::boundary index): its begin_step / end_step hooks
  /// (e.g. a rigid wall's own motion, an FE surface's update) [s].
  std::vector<double> boundary_hooks;
  /// Per boundary: its narrow phase and contact forces, summed over the parts
  /// (for a serial narrow phase, that phase's wall time plus the parts' force
  /// kernel) [s].
  std::vector<double> boundary_contacts;
  /// Per boundary: applying the contact reactions to it (in the parts and after
  /// the pass, e.g. an FE surface's nodal loads) [s].
  std::vector<double> boundary_reactions;
  /// The force pass's wall time, its serial preparation and wrap-up included [s].
  double force_pass = 0.0;
  /// Per part: its sphere–sphere contact loop (eqs (1)-(6)) [s].
  std::vector<double> pair_loop;
  /// Per part: all its work in the force pass (pair loop, boundary contacts,
  /// the sums onto its spheres and its reactions) [s]; the pass's wall time less
  /// a part's busy time is that part's wait.
  std::vector<double> part_busy;

  /// Sum of a per-part or per-boundary vector [s].
  [[nodiscard]] static double total(const std::vector<double>& v) {
    double s = 0.0;
    for (const double x : v) s += x;
    return s;
  }
};

}  // namespace trackbed::granular
