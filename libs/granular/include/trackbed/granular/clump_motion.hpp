#pragma once
/// \file
/// What a domain decomposition moves between engines (issue 22, docs/notes/mpi.md):
/// a clump's complete integrator state between two steps, and the tangential
/// histories of its touching contacts. Engine::set_clump_motion and
/// Engine::set_contact_histories take them back bit for bit, so that a clump copied
/// into another engine moves on exactly as in the one it came from.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>

#include "trackbed/granular/boundary.hpp"
#include "trackbed/granular/contact_model.hpp"

namespace trackbed::granular {

/// A clump's state between two steps, as velocity Verlet / NO_SQUISH (DESIGN.md
/// §3.5) carries it: the next step's first half kick reads the resultants of the
/// last one, so they belong to the state (unlike ClumpState, which is for output).
struct ClumpMotion {
  Eigen::Vector3d position;          ///< centre of mass [m]
  Eigen::Quaterniond orientation;    ///< principal frame -> world, as stored (unit to rounding)
  Eigen::Vector3d velocity;          ///< [m/s]
  Eigen::Vector3d angular_momentum;  ///< world frame, about the centre of mass [kg m^2/s]
  Eigen::Vector3d angular_velocity;  ///< world frame [rad/s]
  Eigen::Vector3d force;             ///< resultant of the last step, gravity and loads included [N]
  Eigen::Vector3d torque;            ///< its moment about the centre of mass [N m]
};

/// The history of one touching sphere-sphere contact of the last force pass.
/// Invariant: sphere_a < sphere_b (the neighbour list's orientation: the force is
/// the one on sphere_a, the shear spring is oriented from b to a).
struct PairContactHistory {
  std::int32_t sphere_a = -1;                       ///< engine sphere index, < sphere_b
  std::int32_t sphere_b = -1;                       ///< engine sphere index
  ContactHistory history;                           ///< shear spring and damping state
  Eigen::Vector3d force = Eigen::Vector3d::Zero();  ///< force on sphere_a of the last pass [N]
};

/// The history of one overlapping sphere-boundary contact of the last force pass.
struct BoundaryContactHistory {
  std::int32_t boundary = -1;  ///< engine boundary index
  /// The contact as the boundary found it; contact.sphere and contact.feature key the history.
  BoundaryContact contact;
  ContactHistory history;                                       ///< shear spring and damping state
  Eigen::Vector3d force_on_boundary = Eigen::Vector3d::Zero();  ///< of the last pass [N]
};

}  // namespace trackbed::granular
