#pragma once
/// \file
/// Structured hex20 mesh generators: a box, and the reference track
/// substructure of DESIGN.md §6 (a trapezoidal embankment on a rectangular
/// foundation, conforming at their interface).
///
/// Both generators number the nodes lexicographically (x fastest, then y, then
/// z) over a lattice of "doubled" indices in which corner nodes sit at even
/// positions and mid-edge nodes at positions with exactly one odd index; the
/// mid-edge nodes lie at the midpoints of straight edges, so the geometry of
/// every element is exactly its trilinear (8-corner) map.

#include "trackbed/continuum/mesh.hpp"

#include <Eigen/Core>

#include <string>

namespace trackbed::continuum {

/// A rectangular box [origin, origin + lengths] meshed with nx x ny x nz hex20.
struct BoxMeshSpec {
  Eigen::Vector3d lengths{1.0, 1.0, 1.0};           ///< edge lengths in x, y, z [m], > 0
  int nx = 1;                                       ///< elements along x, >= 1
  int ny = 1;                                       ///< elements along y, >= 1
  int nz = 1;                                       ///< elements along z, >= 1
  Eigen::Vector3d origin{Eigen::Vector3d::Zero()};  ///< the corner with the smallest x, y, z [m]
  std::string block_name = "box";                   ///< name of the single element block
};

/// Meshes a box with nx*ny*nz hex20 elements in one block.
/// Node sets and face sets, one per face of the box: "x_min", "x_max",
/// "y_min", "y_max", "z_min", "z_max" (the face sets use local faces 5, 3, 2,
/// 4, 0, 1 respectively, so "z_max" uses local face 1, zeta = +1).
/// Node count: (nx+1)(ny+1)(nz+1) corners plus nx(ny+1)(nz+1) + (nx+1)ny(nz+1)
/// + (nx+1)(ny+1)nz mid-edge nodes (32 x 4 x 10 gives 1,280 elements and
/// 6,677 nodes). Throws std::invalid_argument on non-positive lengths or counts.
[[nodiscard]] Mesh make_box_mesh(const BoxMeshSpec& spec);

/// The reference substructure of DESIGN.md §6 in the x–z plane, extruded over
/// the slice width in y. Origin at the lower-left corner of the foundation.
///
/// Mapping (why two blocks and not one 32 x 4 x 10 block: a single structured
/// block cannot conform at the interface, because the foundation top is wider
/// than the embankment bottom). The foundation is nx_side + nx_embankment +
/// nx_side columns: nx_side uniform columns on each side of the embankment
/// footprint, nx_embankment uniform columns under it. The embankment reuses
/// those nx_embankment columns: its layer at height fraction s in [0, 1]
/// spans x in [x0 + s (b - t)/2, x0 + b - s (b - t)/2] (x0 = (L - b)/2 its
/// left toe, b its bottom and t its top width), i.e. the column lines run
/// straight from the bottom to the top and the x-coordinates shrink linearly
/// with height, centred on the foundation. Foundation and embankment share the
/// interface nodes (conforming). Layers are uniform in z inside each block.
///
/// The default resolution, 30 x 4 x 8 foundation + 20 x 4 x 4 embankment
/// elements, gives exactly the reference model's 1,280 elements and 6,677
/// nodes (dx = 0.15 m beside and 0.125 m under the embankment, dy = 0.0575 m,
/// dz = 0.0875 m in the foundation and 0.075 m in the embankment).
struct TrackSubstructureSpec {
  double foundation_length = 4.0;  ///< x extent of the foundation [m]
  double foundation_height = 0.7;  ///< z extent of the foundation [m]
  double embankment_bottom = 2.5;  ///< bottom width of the embankment trapezoid [m]
  double embankment_top = 2.0;     ///< top width of the embankment trapezoid [m]
  double embankment_height = 0.3;  ///< height of the embankment [m]
  double slice_width = 0.23;       ///< y extent of the slice [m]
  int nx_side = 5;                 ///< foundation columns on each side of the embankment
  int nx_embankment = 20;          ///< columns under and in the embankment
  int ny = 4;                      ///< elements across the slice (y)
  int nz_foundation = 8;           ///< element layers in the foundation
  int nz_embankment = 4;           ///< element layers in the embankment
  /// Only the half x <= foundation_length / 2: a half-track cross-section
  /// whose centre line is the face x_max (a symmetry plane: a roller in x
  /// there is exact for loads symmetric about it). The half has nx_side +
  /// nx_embankment / 2 columns, so nx_embankment must be even; its nodes are
  /// those of the whole mesh with x <= L/2, at the same coordinates.
  bool half = false;
};

/// Builds the reference substructure mesh (see TrackSubstructureSpec).
/// Blocks: 0 "foundation", 1 "embankment".
/// Node sets: "x_min", "x_max" (foundation faces x = 0 and x = L, or the centre
/// line x = L/2 of both blocks with `half`: rollers in x),
/// "y_min", "y_max" (y = 0 and y = slice width, both blocks: rollers in y),
/// "bottom" (z = 0: fixed in z), "interface" (foundation–embankment shared
/// nodes), "embankment_top" (nodes of the top face).
/// Face sets: "embankment_top" (local face 1, zeta = +1, of the top embankment
/// layer; the DEM–FEM interface of DESIGN.md §5), "embankment_slopes" (the
/// two sloping x-faces of the embankment; one with `half`), "foundation_top" (the foundation's
/// top beside the embankment), "ballast_support" (the three together: every
/// FE surface a stone can reach from above), "x_min", "x_max", "y_min",
/// "y_max", "bottom".
/// Throws std::invalid_argument naming the offending field on bad geometry
/// (non-positive sizes, top wider than bottom, bottom wider than the
/// foundation), non-positive counts, or an odd nx_embankment with `half`.
[[nodiscard]] Mesh make_track_substructure_mesh(const TrackSubstructureSpec& spec = {});

}  // namespace trackbed::continuum
