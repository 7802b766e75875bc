#pragma once
/// \file
/// Boundaries of trackbed::granular (DESIGN.md §3.4): infinite planes and rigid
/// bodies made of boxes and triangle meshes (STL), fixed, moving with a
/// prescribed motion, or free under force (the sleeper: a rigid box loaded on its
/// top, optionally constrained to vertical motion).

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <functional>
#include <string>
#include <vector>

#include "trackbed/granular/boundary.hpp"
#include "trackbed/granular/spring_dashpot_load.hpp"

namespace trackbed::granular {

/// The reaction a wall receives in a step: the sum of its contact forces and
/// their moment about the global origin, from serial calls (add) or from thread
/// parts (add_part, each summed on a cache line of its own, then finish: the
/// parts in part order).
class WallReaction {
 public:
  Eigen::Vector3d force = Eigen::Vector3d::Zero();   ///< sum of the contact forces [N]
  Eigen::Vector3d moment = Eigen::Vector3d::Zero();  ///< their moment about the origin [N m]
  /// Zero force and moment (a new step).
  void clear() {
    force.setZero();
    moment.setZero();
  }
  /// `parts` >= 1 part sums follow (Boundary::prepare_contacts).
  void set_parts(int parts);
  /// Adds the forces [N] at the contact points, in contact order.
  void add(std::span<const BoundaryContact> contacts, std::span<const Eigen::Vector3d> f);
  /// Sets part `part`'s sums; may run concurrently for distinct parts.
  void add_part(int part, std::span<const BoundaryContact> contacts,
                std::span<const Eigen::Vector3d> f);
  /// Adds the part sums in part order.
  void finish();

 private:
  struct alignas(64) Part {
    Eigen::Vector3d force = Eigen::Vector3d::Zero(), moment = Eigen::Vector3d::Zero();
  };
  std::vector<Part> parts_;
};

/// What PlaneWall and RigidWall share: the narrow phase by sphere range
/// (find_contacts is prepare_contacts plus find_contacts_in over all spheres) and
/// the reaction summed per thread part.
class Wall : public Boundary {
 public:
  void find_contacts(const SphereView& spheres, double range,
                     std::vector<BoundaryContact>& out) final;
  [[nodiscard]] bool finds_contacts_by_range() const final { return true; }
  void apply_contact_forces(std::span<const BoundaryContact> contacts,
                            std::span<const Eigen::Vector3d> force) final;
  void apply_contact_forces_in(int part, std::span<const BoundaryContact> contacts,
                               std::span<const Eigen::Vector3d> force) final;
  void finish_contact_forces() final;
  [[nodiscard]] Eigen::Vector3d force() const final { return reaction_.force; }
  [[nodiscard]] Eigen::Vector3d moment() const final { return reaction_.moment; }
  /// Replaces this step's reaction: `force` [N] and `moment` [N m] about the global
  /// origin, between the force pass and end_step (a free body kicks with it there and
  /// at the next begin_step). For a domain decomposition (granular_mpi), whose ranks
  /// each apply their own spheres' contacts and then set the sum over the ranks on
  /// every rank's copy of the wall. Not called by granular::Engine.
  void set_reaction(const Eigen::Vector3d& force, const Eigen::Vector3d& moment) {
    reaction_.force = force;
    reaction_.moment = moment;
  }

 protected:
  /// Serial, once per step (prepare_contacts): a wall that did not move (`still`,
  /// and a known neighbour epoch) keeps for the epoch the spheres i for which
  /// near(i) held at the epoch's start as its only candidates; a moving one tests
  /// every sphere.
  template <class Near>
  void refresh_candidates(const SphereView& spheres, bool still, Near&& near) {
    scan_all_ = !(still && spheres.epoch != 0);
    if (scan_all_) {
      epoch_ = 0;
      return;
    }
    if (spheres.epoch == epoch_) return;
    epoch_ = spheres.epoch;
    candidates_.clear();
    const auto n = static_cast<std::int32_t>(spheres.position.size());
    for (std::int32_t i = 0; i < n; ++i)
      if (near(i)) candidates_.push_back(i);
  }
  /// Calls f(i) for this step's candidates i in [first, last), ascending.
  template <class F>
  void for_each_candidate(std::int32_t first, std::int32_t last, F&& f) const {
    if (scan_all_) {
      for (std::int32_t i = first; i < last; ++i) f(i);
      return;
    }
    for (auto it = std::lower_bound(candidates_.begin(), candidates_.end(), first);
         it != candidates_.end() && *it < last; ++it)
      f(*it);
  }

