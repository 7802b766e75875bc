#pragma once
/// \file
/// Mass properties of a union of overlapping spheres (overlaps counted once)
/// by finite-segment integration (DESIGN.md §3.1 step 4).
///
/// Method: the bounding box is cut into n x n square columns parallel to z
/// (n = `resolution` along the larger of the x, y extents). Along each column
/// centre line the union of the spheres' chords is a set of exact segments,
/// so the z-integrals of 1, z and z^2 are exact; x and y use the midpoint rule
/// of the column (with the column's own h^2/12 second moment). The only
/// discretisation is the column size h, error O(h^1.5) at the sphere rims.

#include <Eigen/Core>

#include <span>

namespace trackbed::granular {

/// Volume, mass, centre of mass and inertia of a rigid body.
struct MassProperties {
  double volume = 0.0;                                       ///< [m^3]
  double mass = 0.0;                                         ///< density * volume [kg]
  Eigen::Vector3d centre_of_mass = Eigen::Vector3d::Zero();  ///< [m]
  Eigen::Matrix3d inertia =
      Eigen::Matrix3d::Zero();  ///< inertia tensor about the COM, global axes [kg m^2]
  /// Principal moments, ascending [kg m^2].
  Eigen::Vector3d principal_moments = Eigen::Vector3d::Zero();
  /// Columns are the principal axes (right-handed rotation R, inertia = R diag(moments) R^T);
  /// sign convention: the largest-magnitude component of columns 0 and 1 is positive.
  Eigen::Matrix3d principal_axes = Eigen::Matrix3d::Identity();
  /// Error estimate of `volume` [m^3]: |V(n) - V(n/2)|, the change from halving
  /// the resolution. An estimate, not a strict bound: on two overlapping spheres
  /// it is 1-6x the true error, on a single sphere 0.45x (true 1.6e-4 relative).
  double volume_error = 0.0;
  /// Relative error estimate of the principal moments [-], same construction
  /// (max over the three moments of |I(n) - I(n/2)| / I(n)).
  double inertia_relative_error = 0.0;
  int resolution = 0;  ///< columns along the larger horizontal extent [-]
};

/// Default columns per larger horizontal extent; meets 0.5 % on two
/// overlapping spheres by a wide margin (see tests/granular/mass_properties_test.cpp).
inline constexpr int kDefaultMassResolution = 128;

/// Mass properties of the union of spheres (centres [m], radii [m] > 0) with
/// uniform `density` [kg/m^3] > 0, by finite-segment integration with
/// `resolution` >= 8 columns (see file comment), plus an error estimate from a
/// second pass at resolution / 2. OpenMP over column rows; the result is the
/// same for every thread count (per-row partial sums added in order).
/// Throws std::invalid_argument on empty input, size mismatch, bad radius,
/// density or resolution.
MassProperties sphere_union_mass_properties(std::span<const Eigen::Vector3d> centres,
                                            std::span<const double> radii, double density,
                                            int resolution = kDefaultMassResolution);

/// Principal moments (ascending) and right-handed principal axes of a
/// symmetric inertia tensor, with the sign convention of MassProperties.
void principal_frame(const Eigen::Matrix3d& inertia, Eigen::Vector3d& moments,
                     Eigen::Matrix3d& axes);

}  // namespace trackbed::granular
