#pragma once
/// \file
/// Second-order, time-reversible rotation of an asymmetric rigid body
/// (DESIGN.md §3.2: Newton-Euler with quaternions). The free-rotor flow over a
/// step is split symmetrically into exact rotations about the body's principal
/// axes, 3(h/2) 2(h/2) 1(h) 2(h/2) 3(h/2) (the NO_SQUISH splitting of Miller et
/// al. 2002): |L| is conserved to rounding and the kinetic energy error stays
/// bounded at O(h^2) without drift. Torques enter as half kicks on the world
/// angular momentum around this free flight (velocity-Verlet style).

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>

namespace trackbed::granular {

/// Advances orientation `q` (body -> world) by a free-rotor step h [s] at constant
/// world angular momentum `l_world` [kg m^2/s] of a body with principal moments
/// `inertia` [kg m^2]. Returns the new world angular velocity [rad/s].
inline Eigen::Vector3d free_rotor_step(Eigen::Quaterniond& q, const Eigen::Vector3d& l_world,
                                       const Eigen::Vector3d& inertia, double h) {
  // Angular momentum in the body frame.
  Eigen::Vector3d pi = q.conjugate() * l_world;
  auto rotate = [&](int axis, double dt) {
    // Exact flow of H_k = pi_k^2 / (2 I_k): the body turns about its axis k by
    // theta = pi_k dt / I_k; in the body frame pi turns by -theta.
    const double theta = pi[axis] * dt / inertia[axis];
    const double c = std::cos(0.5 * theta), s = std::sin(0.5 * theta);
    Eigen::Quaterniond dq(c, 0.0, 0.0, 0.0);
    dq.vec()[axis] = s;
    q = q * dq;
    const int a = (axis + 1) % 3, b = (axis + 2) % 3;
    // Double-angle identities: one sin/cos pair per sub-rotation instead of two (the
    // rotation of pi is the same exact rotation; only the rounding differs).
    const double ct = 1.0 - 2.0 * s * s, st = 2.0 * s * c;
    const double pa = pi[a], pb = pi[b];
    pi[a] = ct * pa + st * pb;
    pi[b] = -st * pa + ct * pb;
  };
  rotate(2, 0.5 * h);
  rotate(1, 0.5 * h);
  rotate(0, h);
  rotate(1, 0.5 * h);
  rotate(2, 0.5 * h);
  q.normalize();
  return q * pi.cwiseQuotient(inertia);
}

/// World angular velocity of a body with orientation q, world angular momentum
/// l_world and principal moments `inertia`: omega = R I^-1 R^T L [rad/s].
inline Eigen::Vector3d angular_velocity(const Eigen::Quaterniond& q, const Eigen::Vector3d& l_world,
                                        const Eigen::Vector3d& inertia) {
  return q * (q.conjugate() * l_world).cwiseQuotient(inertia);
}

}  // namespace trackbed::granular