  WallReaction reaction_;  ///< this step's reaction (cleared by begin_step)

 private:
  std::int64_t epoch_ = 0;                // epoch of the candidate list
  std::vector<std::int32_t> candidates_;  // the spheres near the wall at the epoch's start
  bool scan_all_ = true;                  // this step tests every sphere (a moving wall)
};

/// An infinite plane, optionally translating at a constant velocity.
class PlaneWall final : public Wall {
 public:
  /// Plane through `point` [m] with unit `normal` (towards the spheres' side) made of
  /// material `material`; throws std::invalid_argument for a zero normal.
  PlaneWall(std::string name, const Eigen::Vector3d& point, const Eigen::Vector3d& normal,
            int material);
  /// Translates the plane at `velocity` [m/s] from time 0 (position = point + velocity t).
  void set_velocity(const Eigen::Vector3d& velocity) { velocity_ = velocity; }
  /// Current point on the plane [m].
  [[nodiscard]] const Eigen::Vector3d& point() const { return point_; }
  /// Unit normal [-].
  [[nodiscard]] const Eigen::Vector3d& normal() const { return normal_; }

  [[nodiscard]] std::string name() const override { return name_; }
  [[nodiscard]] int material() const override { return material_; }
  void begin_step(double time, double dt) override;
  void prepare_contacts(const SphereView& spheres, double range, int parts) override;
  void find_contacts_in(const SphereView& spheres, double range, int part, std::int32_t first,
                        std::int32_t last, std::vector<BoundaryContact>& out) override;
  void end_step(double time, double dt) override;

 private:
  std::string name_;
  Eigen::Vector3d point0_, point_, normal_, velocity_ = Eigen::Vector3d::Zero();
  int material_;
};

/// A triangle surface: vertices and counter-clockwise triangles (outward normal by
/// the right-hand rule).
struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;               ///< vertex coordinates [m]
  std::vector<std::array<std::int32_t, 3>> triangles;  ///< vertex indices per triangle
  /// Appends an axis-aligned box [lower, upper] [m] as 12 outward-facing triangles.
  void add_box(const Eigen::Vector3d& lower, const Eigen::Vector3d& upper);
  /// Appends another mesh.
  void append(const TriangleMesh& other);
};

/// Reads an STL file, ASCII or binary (detected from the content), merging
/// coincident vertices; coordinates are multiplied by `scale` (e.g. 1e-3 for mm).
/// Throws std::runtime_error naming the file and what is wrong.
[[nodiscard]] TriangleMesh read_stl(const std::string& path, double scale = 1.0);

/// Pose and velocity of a rigid body at a time (reference point = body origin).
struct RigidPose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();               ///< body origin [m]
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  ///< body -> world
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();               ///< origin velocity [m/s]
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();       ///< world frame [rad/s]
};

/// A rigid body bounded by a triangle mesh (boxes are meshes too), given in its
/// body frame. The body is fixed, moves with a prescribed motion, or is free under
/// the contact forces, gravity and an applied load (velocity Verlet: drift in
/// begin_step, kick in end_step). Flat coplanar triangles form one facet, so a
/// sphere crossing triangle edges of a flat face keeps one contact and its history.
class RigidWall final : public Wall {
 public:
  /// How the body moves.
  enum class Motion { Fixed, Prescribed, Free };

  /// Body with surface `mesh` (body frame) at pose `pose`, made of `material`.
  /// Throws std::invalid_argument for an empty or degenerate mesh.
  RigidWall(std::string name, TriangleMesh mesh, int material, const RigidPose& pose = {});

