#pragma once
/// \file
/// The DEM engine (DESIGN.md §3): rigid clumps of spheres, Hertz-Mindlin or
/// linear contacts (contact_model.hpp), cell-grid neighbour lists
/// (neighbor_list.hpp), boundaries (boundary.hpp, walls.hpp), velocity-Verlet
/// translation and NO_SQUISH rotation (rigid_rotation.hpp), energy bookkeeping,
/// bit-exact save/restore. Hot state is kept in structure-of-arrays form.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <functional>
#include <iosfwd>
#include <memory>
#include <span>
#include <vector>

#include "trackbed/granular/boundary.hpp"
#include "trackbed/granular/clump_motion.hpp"
#include "trackbed/granular/clump_template.hpp"
#include "trackbed/granular/contact_model.hpp"
#include "trackbed/granular/material.hpp"
#include "trackbed/granular/neighbor_list.hpp"
#include "trackbed/granular/step_timings.hpp"

namespace trackbed::granular {

/// Engine-wide settings.
struct EngineSettings {
  Eigen::Vector3d gravity = Eigen::Vector3d(0.0, 0.0, -9.81);  ///< [m/s^2]
  ContactModel contact;             ///< contact law composition and constants
  double time_step_fraction = 0.2;  ///< alpha of eq. (8) [-]
  /// Time step [s]; 0 = alpha t_max from eqs. (7)-(8). A value above the estimate is
  /// accepted with a warning.
  double time_step = 0.0;
  /// Neighbour skin [m]; 0 = automatic, 0.1 x the mean sphere diameter.
  double skin = 0.0;
  /// Cundall local damping coefficient [-] in [0, 1): each DOF's force is reduced by
  /// alpha |F| sign(v). 0 (default) = none; use 0.1-0.7 for quasi-static settling only.
  double local_damping = 0.0;
  PeriodicBox periodic;      ///< periodic directions (none by default)
  bool track_energy = true;  ///< book elastic and dissipated energy every step
  /// OpenMP threads for the force and integration loops; 0 = omp_get_max_threads().
  int threads = 0;
};

/// Initial state of a clump added to the engine.
struct ClumpInit {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();               ///< centre of mass [m]
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  ///< principal -> world
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();               ///< [m/s]
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();       ///< world frame [rad/s]
};

/// State of one clump.
struct ClumpState {
  Eigen::Vector3d position;          ///< centre of mass [m]
  Eigen::Quaterniond orientation;    ///< principal frame -> world
  Eigen::Vector3d velocity;          ///< [m/s]
  Eigen::Vector3d angular_velocity;  ///< world frame [rad/s]
  Eigen::Vector3d angular_momentum;  ///< world frame, about the centre of mass [kg m^2/s]
  Eigen::Vector3d force;             ///< resultant force of the last step [N]
  Eigen::Vector3d torque;            ///< resultant moment about the centre of mass [N m]
  double mass;                       ///< [kg]
  int template_id;                   ///< template index
};

/// Energy bookkeeping [J]. Balance: kinetic + gravitational + elastic + dissipated
/// - external_work is constant in time (up to the integration error).
struct Energies {
  double kinetic_translational = 0.0;  ///< sum m v^2 / 2
  double kinetic_rotational = 0.0;     ///< sum omega . L / 2
  double gravitational = 0.0;          ///< -sum m g . x
  double elastic = 0.0;                ///< stored in contact springs (normal + tangential)
  double dissipated = 0.0;     ///< accumulated: normal damping, friction slip, local damping
  double external_work = 0.0;  ///< accumulated work of external loads and moving boundaries
  /// kinetic + gravitational + elastic + dissipated - external_work.
  [[nodiscard]] double balance() const {
    return kinetic_translational + kinetic_rotational + gravitational + elastic + dissipated -
           external_work;
  }
};

/// One active contact, for force chains and diagnostics.
struct ContactRecord {
  std::int32_t sphere_a = -1;  ///< first sphere
  std::int32_t sphere_b = -1;  ///< second sphere, or -1 for a boundary contact
  std::int32_t boundary = -1;  ///< boundary index for a boundary contact, else -1
  Eigen::Vector3d point;       ///< contact point [m]
  Eigen::Vector3d normal;      ///< unit normal, from b (or the boundary) to a
  Eigen::Vector3d force;       ///< force on a [N]
  double overlap = 0.0;        ///< [m]
};

/// The DEM engine. Usage: add materials, templates, clumps and boundaries, then
/// step(). Not copyable (boundaries are shared); movable.
class Engine {
 public:
  /// Engine with the given settings (validated: throws std::invalid_argument).
  explicit Engine(EngineSettings settings = {});
  ~Engine();
  Engine(Engine&&) noexcept;
  Engine& operator=(Engine&&) noexcept;
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  /// Adds a material (validated); returns its index.
  int add_material(const Material& material);
  /// Replaces material `id` by `material` (validated) from the next step on: every
  /// pair's contact coefficients are mixed anew, the contact histories are kept.
  /// The density and rigidity must stay (the clumps' masses are not recomputed);
  /// throws std::invalid_argument naming the field otherwise. The packers use it
  /// to stiffen a soft pour gradually (DESIGN.md §6.5) instead of at a jump.
  void replace_material(int id, const Material& material);
  /// Adds a clump template (validated; its materials must exist); returns its index.
  int add_template(const ClumpTemplate& clump_template);
  /// Adds a clump of template `template_id`; returns its index.
  ///
  /// Clump indices are also the memory order, and the force pass is split between the
  /// threads by contiguous index ranges: clumps added in a spatial order (see
  /// spatial_order(), along the pack's longest axis) scale better with threads than
  /// clumps added layer by layer (the cut between the threads is then a whole layer).
  int add_clump(int template_id, const ClumpInit& init);
  /// Adds a boundary (its material must exist); returns its index.
  int add_boundary(std::shared_ptr<Boundary> boundary);

