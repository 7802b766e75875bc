#pragma once
/// \file
/// Gmsh MSH 4.1 ASCII import (and export) of hex20 meshes.
///
/// Node order: Gmsh's 20-node hexahedron (element type 17, "second order
/// incomplete") numbers the corners like mesh.hpp but the mid-edge nodes by
/// edges 0-1, 0-3, 0-4, 1-2, 1-5, 2-3, 2-6, 3-7, 4-5, 4-7, 5-6, 6-7 (Gmsh
/// reference manual, "Node ordering"), whereas mesh.hpp (= C3D20 = VTK 25)
/// uses 0-1, 1-2, 2-3, 3-0, 4-5, 5-6, 6-7, 7-4, 0-4, 1-5, 2-6, 3-7. Hence
/// ours[k] = gmsh[kGmshHex20Order[k]]. Gmsh's 8-node quadrangle (type 16)
/// already uses the quad8 order of quad8.hpp.
///
/// Import mapping (physical groups -> sets):
/// - volumes: each type-17 element becomes a mesh element; its block is the
///   first physical group of its volume entity (named by $PhysicalNames, else
///   "physical_<tag>"; an entity without a group gives "volume_<entity tag>");
///   further physical groups of the entity become element_sets;
/// - surfaces: the 4- or 8-node quadrangles (types 3, 16) of a physical
///   surface become a face set of that name (each quad matched by its corner
///   nodes to a hexahedron face, whatever its orientation) and a node set of
///   the quads' nodes;
/// - curves and points: a node set of their elements' nodes;
/// - nodes that no hexahedron uses are dropped (so the mesh validates);
/// - the hexahedra's element tags and the node tags are kept in
///   Mesh::element_ids / node_ids (messages name them).
/// Refused (std::runtime_error "file:line: what; fix"): other MSH versions,
/// binary files, partitioned meshes, volume elements other than type 17
/// (e.g. 8-node or 27-node hexahedra, tetrahedra), triangles in physical
/// surfaces, surface quads that are no hexahedron face, undefined node tags,
/// malformed numbers, truncated sections.

#include "trackbed/continuum/mesh.hpp"

#include <array>
#include <filesystem>
#include <iosfwd>
#include <string>

namespace trackbed::continuum {

/// ours[k] = gmsh[kGmshHex20Order[k]] for the 20 nodes of a hexahedron.
inline constexpr std::array<int, 20> kGmshHex20Order{0,  1, 2,  3,  4,  5,  6,  7,  8,  11,
                                                     13, 9, 16, 18, 19, 17, 10, 12, 14, 15};

/// Reads a Gmsh MSH 4.1 ASCII file (see the file comment for the mapping).
[[nodiscard]] Mesh read_gmsh_msh(const std::filesystem::path& path);

/// Parses MSH 4.1 ASCII from a stream; source_name appears in error messages.
[[nodiscard]] Mesh parse_gmsh_msh(std::istream& in, const std::string& source_name);

/// Writes MSH 4.1 ASCII: one volume entity and physical group per block
/// (tag = block + 1), one surface entity and physical group per face set
/// (8-node quads, outward order), all nodes on volume entity 1; node and
/// hexahedron tags are the mesh's ids (element_id(), node_id()), the quads'
/// tags follow the largest element id. Node sets and
/// element sets are not written (MSH has no plain node lists); re-reading the
/// file gives back the nodes, elements, blocks and face sets identically, plus
/// a node set per face set. Names must not contain '"' (std::invalid_argument).
void write_gmsh_msh(const Mesh& mesh, std::ostream& out);

/// Writes MSH 4.1 ASCII to a file; std::runtime_error naming it on failure.
void write_gmsh_msh(const Mesh& mesh, const std::filesystem::path& path);

}  // namespace trackbed::continuum