  /// Prescribed motion: pose(t) for every time t [s].
  void set_prescribed_motion(std::function<RigidPose(double)> pose_of_time);
  /// Free motion with mass [kg] and principal moments [kg m^2] about the body origin
  /// (which must be the centre of mass, body axes principal); gravity [m/s^2].
  void set_free(double mass, const Eigen::Vector3d& principal_moments,
                const Eigen::Vector3d& gravity);
  /// Applied load for free motion: force(t) [N] acting at body point `point_body` [m].
  void set_load(std::function<Eigen::Vector3d(double)> force_of_time,
                const Eigen::Vector3d& point_body = Eigen::Vector3d::Zero());
  /// Adds a state-dependent load (spring_dashpot_load.hpp) for free motion, in
  /// addition to set_load's; returns its index (0, 1, ... in the order added).
  /// Evaluated at the end of each step from the drifted pose (file comment there);
  /// no allocation or indirect call per step. Throws std::invalid_argument as
  /// SpringDashpotLoad::validate() does, naming this body.
  int add_spring_dashpot(const SpringDashpotLoad& load);
  /// Moves load `index`'s anchor to `anchor` [m] along its direction, moving at
  /// `anchor_velocity` [m/s], from the next end of step on. Between steps only
  /// (the force already kicked with is kept for the next step's first half kick).
  void set_spring_dashpot_anchor(int index, double anchor, double anchor_velocity);
  /// Number of spring–dashpot loads.
  [[nodiscard]] int spring_dashpot_count() const { return static_cast<int>(springs_.size()); }
  /// Spring–dashpot load `index` (its anchor as last set).
  [[nodiscard]] const SpringDashpotLoad& spring_dashpot(int index) const {
    return springs_.at(static_cast<std::size_t>(index));
  }
  /// The force [N] along its direction that load `index` applied at the last end
  /// of step (0 before the first step).
  [[nodiscard]] double spring_dashpot_force(int index) const {
    return spring_force_.at(static_cast<std::size_t>(index));
  }
  /// Free motion constraints: translation multiplied componentwise by `mask`
  /// (e.g. (0,0,1): vertical only) and rotation locked if `lock_rotation`.
  void set_constraints(const Eigen::Vector3d& translation_mask, bool lock_rotation);

  /// Current pose.
  [[nodiscard]] const RigidPose& pose() const { return pose_; }
  /// Motion mode.
  [[nodiscard]] Motion motion() const { return motion_; }
  /// Number of facets (maximal sets of coplanar triangles).
  [[nodiscard]] std::size_t facet_count() const { return facet_normal_.size(); }

  [[nodiscard]] std::string name() const override { return name_; }
  [[nodiscard]] int material() const override { return material_; }
  void begin_step(double time, double dt) override;
  void prepare_contacts(const SphereView& spheres, double range, int parts) override;
  void find_contacts_in(const SphereView& spheres, double range, int part, std::int32_t first,
                        std::int32_t last, std::vector<BoundaryContact>& out) override;
  void end_step(double time, double dt) override;
  void save_state(std::ostream& out) const override;
  void load_state(std::istream& in) override;

 private:
  void update_world_geometry();
  // Evaluates the spring–dashpot loads at the current position and orientation,
  // with the body moving at `velocity` [m/s] and `angular_velocity` [rad/s] (the
  // dashpots'), into spring_force_, spring_resultant_ and spring_moment_.
  void evaluate_springs(const Eigen::Vector3d& velocity, const Eigen::Vector3d& angular_velocity);
  // Whether sphere i comes within radius + reach_extra [m] of the body's box.
  [[nodiscard]] bool near_box(const SphereView& spheres, std::int32_t i, double reach_extra) const;

  std::string name_;
  TriangleMesh mesh_;
  int material_;
  Motion motion_ = Motion::Fixed;
  RigidPose pose_;
  std::function<RigidPose(double)> prescribed_;
  double mass_ = 0.0;
  Eigen::Vector3d inertia_ = Eigen::Vector3d::Zero(), gravity_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d angular_momentum_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d mask_ = Eigen::Vector3d::Ones();
  bool lock_rotation_ = false;
  std::function<Eigen::Vector3d(double)> load_;
  Eigen::Vector3d load_point_ = Eigen::Vector3d::Zero();
  std::vector<SpringDashpotLoad> springs_;
  std::vector<double> spring_force_;  // along each load's direction [N], last evaluation
  Eigen::Vector3d spring_resultant_ = Eigen::Vector3d::Zero();  // their sum [N]
  Eigen::Vector3d spring_moment_ = Eigen::Vector3d::Zero();     // about the body origin [N m]
  bool springs_evaluated_ = false;                              // false until the first evaluation
  // The velocities at this step's start (begin_step, before its kick), for the
  // dashpots' extrapolation at its end.
  Eigen::Vector3d step_start_velocity_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d step_start_angular_velocity_ = Eigen::Vector3d::Zero();
  std::vector<std::int32_t> facet_of_triangle_;
  std::vector<Eigen::Vector3d> facet_normal_;  // body frame
  std::vector<Eigen::Vector3d> world_vertices_;
  std::vector<Eigen::Vector3d> world_normals_;  // per triangle
  Eigen::Vector3d box_lower_, box_upper_;       // world AABB of the mesh
};

}  // namespace trackbed::granular
