#pragma once
// Internal: what the DEM-only and the track models share (materials, contact
// law, particle and force-chain frames, health checks).

#include "trackbed/app/output.hpp"
#include "trackbed/app/scenario.hpp"

#include <trackbed/continuum/vtu.hpp>
#include <trackbed/granular/engine.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace trackbed::app::detail {

/// The DEM material of a scenario material: granular::Material::rigid for a rigid
/// one, the material's reference_impact_speed where given (else 0: the engine's).
granular::Material dem_material(const Material& m);

/// The engine-wide contact law: every DEM material must ask for the same law;
/// the Hooke stiffnesses come from the first material.
granular::ContactModel dem_contact_model(const Scenario& s, const std::vector<std::string>& used);

/// Largest sphere-sphere overlap over the smaller radius [-] (boundary contacts excluded).
double max_overlap_ratio(const granular::Engine& engine,
                         const std::vector<granular::ContactRecord>& c);

/// Writes particles (fields per [output].vtk_fields) and, if enabled, force
/// chains (sphere-sphere segments, sphere-boundary to the contact point) of
/// `frame` with granular/particle_vtk.hpp and registers them in the collections.
void write_dem_frame(const granular::Engine& engine, const OutputControl& out,
                     const std::filesystem::path& dir, int frame, double time,
                     continuum::PvdCollection& particles, continuum::PvdCollection& chains);

}  // namespace trackbed::app::detail
