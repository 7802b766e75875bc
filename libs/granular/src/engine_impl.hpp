// Private to trackbed::granular: Engine::Impl and the helpers the engine_*.cpp files share.
#pragma once

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <stdexcept>
#include <vector>

#include <fmt/format.h>
#include <Eigen/Core>

#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/step_timings.hpp"

namespace trackbed::granular {

namespace detail {

// Key of a boundary contact history: sphere, then feature.
struct BoundaryKey {
  std::int32_t sphere;
  std::int64_t feature;
  friend bool operator<(const BoundaryKey& a, const BoundaryKey& b) {
    return a.sphere != b.sphere ? a.sphere < b.sphere : a.feature < b.feature;
  }
  friend bool operator==(const BoundaryKey& a, const BoundaryKey& b) = default;
};

// Process-wide source of fresh neighbour-list epochs (SphereView::epoch); defined
// once (engine_neighbors.cpp), so that all of the engine's sources draw from one counter.
std::int64_t next_epoch();

// Throws std::invalid_argument unless `clump` is one of n clumps (fn: the caller, for the message).
inline void check_clump(int clump, std::size_t n, const char* fn) {
  if (clump < 0 || static_cast<std::size_t>(clump) >= n)
    throw std::invalid_argument(
        fmt::format("Engine::{}: clump {} does not exist ({} clumps)", fn, clump, n));
}

}  // namespace detail

struct Engine::Impl {
  int threads = 1;
  int team = 1;  // threads actually used: 1 for small systems, where a parallel region costs more
                 // than it saves
  double skin = 0.0;
  NeighborList nlist;
  std::vector<ContactHistory> hist;              // per neighbour entry
  std::vector<Eigen::Vector3d> entry_force;      // force on i of the last pass (touching entries)
  std::vector<std::uint8_t> touching;            // per neighbour entry
  std::vector<std::array<double, 2>> pair_geom;  // per neighbour entry: sqrt(R*), m*
  // One boundary's contacts with the spheres of one force-pass part, in key order,
  // overlapping only: what the contacts are, the history after the step, the force
  // on the boundary and the energy terms (elastic, dissipated, power) per contact.
  struct BoundaryPart {
    std::vector<BoundaryContact> found;
    std::vector<ContactHistory> hist;
    std::vector<Eigen::Vector3d> force_on_boundary;
    std::vector<std::array<double, 3>> energy;
    // Thrown in the part's narrow phase / its reactions; rethrown after the region.
    std::exception_ptr error, apply_error;
  };
  // Per boundary: the parts being computed and those of the last completed pass (whose
  // sphere ranges are `last_bounds`); together, in part order, all contacts sorted by key.
  struct BoundaryState {
    std::vector<BoundaryPart> parts, last;
    std::vector<std::int64_t> last_bounds{0, 0};
    std::vector<BoundaryContact> serial;  // narrow phase of a boundary without ranges
    [[nodiscard]] std::size_t contact_count() const {
      std::size_t c = 0;
      for (const auto& p : last) c += p.found.size();
      return c;
    }
  };
  std::vector<BoundaryState> bstate;
  std::vector<std::uint8_t> by_range;  // per boundary: narrow phase by sphere range this pass
  // Force-pass parts (one per thread of the team): part t owns spheres
  // [part[t], part[t+1]) and writes their forces directly; its partners beyond go to its
  // spill buffers tforce[t], ttorque[t] (index j - part[t+1]). Set at each list build.
  std::vector<std::int64_t> part{0, 0};
  std::vector<std::vector<Eigen::Vector3d>> tforce, ttorque;
  std::vector<double> t_elastic, t_dissipated;
  std::vector<double> t_work;  // per thread: external work, local-damping dissipation
  std::vector<std::uint8_t> clump_isotropic;              // I1 = I2 = I3
  std::vector<std::uint8_t> clump_simple;                 // one sphere at the centre of mass
  std::vector<double> clump_inv_mass, clump_inv_inertia;  // 1/m; 1/I (isotropic only)
  double elastic = 0.0, dissipated = 0.0, external_work = 0.0;
  std::int64_t steps_since_build = 0;
  std::int64_t epoch = 0;   // SphereView::epoch of the current lists
  double max_radius = 0.0;  // SphereView::max_radius: of the spheres the lists were built for
  bool need_build = true;
  bool parts_without_boundaries = false;  // the parts were balanced with no boundary contact
  StepTimings timings;                    // Engine::step_timings()
  // Per part and boundary, this force pass: contact and reaction times [s]
  // (index 2 (t nb + b) and 2 (t nb + b) + 1), summed into `timings` after the region.
  std::vector<double> t_boundary_times;
};

namespace detail {
// The step timings' clock.
using StepClock = std::chrono::steady_clock;
// Seconds since `t0`.
inline double seconds_since(StepClock::time_point t0) {
  return std::chrono::duration<double>(StepClock::now() - t0).count();
}
}  // namespace detail

}  // namespace trackbed::granular
