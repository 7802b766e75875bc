#pragma once
/// \file
/// The DEM boundary interface: what a sphere can touch, and where its reaction
/// goes (DESIGN.md §3.2, §3.4, §5). Planes, rigid boxes and triangle meshes
/// implement it in trackbed::granular; the FE face set of the embankment
/// implements it in trackbed::coupling.
///
/// Calls are coarse-grained: one virtual call per boundary per step (or per
/// boundary and thread part), each handling many spheres, so that nothing
/// virtual sits in the per-contact loop.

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
  /// The largest of `radius` [m], as the engine keeps it; 0 = not given (a
  /// boundary that needs it takes it from `radius`). A boundary may trust it.
  double max_radius = 0.0;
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

  /// Cost of one of this boundary's contacts (narrow phase, contact law,
  /// reaction) relative to one touching sphere–sphere pair [-], >= 0: the
  /// engine weighs the spheres of the last pass's boundary contacts with it
  /// when it splits the force pass into thread parts. Default 1 (a plane).
  [[nodiscard]] virtual double contact_cost() const { return 1.0; }

  /// Whether the boundary also works by sphere ranges, from several threads at
  /// once: prepare_contacts (serial), then per part find_contacts_in and
  /// apply_contact_forces_in (concurrent), then finish_contact_forces (serial).
  /// The engine then runs the narrow phase and the reactions inside its parallel
  /// force pass, each thread for the spheres whose forces it owns: no serial
  /// narrow phase, no second parallel region, and each thread's contacts stay in
  /// its cache. The contacts of all ranges together must be those find_contacts
  /// returns. Default: false (find_contacts and apply_contact_forces, serial).
  [[nodiscard]] virtual bool finds_contacts_by_range() const { return false; }

  /// Serial set-up of this step's find_contacts_in calls, after begin_step:
  /// refresh what all ranges share (per-epoch candidate lists, a broad phase).
  /// `parts` >= 1 calls follow, numbered 0 .. parts-1, for ascending disjoint
  /// sphere ranges that cover all spheres. Default: nothing.
  virtual void prepare_contacts(const SphereView& spheres, double range, int parts);

  /// The narrow phase of find_contacts for spheres [first, last) only, as part
  /// `part` of the last prepare_contacts: append their contacts to `out` in
  /// ascending (sphere, feature) order. Calls for different parts run
  /// concurrently and must write only state of their own part. Called only if
  /// finds_contacts_by_range(); the default throws std::logic_error.
  virtual void find_contacts_in(const SphereView& spheres, double range, int part,
                                std::int32_t first, std::int32_t last,
                                std::vector<BoundaryContact>& out);

  /// Receives the forces exerted by the spheres on the boundary [N], one per
  /// contact (same order), applied at `point`. The engine may split a step's
  /// contacts over several calls (one per thread part, in sphere order, each in
  /// the order find_contacts / find_contacts_in returned them, contacts without
  /// overlap left out): accumulate over the calls of a step.
  virtual void apply_contact_forces(std::span<const BoundaryContact> contacts,
                                    std::span<const Eigen::Vector3d> force) = 0;

  /// With finds_contacts_by_range(): part `part`'s share of apply_contact_forces,
  /// called for every part of the last prepare_contacts (also those without
  /// contacts), concurrently, with the contacts its find_contacts_in returned
  /// that overlap (same order); must write only state of its own part. The
  /// default throws std::logic_error.
  virtual void apply_contact_forces_in(int part, std::span<const BoundaryContact> contacts,
                                       std::span<const Eigen::Vector3d> force);

  /// With finds_contacts_by_range(): called once, serially, after the step's
  /// apply_contact_forces_in calls, to combine the parts (in part order, for a
  /// result that does not depend on thread timing). Default: nothing.
  virtual void finish_contact_forces();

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
  /// The engine's spheres were renumbered between two steps (a rank's engine
  /// rebuilt at a migration, granular_mpi::SlabEngine): sphere i is the one
  /// that was sphere `old_index[i]`, or new to this engine where -1. A boundary
  /// that keeps per-sphere state (a warm start) moves it along; the default
  /// keeps none.
  virtual void renumber_spheres(std::span<const std::int32_t> old_index);
};

}  // namespace trackbed::granular
