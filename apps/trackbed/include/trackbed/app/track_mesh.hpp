#pragma once
/// \file
/// The inputs of a track scenario that are cheap to build and that `check`
/// and `run` share: the FE mesh (the reference substructure generated from
/// [geometry] and [mesh], or an imported Abaqus/CalculiX deck or Gmsh MSH 4.1
/// file) and the clump templates of [ballast].

#include "trackbed/app/scenario.hpp"

#include <trackbed/continuum/mesh.hpp>
#include <trackbed/continuum/model.hpp>
#include <trackbed/granular/gradation.hpp>
#include <trackbed/granular/template_library.hpp>

namespace trackbed::app {

/// The substructure mesh of a track scenario (blocks "foundation", "embankment";
/// sets of continuum::make_track_substructure_mesh). Throws ScenarioError /
/// std::invalid_argument naming the bad key; an imported mesh is validated
/// (continuum::validate_mesh), its messages name the file's element and node ids;
/// an Abaqus deck whose element types (C3D20: full, C3D20R: reduced) disagree
/// with mesh.integration, or with each other, is refused naming the line.
[[nodiscard]] continuum::Mesh build_track_mesh(const Scenario& scenario);

/// The Gauss rule of mesh.integration.
[[nodiscard]] continuum::Integration track_integration(const Scenario& scenario);

/// The sieve table of ballast.gradation (sizes in m, passing as fractions).
[[nodiscard]] granular::SieveGradation track_gradation(const Scenario& scenario);

/// The clump templates of [ballast] (template_count shapes of spheres_per_clump
/// spheres, elongation, flatness, size_factor, the scenario seed): exactly
/// the library the track model's templates stage generates (and caches).
[[nodiscard]] granular::TemplateLibrary generate_track_templates(const Scenario& scenario);

}  // namespace trackbed::app
