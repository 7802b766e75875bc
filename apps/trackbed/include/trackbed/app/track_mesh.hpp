#pragma once
/// \file
/// The FE mesh of a scenario: the reference substructure generated from
/// [geometry] and [mesh], or an imported Abaqus/CalculiX deck.

#include "trackbed/app/scenario.hpp"

#include <trackbed/continuum/mesh.hpp>

namespace trackbed::app {

/// The substructure mesh of a track scenario (blocks "foundation", "embankment";
/// sets of continuum::make_track_substructure_mesh). Throws ScenarioError /
/// std::invalid_argument naming the bad key.
[[nodiscard]] continuum::Mesh build_track_mesh(const Scenario& scenario);

}  // namespace trackbed::app
