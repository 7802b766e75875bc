#pragma once
/// \file
/// Mirror planes of a mesh: reflections x_axis -> 2 p - x_axis that map the mesh onto
/// itself (DESIGN.md §4: the factorisation Newmark reuses; docs/notes/fem.md, session
/// 7). A model whose geometry, blocks and constraints are mirror-symmetric has system
/// matrices that commute with the reflection, whatever the load;
/// SymmetryAdaptedFactorization uses that to split one linear solve into independent
/// smaller ones. The load and the solution need not be symmetric.

#include "trackbed/continuum/mesh.hpp"

#include <cstdint>
#include <vector>

namespace trackbed::continuum {

/// A reflection that maps a mesh onto itself.
struct MirrorPlane {
  int axis = 0;           ///< normal of the plane: 0 = x, 1 = y, 2 = z
  double position = 0.0;  ///< the plane is x_axis = position [m]
  /// node_image[i]: the node at node i's mirror position (an involution:
  /// node_image[node_image[i]] == i; nodes on the plane map to themselves).
  std::vector<std::int32_t> node_image;
};

/// The mirror planes of `mesh` among the three planes normal to x, y and z through
/// the centre of its bounding box (a mesh symmetric about a plane is symmetric about
/// its bounding box's mid-plane). A plane is returned if every node has a node at its
/// mirror position (within `tolerance` [m]; a negative value means 1e-9 times the
/// bounding-box diagonal) and every element's mirrored nodes are the nodes of an
/// element of the same block. Material and constraints are not looked at: whether a
/// system matrix commutes with the reflection is checked on the matrix itself
/// (SymmetryAdaptedFactorization::factorize). Sorted by axis; empty for a mesh
/// without nodes.
[[nodiscard]] std::vector<MirrorPlane> find_mirror_planes(const Mesh& mesh,
                                                          double tolerance = -1.0);

}  // namespace trackbed::continuum