  /// Holds a clump fixed (zero velocity, ignores forces) or frees it again.
  void set_fixed(int clump, bool fixed);
  /// Per-DOF constraint: translation velocity multiplied componentwise by
  /// `translation_mask` (1 free, 0 fixed; world axes); rotation locked if `lock_rotation`.
  void set_constraints(int clump, const Eigen::Vector3d& translation_mask, bool lock_rotation);
  /// Constant external force [N] and moment [N m] (about the centre of mass) on a clump.
  void set_external_load(int clump, const Eigen::Vector3d& force, const Eigen::Vector3d& moment);
  /// Sets a clump's velocity [m/s] and world angular velocity [rad/s].
  void set_velocity(int clump, const Eigen::Vector3d& velocity,
                    const Eigen::Vector3d& angular_velocity);

  /// Time step estimate alpha t_max of eqs. (7)-(8) over all spheres and materials [s].
  [[nodiscard]] double estimate_time_step() const;
  /// Sets the time step [s] (> 0); warns (spdlog) if it exceeds the estimate.
  void set_time_step(double dt);
  /// Sets Cundall's local damping coefficient [-] in [0, 1) from the next step
  /// on (e.g. on while a bed equilibrates, off before it is loaded); throws
  /// std::invalid_argument outside that range.
  void set_local_damping(double alpha);
  /// The time step in use [s] (resolved from the settings on the first step).
  [[nodiscard]] double time_step() const;
  /// Advances n steps.
  void step(std::int64_t n = 1);
  /// Advances n steps and calls `after_each_step` once per step, when the step's
  /// forces and its boundaries' end_step hooks are done: time() is the step's end
  /// time and every boundary's force() is that step's (a free wall's pose too:
  /// its end_step ran, its next begin_step has not). Consecutive steps share
  /// one clump pass (the finish of one and the start of the next), so the clumps
  /// and spheres may already be half a step further (their first half kick and
  /// drift): read their state after step() returns. The same numbers, bit for
  /// bit, as n calls of step(1) with the hook after each.
  void step(std::int64_t n, const std::function<void()>& after_each_step);

  /// Simulated time [s].
  [[nodiscard]] double time() const { return time_; }
  /// Steps taken.
  [[nodiscard]] std::int64_t step_count() const { return step_; }
  /// Settings (as resolved).
  [[nodiscard]] const EngineSettings& settings() const { return settings_; }

  /// Number of spheres / clumps / boundaries / materials / templates.
  [[nodiscard]] std::size_t sphere_count() const { return sphere_radius_.size(); }
  [[nodiscard]] std::size_t clump_count() const { return clump_mass_.size(); }
  [[nodiscard]] std::size_t boundary_count() const { return boundaries_.size(); }
  [[nodiscard]] std::size_t material_count() const { return materials_.size(); }
  [[nodiscard]] std::size_t template_count() const { return templates_.size(); }

  /// Sphere centres [m] (current).
  [[nodiscard]] std::span<const Eigen::Vector3d> sphere_positions() const { return sphere_x_; }
  /// Sphere centre velocities [m/s] (at the last half step of the last step's end).
  [[nodiscard]] std::span<const Eigen::Vector3d> sphere_velocities() const { return sphere_v_; }
  /// Sphere radii [m].
  [[nodiscard]] std::span<const double> sphere_radii() const { return sphere_radius_; }
  /// Clump index of each sphere.
  [[nodiscard]] std::span<const std::int32_t> sphere_clumps() const { return sphere_clump_; }
  /// Material index of each sphere.
  [[nodiscard]] std::span<const std::int32_t> sphere_materials() const { return sphere_material_; }
  /// State of clump c.
  [[nodiscard]] ClumpState clump_state(int clump) const;
  /// Clump centres of mass [m].
  [[nodiscard]] std::span<const Eigen::Vector3d> clump_positions() const { return clump_x_; }
  /// Clump velocities [m/s].
  [[nodiscard]] std::span<const Eigen::Vector3d> clump_velocities() const { return clump_v_; }
  /// A template.
  [[nodiscard]] const ClumpTemplate& clump_template(int id) const { return templates_.at(id); }
  /// A material.
  [[nodiscard]] const Material& material(int id) const { return materials_.at(id); }
  /// A boundary.
  [[nodiscard]] Boundary& boundary(int id) const { return *boundaries_.at(id); }

