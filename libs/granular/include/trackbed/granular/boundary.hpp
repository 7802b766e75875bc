#pragma once
/// \file
/// The DEM boundary interface: what a sphere can touch, and where its reaction
/// goes (DESIGN.md §3.2, §3.4, §5). Planes, rigid boxes and triangle meshes
/// implement it in trackbed::granular; the FE face set of the embankment
/// implements it in trackbed::coupling.
///
/// Calls are coarse-grained: one virtual call per boundary per step, each
/// handling all spheres, so that nothing virtual sits in the per-contact loop.

#include <Eigen/Core>

#include <cstdint>
#include <iosfwd>
#include <limits>
#include <span>
#include <string>
#include <vector>

namespace trackbed::granular {

/// Read-only view of the spheres' current state, as a boundary's narrow phase needs it.
struct SphereView {
  std::span<const Eigen::Vector3d> position;  ///< sphere centres [m]
  std::span<const Eigen::Vector3d> velocity;  ///< sphere centre velocities [m/s]
  std::span<const double> radius;             ///< sphere radii [m], > 0
  /// Neighbour-list epoch: a fresh value (never reused within the process) each time
  /// the engine rebuilds its lists or loads a state; 0 = unknown. While the epoch is
  /// unchanged no sphere is farther than `skin` / 2 from where it was when the epoch
  /// began, so a boundary that did not move may keep the spheres it found within
  /// range + skin at that time as its only candidates.
  std::int64_t epoch = 0;
  double skin = 0.0;  ///< neighbour skin of the epoch [m]
};

/// One sphere–boundary contact as found by a boundary's narrow phase.
struct BoundaryContact {
  std::int32_t sphere = -1;  ///< index of the sphere in the engine (into SphereView)
  /// Boundary-local id of the touched feature (plane, box face, triangle, FE face).
  /// Together with `sphere` and the boundary it keys the tangential contact history.
  std::int64_t feature = 0;
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< contact point on the boundary surface [m]
  Eigen::Vector3d normal =
      Eigen::Vector3d::UnitZ();  ///< unit surface normal at `point`, towards the sphere centre [-]
  /// Signed gap between sphere surface and boundary [m]: negative means overlap,
  /// so the overlap of eq. (1) is x_n = -gap.
  double gap = 0.0;
  Eigen::Vector3d velocity =
      Eigen::Vector3d::Zero();  ///< velocity of the boundary surface at `point` [m/s]
};

/// Anything spheres can touch. Implementations own their geometry, motion and
/// broad phase; the engine owns the contact law and the tangential history.
class Boundary {
 public:
  virtual ~Boundary();

  /// Human-readable name for logs and results.
  [[nodiscard]] virtual std::string name() const = 0;

  /// Index of the boundary's material in the engine's material table; the
  /// sphere–boundary pair uses the same mixing rule as a sphere–sphere pair
  /// with the boundary as a sphere of infinite radius.
  [[nodiscard]] virtual int material() const = 0;

  /// Called once per DEM step before contact detection. `time` [s] is the time
  /// at which this step's contacts are evaluated (the end of the step, t_n + dt)
  /// and `dt` [s] the step: move there (prescribed motion, interpolated FE
  /// motion, drift of a free body) and update the broad phase.
  virtual void begin_step(double time, double dt) = 0;

  /// Narrow phase for all spheres: append to `out` every contact whose gap is
  /// below `range` [m] (range >= 0; range > 0 lets the engine keep a skin).
  virtual void find_contacts(const SphereView& spheres, double range,
                             std::vector<BoundaryContact>& out) = 0;

  /// Receives the forces exerted by the spheres on the boundary [N], one per
  /// contact of the last find_contacts (same order), applied at `point`.
  virtual void apply_contact_forces(std::span<const BoundaryContact> contacts,
                                    std::span<const Eigen::Vector3d> force) = 0;

  /// Called once per DEM step after the forces of the step were applied, with
  /// the same `time` as begin_step; a boundary free under force (the sleeper)
  /// completes its own velocity update (kick) here.
  virtual void end_step(double time, double dt) = 0;

  /// Total force [N] received from the spheres in the last step.
  [[nodiscard]] virtual Eigen::Vector3d force() const = 0;
  /// Total moment [N m] received in the last step, about the global origin.
  [[nodiscard]] virtual Eigen::Vector3d moment() const = 0;

  /// Writes the boundary's own dynamic state (pose, velocity of a free body) for
  /// Engine::save; the default writes nothing (a stateless or time-driven boundary).
  virtual void save_state(std::ostream& out) const;
  /// Reads what save_state wrote; the default reads nothing.
  virtual void load_state(std::istream& in);
};

}  // namespace trackbed::granular
