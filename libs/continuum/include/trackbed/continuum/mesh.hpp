#pragma once
/// \file
/// The FE mesh: nodes, hex20 elements, element blocks, node sets and face sets
/// (DESIGN.md §4).
///
/// Hex20 node order (0-based), the same as Abaqus/CalculiX C3D20 and as VTK's
/// quadratic hexahedron (cell type 25); Gmsh's 20-node hexahedron orders the
/// mid-edge nodes differently and is converted on import.
///   corners  0(-1,-1,-1) 1(+1,-1,-1) 2(+1,+1,-1) 3(-1,+1,-1)
///            4(-1,-1,+1) 5(+1,-1,+1) 6(+1,+1,+1) 7(-1,+1,+1)   in (xi, eta, zeta)
///   mid-edge 8(0-1) 9(1-2) 10(2-3) 11(3-0) 12(4-5) 13(5-6) 14(6-7) 15(7-4)
///            16(0-4) 17(1-5) 18(2-6) 19(3-7)

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace trackbed::continuum {

/// Connectivity of one hex20 element: 20 node indices in the order above.
using Hex20Nodes = std::array<std::int32_t, 20>;

/// Local faces of a hex20, numbered like Abaqus S1..S6 (0-based):
/// 0: zeta=-1, 1: zeta=+1, 2: eta=-1, 3: xi=+1, 4: eta=+1, 5: xi=-1.
/// Each row lists the face's 8 nodes in 8-node-quad order: the four corners
/// counter-clockwise seen from outside (so dX/ds x dX/dt is the outward
/// normal), then the mid-sides of edges 0-1, 1-2, 2-3, 3-0. On face 1 (the
/// top, zeta=+1) the quad coordinates (s, t) are exactly (xi, eta).
inline constexpr std::array<std::array<int, 8>, 6> kHex20FaceNodes{{
    {0, 3, 2, 1, 11, 10, 9, 8},
    {4, 5, 6, 7, 12, 13, 14, 15},
    {0, 1, 5, 4, 8, 17, 12, 16},
    {1, 2, 6, 5, 9, 18, 13, 17},
    {2, 3, 7, 6, 10, 19, 14, 18},
    {3, 0, 4, 7, 11, 16, 15, 19},
}};

/// A face of an element: element index and local face number (0..5, above).
struct FaceRef {
  std::int32_t element = -1;
  std::int8_t face = -1;
  friend bool operator==(const FaceRef&, const FaceRef&) = default;
};

/// A finite element mesh of hex20 elements.
/// Invariants: every connectivity entry indexes `nodes`; element_block has one
/// entry per element, indexing block_names; sets index nodes/elements.
struct Mesh {
  std::vector<Eigen::Vector3d> nodes;       ///< reference coordinates [m]
  std::vector<Hex20Nodes> elements;         ///< hex20 connectivity (order above)
  std::vector<std::int32_t> element_block;  ///< block (material region) of each element
  std::vector<std::string> block_names;     ///< name of each block, e.g. "embankment"
  std::map<std::string, std::vector<std::int32_t>> node_sets;  ///< named node sets
  std::map<std::string, std::vector<FaceRef>>
      face_sets;  ///< named face sets, e.g. "embankment_top"
  /// Named element sets besides the blocks (e.g. Abaqus *ELSET, Gmsh's extra
  /// physical groups); element indices.
  std::map<std::string, std::vector<std::int32_t>> element_sets;
  /// Id of each element in the file it was read from (the Abaqus/CalculiX
  /// element number, the Gmsh element tag); empty: index + 1, the numbering
  /// write_abaqus_inp gives. Messages name an element by element_id().
  std::vector<std::int64_t> element_ids;
  /// Id of each node in the file it was read from; empty: index + 1.
  /// Messages name a node by node_id().
  std::vector<std::int64_t> node_ids;
};

/// The id of element `e` (0-based index) that the user's file gives it
/// (Mesh::element_ids), else e + 1 (the 1-based order of an exported .inp).
[[nodiscard]] inline std::int64_t element_id(const Mesh& mesh, std::int64_t e) {
  return e >= 0 && static_cast<std::size_t>(e) < mesh.element_ids.size()
             ? mesh.element_ids[static_cast<std::size_t>(e)]
             : e + 1;
}

/// The id of node `n` (0-based index) that the user's file gives it
/// (Mesh::node_ids), else n + 1.
[[nodiscard]] inline std::int64_t node_id(const Mesh& mesh, std::int64_t n) {
  return n >= 0 && static_cast<std::size_t>(n) < mesh.node_ids.size()
             ? mesh.node_ids[static_cast<std::size_t>(n)]
             : n + 1;
}

/// What validate_mesh() accepts.
struct MeshValidationOptions {
  /// Two distinct nodes closer than this are duplicates (a non-conforming
  /// seam) [m]; a negative value means 1e-9 times the bounding-box diagonal.
  double coincident_node_tolerance = -1.0;
  /// Whether nodes that no element references are allowed.
  bool allow_unused_nodes = false;
};

/// Checks the invariants of a Mesh and throws std::invalid_argument with a
/// message naming the offending element or node by its id (element_id(),
/// node_id()), or the set, and the fix: element_ids / node_ids empty or one
/// per element / node;
/// element_block sized like elements and indexing block_names; connectivity
/// indices in range and distinct within each element; no two nodes within the
/// coincidence tolerance (duplicate nodes break conformity); every node used by
/// some element (unless allowed); node and face sets non-empty (an empty set
/// is an orphan), in range (face numbers 0..5) and free of repeated entries;
/// element sets likewise.
void validate_mesh(const Mesh& mesh, const MeshValidationOptions& options = {});

}  // namespace trackbed::continuum
