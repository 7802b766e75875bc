#pragma once
/// \file
/// Is a granular bed at rest? The stated test of DESIGN.md §6 ("a bed at rest"):
/// four measures of the engine's state after its last step, each against a
/// threshold, that must all hold. Callers (pack_ballast, the track model's
/// seating) apply it twice in a row some milliseconds apart, so that a bed
/// passing through a momentary lull is not taken for one at rest.
///
/// The measures:
///  - kinetic energy (translational + rotational) over M |g| d, M the bed's
///    mass and d a length scale (the mean stone diameter): the energy of
///    lifting the bed by one stone;
///  - the unbalanced-force ratio: the mean over clumps of |sum of its contact
///    forces + its weight| over the mean contact-force magnitude (the PFC
///    convention); external loads set with Engine::set_external_load are not
///    counted (the callers hold none while testing);
///  - the fastest clump's speed: its displacement since the previous test
///    over the time between them when the caller gives the earlier positions
///    (a rattler vibrating in its cage then does not count as moving; a stone
///    sliding into a gap does), else its instantaneous speed;
///  - the support reaction against what it carries: the vertical force the
///    supporting boundaries take, -sum F_b,z over the boundaries that are not
///    loads, against M |g| + sum F_b,z over the loading boundaries (a sleeper
///    pressed on the bed), relative.
/// Gravity is taken along -z (the engine's gravity norm is used).

#include <span>
#include <string>

#include "trackbed/granular/engine.hpp"

namespace trackbed::granular {

/// Thresholds of the rest test (each must hold).
struct RestCriteria {
  /// Kinetic energy / (M |g| d) below this [-].
  double kinetic_energy_fraction = 1e-6;
  /// Mean |net force on a clump| / mean |contact force| below this [-].
  double unbalanced_force_ratio = 0.01;
  /// Fastest clump speed below this [m/s].
  double max_speed = 0.005;
  /// |support reaction - supported load| / supported load below this [-].
  double reaction_tolerance = 0.005;
  /// Simulated time between the two tests that must both pass [s] (> 0).
  double interval = 0.005;
};

/// The measures of the rest test at the engine's current state.
struct RestMeasures {
  double kinetic_energy_ratio = 0.0;    ///< KE / (M |g| d) [-]
  double unbalanced_force_ratio = 0.0;  ///< mean |net clump force| / mean |contact force| [-]
  double max_speed = 0.0;               ///< fastest clump speed [m/s]
  int fastest_clump = -1;               ///< index of the fastest clump (-1: none)
  Eigen::Vector3d fastest_position = Eigen::Vector3d::Zero();  ///< its centre [m]
  double support_reaction = 0.0;  ///< vertical force on the supporting boundaries [N]
  double supported_load = 0.0;    ///< bed weight + loads pressed on it [N]
  /// (support_reaction - supported_load) / supported_load [-] (0 for an empty bed).
  [[nodiscard]] double reaction_error() const {
    return supported_load > 0.0 ? (support_reaction - supported_load) / supported_load : 0.0;
  }
  /// True if every measure meets `c`.
  [[nodiscard]] bool at_rest(const RestCriteria& c) const;
  /// The measures that fail `c`, for messages ("" if none), e.g.
  /// "kinetic energy 3.1e-5 M g d (limit 1e-6), fastest clump 0.02 m/s (limit 0.005)".
  [[nodiscard]] std::string failures(const RestCriteria& c) const;
  /// All four measures in one line, for logs.
  [[nodiscard]] std::string describe() const;
};

/// Measures `e` after its last step. `length_scale` d [m] (> 0) scales the
/// kinetic energy; `loading` lists the boundary indices whose force is a load
/// on the bed (its other boundaries support it). With `earlier_positions`
/// (the clump centres `interval` [s] > 0 before, one per clump) the fastest
/// clump is the one that moved farthest since then. Throws
/// std::invalid_argument for d <= 0, a boundary index out of range, or
/// earlier positions of the wrong count or without a positive interval.
RestMeasures measure_rest(const Engine& e, double length_scale, std::span<const int> loading = {},
                          std::span<const Eigen::Vector3d> earlier_positions = {},
                          double interval = 0.0);

/// What holds clump `clump` of `e` (or fails to), for the message of a bed that
/// will not come to rest: its centre, velocity and angular velocity, then its
/// contacts of the last force pass, the stones' summed and each boundary's by
/// name, with the normal force and the tangential-to-normal ratio |F_t| / F_n
/// against the pair's friction coefficient (a contact at its Coulomb limit is
/// sliding). One line, e.g. "clump 7 at (0.1, 0.2, 0.3) m, v (0, 0, -0.02) m/s,
/// w (0, 0, 0) rad/s; 4 stone contacts (F_n 12 N, 1 sliding); 'y-max roller':
/// F_n 3.1 N, |F_t|/F_n 0 (friction 0)". Throws std::out_of_range for a clump
/// that does not exist.
std::string describe_clump(const Engine& e, int clump);

}  // namespace trackbed::granular
