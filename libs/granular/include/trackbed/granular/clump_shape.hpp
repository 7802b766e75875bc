#pragma once
/// \file
/// A ballast stone as a clump of overlapping spheres grown inside a random
/// convex polyhedron (DESIGN.md §3.1), stored in its principal frame, with
/// its quality metrics (issue 5 item 4).

#include <Eigen/Core>

#include <vector>

#include "trackbed/granular/mass_properties.hpp"
#include "trackbed/granular/polyhedron.hpp"
#include "trackbed/granular/sphere_growth.hpp"

namespace trackbed::granular {

/// Quality of one generated clump.
struct ClumpQuality {
  double volume_ratio = 0.0;    ///< clump (sphere union) volume / polyhedron volume [-]
  double max_protrusion = 0.0;  ///< largest protrusion of a sphere beyond the polyhedron [m]
  /// max_protrusion / c (smallest polyhedron size) [-]; ~0 by construction.
  double relative_protrusion = 0.0;
  int spheres = 0;  ///< spheres in the clump [-]
  /// Extents of the sphere union along its principal axes, descending [m]
  /// (compare with `dims`).
  Eigen::Vector3d principal_extent = Eigen::Vector3d::Zero();
  Eigen::Vector3d dims = Eigen::Vector3d::Zero();  ///< polyhedron sizes a >= b >= c [m]
  int dropped_spheres = 0;                         ///< removed by the minimum-radius rule [-]
  /// Volume lost by dropping them, relative to the volume before dropping [-].
  double dropped_volume_fraction = 0.0;
  /// Largest relative change of a principal moment caused by dropping [-].
  double dropped_inertia_change = 0.0;
  bool converged = false;  ///< growth met its convergence criterion
  int cycles = 0;          ///< growth cycles [-]
};

/// A clump template: sphere union in its principal frame (COM at the origin,
/// inertia diagonal, ascending principal moments along x, y, z).
struct ClumpShape {
  std::vector<Eigen::Vector3d> centre;  ///< sphere centres in the principal frame [m]
  std::vector<double> radius;           ///< sphere radii [m]
  double volume = 0.0;                  ///< union volume [m^3]
  double volume_error = 0.0;            ///< error estimate of `volume` [m^3]
  /// Principal moments per unit density, ascending [m^5] (times density gives kg m^2).
  Eigen::Vector3d inertia_per_density = Eigen::Vector3d::Zero();
  double sieve_size = 0.0;      ///< sieve size the stone was drawn with [m] (0 if not drawn)
  ConvexPolyhedron polyhedron;  ///< the outline, moved into the principal frame
  ClumpQuality quality;         ///< generation quality metrics

  /// Mass [kg] for `density` [kg/m^3].
  [[nodiscard]] double mass(double density) const { return density * volume; }
  /// Radius of the smallest sphere centred at the COM enclosing the clump [m].
  [[nodiscard]] double bounding_radius() const;
  /// Volume-equivalent sphere diameter (6 V / pi)^(1/3) [m].
  [[nodiscard]] double equivalent_diameter() const;
};

/// Everything that controls the generation of one clump.
struct ClumpGenerationParams {
  PolyhedronShapeParams polyhedron;              ///< random polyhedron controls
  SphereGrowthParams growth;                     ///< lattice, growth and dropping controls
  int mass_resolution = kDefaultMassResolution;  ///< finite-segment resolution [-]
};

/// Builds a clump from given spheres [m] and its outline: computes mass
/// properties and quality, moves everything into the principal frame.
/// The dropped spheres of `grown` give the dropping report (volume and inertia change).
ClumpShape make_clump_shape(const ConvexPolyhedron& poly, const Eigen::Vector3d& dims,
                            const GrownSpheres& grown, int mass_resolution);

/// A random stone of principal sizes dims = (a, b, c) [m]: random polyhedron,
/// sphere growth, mass properties, principal frame. Deterministic in `rng`.
ClumpShape generate_clump(const Eigen::Vector3d& dims, const ClumpGenerationParams& params,
                          ShapeRandom& rng);

}  // namespace trackbed::granular
