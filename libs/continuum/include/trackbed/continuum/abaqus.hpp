#pragma once
/// \file
/// Abaqus / CalculiX input decks (.inp): import and export of hex20 meshes.
///
/// Node order: Abaqus/CalculiX C3D20 and C3D20R use exactly the hex20 order of
/// mesh.hpp, so connectivity is copied without permutation; the local faces
/// 0..5 of mesh.hpp are the element faces S1..S6.
///
/// Import reads the mesh keywords and skips the rest of the deck (materials,
/// steps, boundary conditions, ...; abaqus_deck.hpp reads a linear static deck
/// as it is, refusing what it does not model):
///   *NODE [, NSET=n]                        id, x, y, z
///   *ELEMENT, TYPE=C3D20|C3D20R [, ELSET=b]  id, 20 node ids (continuation lines allowed)
///   *NSET, NSET=n [, GENERATE]              ids or earlier set names; or first, last, step
///   *ELSET, ELSET=e [, GENERATE]            likewise for elements
///   *SURFACE, NAME=s [, TYPE=ELEMENT]       element id or element set, S1..S6
///   *INCLUDE, INPUT=file                    relative to the including file
/// Mapping: the ELSET of each *ELEMENT block names the mesh block (elements
/// without one go to block "default"); *NSET -> node_sets, *ELSET ->
/// element_sets, *SURFACE -> face_sets. Node and element indices follow the
/// order of appearance (ids need not be contiguous); the ids themselves are
/// kept in Mesh::element_ids / node_ids, and messages name them. Keywords and parameter
/// names are case-insensitive; set names keep their case.
/// Refused (std::runtime_error "file:line: what is wrong; the fix"): other
/// element types, malformed numbers, duplicate ids, undefined node, element or
/// set references, TYPE=NODE surfaces, missing required parameters.

#include "trackbed/continuum/mesh.hpp"

#include <filesystem>
#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

namespace trackbed::continuum {

/// The element types of a deck's *ELEMENT keywords, in order: the type
/// ("C3D20", 3x3x3 Gauss points, or "C3D20R", 2x2x2) and where it was
/// declared ("file:line"). The mesh is the same; the Gauss rule is the
/// caller's to apply (ModelOptions::integration).
using AbaqusElementTypes = std::vector<std::pair<std::string, std::string>>;

/// Reads the mesh of an Abaqus/CalculiX deck (see the file comment); the
/// *ELEMENT types go to `types` when given.
[[nodiscard]] Mesh read_abaqus_inp(const std::filesystem::path& path,
                                   AbaqusElementTypes* types = nullptr);

/// Parses a deck from a stream; source_name appears in error messages and
/// *INCLUDE paths are relative to base_dir; the *ELEMENT types go to `types`
/// when given.
[[nodiscard]] Mesh parse_abaqus_inp(std::istream& in, const std::string& source_name,
                                    const std::filesystem::path& base_dir = ".",
                                    AbaqusElementTypes* types = nullptr);

/// What write_abaqus_inp() writes.
struct AbaqusWriteOptions {
  std::string element_type = "C3D20";  ///< C3D20 (full 3x3x3) or C3D20R (reduced 2x2x2)
  std::string heading;                 ///< written under *HEADING when not empty
};

/// Writes the mesh as *NODE, one *ELEMENT block per run of equal blocks
/// (ELSET = block name), *NSET, *ELSET and *SURFACE (TYPE=ELEMENT, S1..S6)
/// sections; ids are Mesh::element_ids / node_ids (index + 1 where empty), so a
/// deck read and written keeps its numbering; coordinates are written so that they read back
/// bit-identical. The deck holds the model's mesh only: a caller appends
/// *MATERIAL, *STEP etc. Set and block names must be non-empty without
/// commas, spaces or '=' (std::invalid_argument otherwise).
void write_abaqus_inp(const Mesh& mesh, std::ostream& out, const AbaqusWriteOptions& options = {});

/// Writes the mesh to a file (see the stream overload); throws
/// std::runtime_error naming the file if it cannot be written.
void write_abaqus_inp(const Mesh& mesh, const std::filesystem::path& path,
                      const AbaqusWriteOptions& options = {});

}  // namespace trackbed::continuum