  /// Energies now (kinetic, gravitational, elastic from the last force pass; accumulated
  /// dissipation and external work).
  [[nodiscard]] Energies energies() const;
  /// Active contacts of the last force pass (sphere-sphere and sphere-boundary).
  [[nodiscard]] std::vector<ContactRecord> contacts() const;
  /// Mean number of contacts per clump of the last force pass (each contact counts
  /// for both partners; boundary contacts count once).
  [[nodiscard]] double coordination_number() const;
  /// Neighbour-list statistics.
  [[nodiscard]] NeighborStats neighbor_stats() const;
  /// Wall time of the steps so far by phase (step_timings.hpp); not saved by save().
  [[nodiscard]] const StepTimings& step_timings() const;
  /// Zeroes the step timings (e.g. at the start of a loaded stage).
  void reset_step_timings();

  /// Evaluates all contact forces at the current state without moving anything (for
  /// kernel benchmarks and diagnostics). Like a step's force pass it advances the
  /// tangential springs by the current relative velocity times dt.
  void evaluate_contact_forces();
  /// Heap memory held by the engine's state and work arrays [bytes] (capacities).
  [[nodiscard]] std::size_t memory_bytes() const;

  /// A clump's integrator state between steps (clump_motion.hpp), for copying it
  /// into another engine (a domain decomposition's ghosts and migration, issue 22).
  [[nodiscard]] ClumpMotion clump_motion(int clump) const;
  /// Sets a clump's integrator state exactly (no renormalisation, nothing derived
  /// again) and places its spheres; the next step moves it on as the engine it came
  /// from would. Throws std::invalid_argument for a clump that does not exist.
  void set_clump_motion(int clump, const ClumpMotion& motion);
  /// Sets the simulated time [s] and the step count (a rebuilt decomposed engine
  /// continues the clock; moving boundaries read it).
  void set_clock(double time, std::int64_t step);
  /// Histories of the touching sphere-sphere contacts of the last force pass, in
  /// neighbour-list order.
  [[nodiscard]] std::vector<PairContactHistory> pair_histories() const;
  /// Histories of the overlapping sphere-boundary contacts of the last force pass,
  /// by boundary, then sphere and feature.
  [[nodiscard]] std::vector<BoundaryContactHistory> boundary_histories() const;
  /// Installs contact histories (as if the last force pass had found these contacts),
  /// building the neighbour lists first if they are due. `pairs` must name listed
  /// pairs (touching spheres always are) with sphere_a < sphere_b; `boundaries`
  /// need not be sorted. Throws std::invalid_argument naming the first bad record.
  void set_contact_histories(std::span<const PairContactHistory> pairs,
                             std::span<const BoundaryContactHistory> boundaries);

  /// Writes the complete dynamic state (clumps, contact histories, neighbour lists,
  /// boundary states, time, step, energy accumulators) in a binary format.
  void save(std::ostream& out) const;
  /// Restores a state written by save() into an engine set up identically (same
  /// materials, templates, clumps and boundaries, in the same order); throws
  /// std::runtime_error on a mismatch. The continuation is bit-identical for the
  /// same thread count.
  void load(std::istream& in);

 private:
  struct Impl;
  void prepare();
  void update_spheres();
  void compute_forces();
  void rebuild_neighbors();
  // Per-pair constants and the force-pass parts (`saved_parts` if it fits, e.g. of
  // a loaded state, else balanced by the cost model).
  void compute_pair_geometry(const std::vector<std::int64_t>* saved_parts = nullptr);

  EngineSettings settings_;
  std::vector<Material> materials_;
  std::vector<ClumpTemplate> templates_;
  std::vector<std::shared_ptr<Boundary>> boundaries_;
  std::vector<PairConstants> pair_;  // materials x materials
  double dt_ = 0.0;
  double time_ = 0.0;
  std::int64_t step_ = 0;
  bool prepared_ = false;

  // Clumps (SoA).
  std::vector<Eigen::Vector3d> clump_x_, clump_v_, clump_l_, clump_w_, clump_f_, clump_t_;
  std::vector<Eigen::Quaterniond> clump_q_;
  std::vector<Eigen::Vector3d> clump_inertia_, clump_fext_, clump_text_, clump_mask_;
  std::vector<double> clump_mass_;
  std::vector<std::int32_t> clump_template_, clump_first_sphere_, clump_sphere_count_;
  std::vector<std::uint8_t> clump_lock_rotation_;

  // Spheres (SoA).
  std::vector<Eigen::Vector3d> sphere_x_, sphere_v_, sphere_w_, sphere_local_, sphere_arm_;
  std::vector<Eigen::Vector3d> sphere_f_, sphere_t_;
  std::vector<double> sphere_radius_, sphere_mass_;  // sphere_mass_ = clump mass (for m*)
  std::vector<std::int32_t> sphere_clump_, sphere_material_;

  std::unique_ptr<Impl> impl_;
};

}  // namespace trackbed::granular
