#pragma once
/// \file
/// Mesh files by extension: one entry point for scenario files and drivers.
///   .inp  Abaqus / CalculiX deck (abaqus.hpp)
///   .msh  Gmsh MSH 4.1 ASCII (gmsh.hpp)
///   .vtu  ParaView (vtu.hpp; write only, geometry and blocks)

#include "trackbed/continuum/mesh.hpp"

#include <filesystem>

namespace trackbed::continuum {

/// Reads a .inp or .msh mesh and validates it (validate_mesh with default
/// options). Throws std::runtime_error naming the file for an unknown
/// extension, a parse error (with its line) or an invalid mesh.
[[nodiscard]] Mesh read_mesh(const std::filesystem::path& path);

/// Writes a mesh as .inp, .msh or .vtu by the extension of `path`. Throws
/// std::runtime_error naming the file for an unknown extension or a write
/// error.
void write_mesh(const Mesh& mesh, const std::filesystem::path& path);

}  // namespace trackbed::continuum
