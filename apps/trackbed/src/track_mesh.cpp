#include "trackbed/app/track_mesh.hpp"

#include <fmt/format.h>
#include <trackbed/continuum/abaqus.hpp>
#include <trackbed/continuum/gmsh.hpp>
#include <trackbed/continuum/mesh_generator.hpp>
#include <trackbed/continuum/mesh_io.hpp>

#include <algorithm>
#include <iostream>

namespace trackbed::app {

continuum::Mesh build_track_mesh(const Scenario& s) {
  const std::string& source = s.mesh.source;
  if (source == "abaqus" || source == "gmsh") {
    const std::filesystem::path& file = s.mesh.file;
    continuum::AbaqusElementTypes types;
    continuum::Mesh m = source == "abaqus" ? continuum::read_abaqus_inp(file, &types)
                                           : continuum::read_gmsh_msh(file);
    // The deck's element type names its Gauss rule (C3D20 3x3x3, C3D20R
    // 2x2x2); a model has one, and it must be the one mesh.integration asks.
    const std::string want = s.mesh.integration == "reduced" ? "C3D20R" : "C3D20";
    for (const auto& [type, where] : types) {
      if (type != want) {
        throw std::invalid_argument(fmt::format(
            "{}: elements of type {} ({} Gauss points), but mesh.integration = \"{}\" asks "
            "for {}; set mesh.integration = \"{}\" or declare the elements TYPE={}",
            where, type, type == "C3D20R" ? "2x2x2" : "3x3x3", s.mesh.integration, want,
            type == "C3D20R" ? "reduced" : "full", want));
      }
    }
    try {
      continuum::validate_mesh(m);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("{}: {}", file.string(), e.what()));
    }
    for (const char* block : {"foundation", "embankment"}) {
      if (std::find(m.block_names.begin(), m.block_names.end(), block) == m.block_names.end()) {
        throw std::invalid_argument(fmt::format(
            "mesh '{}' has no element block '{}'; the track model needs blocks 'foundation' and "
            "'embankment' ({}) and the face set 'embankment_top'",
            file.string(), block,
            source == "abaqus" ? "*ELEMENT, ELSET=..." : "physical volumes of these names"));
      }
    }
    return m;
  }
  continuum::TrackSubstructureSpec spec;
  const Geometry& g = s.geometry;
  spec.foundation_length = g.foundation_length;
  spec.foundation_height = g.foundation_height;
  spec.embankment_bottom = g.embankment_bottom_width;
  spec.embankment_top = g.embankment_top_width;
  spec.embankment_height = g.embankment_height;
  spec.slice_width = g.slice_width;
  spec.nx_side = s.mesh.elements_x_side;
  spec.nx_embankment = s.mesh.elements_x_embankment;
  spec.ny = s.mesh.elements_y;
  spec.nz_foundation = s.mesh.elements_z_foundation;
  spec.nz_embankment = s.mesh.elements_z_embankment;
  spec.half = s.section.sleepers > 1 && s.section.half;
  return continuum::make_track_substructure_mesh(spec);
}

continuum::Integration track_integration(const Scenario& s) {
  return s.mesh.integration == "reduced" ? continuum::Integration::Reduced
                                         : continuum::Integration::Full;
}

granular::SieveGradation track_gradation(const Scenario& s) {
  return granular::SieveGradation("scenario", s.ballast.sieve_sizes, s.ballast.passing);
}

granular::TemplateLibrary generate_track_templates(const Scenario& s) {
  granular::ClumpGenerationParams params;
  params.growth.target_spheres = s.ballast.spheres_per_clump;
  granular::ShapeStatistics stats;
  stats.elongation_mean = s.ballast.elongation;
  stats.flatness_mean = s.ballast.flatness;
  stats.intermediate_per_sieve = s.ballast.size_factor;
  return granular::generate_template_library(s.ballast.template_count, track_gradation(s), stats,
                                             params, s.seed);
}

int run_mesh_command(const std::string& scenario, const std::string& out) {
  const Scenario s = load_scenario(scenario);
  const continuum::Mesh m = build_track_mesh(s);
  const std::filesystem::path p(out);
  const std::string ext = p.extension().string();
  if (ext != ".inp" && ext != ".msh" && ext != ".vtu") {
    throw std::invalid_argument(fmt::format(
        "trackbed mesh --out '{}': the extension names the format; give a .vtu (ParaView, the "
        "default), .inp (Abaqus/CalculiX, mesh.source = \"abaqus\") or .msh (Gmsh 4.1, "
        "mesh.source = \"gmsh\") file",
        out));
  }
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  continuum::write_mesh(m, p);
  std::cout << fmt::format("mesh of '{}': {} hex20 elements, {} nodes, blocks:", s.name,
                           m.elements.size(), m.nodes.size());
  for (const auto& b : m.block_names) std::cout << ' ' << b;
  std::cout << fmt::format("\nwritten to {}\n", p.string());
  return 0;
}

}  // namespace trackbed::app
