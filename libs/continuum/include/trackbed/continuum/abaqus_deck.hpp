#pragma once
/// \file
/// A linear static Abaqus/CalculiX deck (.inp) read as it is: the mesh (as
/// read_abaqus_inp(), abaqus.hpp), the materials, sections, boundary conditions
/// and the loads of its one *STEP, ready to solve with the public StaticSolver.
///
/// Read (keywords and parameter names case-insensitive):
///   *MATERIAL, NAME=m      then *ELASTIC [, TYPE=ISO] (E [Pa], nu [, temperature]: one
///                          line) and *DENSITY (rho [kg/m^3]); *CONDUCTIVITY,
///                          *SPECIFIC HEAT and *EXPANSION are skipped (no temperature
///                          field is read, so they change nothing)
///   *SOLID SECTION, ELSET=e, MATERIAL=m   each element in exactly one section
///   *BOUNDARY              node or node set, first DOF [, last DOF [, value [m]]];
///                          DOFs 1..3; a non-zero value is a prescribed displacement.
///                          Given before *STEP or in it; a DOF given twice keeps the
///                          later value (OP=MOD)
///   *STEP [, INC=n] [, NLGEOM=NO]  exactly one, closed by *END STEP
///   *STATIC [, SOLVER=s] [, DIRECT] [time increment data]: linear, so its time
///                          data do not change the end-of-step answer
///   *CLOAD                 node or node set, DOF 1..3, force [N]
///   *DLOAD                 element or element set, GRAV, g [m/s^2], nx, ny, nz (unit
///                          direction; the same g on every element of the mesh), or
///                          Pn (n = 1..6: face Sn, mesh.hpp), pressure [Pa], positive
///                          into the body
///   *DSLOAD                surface (*SURFACE), P, pressure [Pa]
///   *HEADING, *NODE PRINT, *EL PRINT, *NODE FILE, *EL FILE, *NODE OUTPUT,
///   *ELEMENT OUTPUT, *OUTPUT, *PREPRINT: output requests, skipped
/// Element types: C3D20 is integrated by 3x3x3 Gauss points and C3D20R by 2x2x2,
/// in Abaqus and CalculiX alike, so a deck of C3D20 gives Integration::Full and
/// one of C3D20R Integration::Reduced (the same elements); a deck mixing them is
/// refused (a Model has one rule).
/// Blocks: the Model's element blocks are the sections (block_names = the
/// sections' ELSET names, in *SOLID SECTION order); the *ELEMENT, ELSET= groups
/// stay available as element sets.
/// Refused, std::runtime_error "file:line: what; the fix": every other keyword
/// or parameter (each would change the answer or is not modelled: *AMPLITUDE,
/// *EQUATION, *TRANSFORM, *ORIENTATION, *PLASTIC, AMPLITUDE=, OP=NEW, NLGEOM,
/// *FREQUENCY, *DYNAMIC, a second *STEP, ...), a load before *STEP, a second
/// *CLOAD on the same node and DOF or a second pressure or GRAV on the same
/// face or element (CalculiX
/// adds them, Abaqus replaces them under OP=MOD: give one), GRAV on part of the
/// mesh, GRAV on a material without *DENSITY, a material without *ELASTIC.

#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/static_solver.hpp"

#include <Eigen/Core>

#include <filesystem>
#include <iosfwd>
#include <string>
#include <vector>

namespace trackbed::continuum {

/// A linear static deck: the model with its constraints set and the step's load.
/// Invariant: load.size() == model.dof_count().
struct AbaqusDeck {
  /// Mesh, one block per *SOLID SECTION with its material and density, the
  /// deck's integration rule, and the *BOUNDARY constraints (prescribed values
  /// included, Model::prescribed()).
  Model model;
  /// External load of the step [N] (full size, dof = 3 node + component):
  /// *CLOAD forces, GRAV body force, Pn face pressure.
  Eigen::VectorXd load;
  /// The deck's file name, for messages.
  std::string source;
};

/// Reads a deck from a file (see the file comment); *INCLUDE paths are relative
/// to the including file. Throws std::runtime_error "file:line: ..." for what it
/// refuses, std::invalid_argument (from Model) for a bad mesh or material.
[[nodiscard]] AbaqusDeck read_abaqus_deck(const std::filesystem::path& path);

/// Parses a deck from a stream; source_name appears in error messages and
/// *INCLUDE paths are relative to base_dir.
[[nodiscard]] AbaqusDeck parse_abaqus_deck(std::istream& in, const std::string& source_name,
                                           const std::filesystem::path& base_dir = ".");

/// The solution of a deck's static step.
struct AbaqusStaticSolution {
  Eigen::VectorXd displacement;  ///< u [m], full size (prescribed values at constrained DOFs)
  /// Reactions f_int(u) - f_ext [N], full size: nonzero at constrained DOFs only,
  /// to the solver's tolerance. (CalculiX's RF output is f_int itself, which
  /// differs from this where a constrained node is loaded too.)
  Eigen::VectorXd reactions;
  std::vector<StepReport> reports;  ///< the solver's convergence record
};

/// Solves the deck's step with StaticSolver (one load step from rest to
/// deck.load and the prescribed displacements; the model is linear, so the first
/// Newton iteration solves it and the second confirms it). Commits the model's state (stresses
/// readable by Model::nodal_stress()). Throws std::runtime_error if the solver does not converge.
AbaqusStaticSolution solve_static(AbaqusDeck& deck, const NewtonOptions& options = {});

}  // namespace trackbed::continuum
