#pragma once
/// \file
/// A state-dependent load on a free rigid body (walls.hpp, RigidWall): a linear
/// spring and a viscous dashpot in parallel, acting at a point of the body along
/// a fixed world direction, their other end (the anchor) moved by the caller
/// between steps. It is what a rail pad is to a DEM sleeper whose rail the
/// caller integrates (coupling/rail_on_sleepers.hpp), and what a Winkler
/// support under a sleeper is when its anchor stays put.
///
/// The body evaluates the load at the end of each step, from the pose after the
/// drift (so that its own stiffness enters the velocity-Verlet step as a force of
/// the new positions: stable for sqrt(k / m) dt < 2) and, for the dashpot, the
/// end-of-step velocity extrapolated from the half step, 2 v_{n+1/2} - v_n (the
/// half-step velocity alone would make the dashpot first order in dt; explicit,
/// the extrapolation is stable for c dt / m < 1), and kicks with it at the end of
/// that step and the start of the next.

#include <Eigen/Core>

namespace trackbed::granular {

/// A linear spring–dashpot between a body point and a moving anchor.
/// With x_r and v_r the point's world position [m] and velocity [m/s], the
/// force on the body [N] is
///   F = d (-k (d . x_r - a) - c (d . v_r - da/dt)),
/// so the spring is unstretched where the point lies at height a along d.
/// Invariant (validate()): direction of unit length, stiffness >= 0, damping >= 0,
/// anchor and anchor_velocity finite.
struct SpringDashpotLoad {
  Eigen::Vector3d point_body = Eigen::Vector3d::Zero();  ///< r [m] in the body frame
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  ///< d [-], unit, world frame
  double stiffness = 0.0;                                ///< k [N/m]
  double damping = 0.0;                                  ///< c [N s/m]
  double anchor = 0.0;                                   ///< a [m], along d
  double anchor_velocity = 0.0;                          ///< da/dt [m/s]

  /// The force along d [N] with the point at d . x_r = `position` [m], moving
  /// at d . v_r = `velocity` [m/s].
  [[nodiscard]] double force(double position, double velocity) const {
    return -stiffness * (position - anchor) - damping * (velocity - anchor_velocity);
  }
  /// Throws std::invalid_argument naming the field, its value and the range.
  void validate() const;
};

}  // namespace trackbed::granular
