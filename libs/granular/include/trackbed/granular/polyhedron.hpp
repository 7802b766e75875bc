#pragma once
/// \file
/// Convex polyhedra: the outline of a ballast stone (DESIGN.md §3.1 step 1).
/// The hull is computed by Qhull (reentrant C API, libqhull_r).

#include <Eigen/Core>

#include <span>
#include <utility>
#include <vector>

#include "trackbed/granular/clump_shape_random.hpp"

namespace trackbed::granular {

/// One planar face: the half-space normal . x <= offset is the inside.
struct PolyhedronFace {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< outward unit normal [-]
  double offset = 0.0;                                ///< plane offset d in n . x = d [m]
  /// Indices into ConvexPolyhedron::vertices(), counter-clockwise seen from outside.
  std::vector<int> vertices;
};

/// A convex polyhedron as vertices plus faces (planes with ordered vertex loops).
class ConvexPolyhedron {
 public:
  ConvexPolyhedron() = default;

  /// Convex hull of `points` [m] (at least 4, not all coplanar) by Qhull.
  /// Throws std::invalid_argument for too few or degenerate points.
  static ConvexPolyhedron hull(std::span<const Eigen::Vector3d> points);

  /// Hull vertices [m].
  [[nodiscard]] const std::vector<Eigen::Vector3d>& vertices() const { return vertices_; }
  /// Faces with outward normals.
  [[nodiscard]] const std::vector<PolyhedronFace>& faces() const { return faces_; }

  /// Enclosed volume [m^3] (divergence theorem over the fan-triangulated faces).
  [[nodiscard]] double volume() const;
  /// Centroid of the enclosed solid [m].
  [[nodiscard]] Eigen::Vector3d centroid() const;
  /// Axis-aligned bounding box: min corner and max corner [m].
  [[nodiscard]] std::pair<Eigen::Vector3d, Eigen::Vector3d> bounding_box() const;

  /// max_j (n_j . x - d_j) [m]: negative inside (minus the distance to the
  /// nearest face plane), positive outside (a lower bound of the distance).
  [[nodiscard]] double plane_distance(const Eigen::Vector3d& x) const;

  /// Radius [m] of the largest sphere centred at `x` that fits inside
  /// (= -plane_distance(x); negative when x is outside).
  [[nodiscard]] double inscribed_radius(const Eigen::Vector3d& x) const {
    return -plane_distance(x);
  }

  /// How far a sphere (centre, radius) [m] pokes out beyond the polyhedron [m],
  /// measured along the face normals: max(0, max_j (n_j . c + r - d_j)). Zero
  /// exactly when the ball lies inside (a ball is inside a convex polyhedron
  /// iff it is inside every face's half-space).
  [[nodiscard]] double protrusion(const Eigen::Vector3d& centre, double radius) const;

  /// The polyhedron moved rigidly: x -> rotation * x + translation.
  [[nodiscard]] ConvexPolyhedron transformed(const Eigen::Matrix3d& rotation,
                                             const Eigen::Vector3d& translation) const;

 private:
  std::vector<Eigen::Vector3d> vertices_;
  std::vector<PolyhedronFace> faces_;
};

/// Controls of the random polyhedron: hull of points on or near an ellipsoid.
struct PolyhedronShapeParams {
  /// Number of random points whose hull gives the stone; in general position
  /// the hull has 2 * points - 4 triangular faces. Default 24 (44 faces, many
  /// in nearly coplanar pairs): the mean volume is 0.41 a b c (14 points gave
  /// 0.35 a b c, a pointed, nearly octahedral stone; an ellipsoid is 0.52),
  /// closer to blocky crushed rock, and 6 spheres fill it better (mean
  /// clump/polyhedron volume 0.64 against 0.60, docs/notes/clumps.md).
  int points = 24;
  /// Points lie at a radial fraction uniform in [1 - radial_noise, 1] of the
  /// ellipsoid surface [-]; 0 puts them on the ellipsoid. Must be in [0, 0.9].
  double radial_noise = 0.15;
};

/// A random convex polyhedron whose axis-aligned bounding box is exactly
/// a x b x c [m] along x, y, z, centred at the origin: hull of random points
/// near the ellipsoid of semi-axes a/2, b/2, c/2, then scaled per axis so that
/// the maximal lengths along the axes are a, b and c. Deterministic in `rng`.
/// Throws std::invalid_argument for non-positive sizes or bad params.
ConvexPolyhedron random_convex_polyhedron(double a, double b, double c,
                                          const PolyhedronShapeParams& params, ShapeRandom& rng);

}  // namespace trackbed::granular
