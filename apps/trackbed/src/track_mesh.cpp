#include "trackbed/app/track_mesh.hpp"

#include <fmt/format.h>
#include <trackbed/continuum/abaqus.hpp>
#include <trackbed/continuum/mesh_generator.hpp>

#include <iostream>

namespace trackbed::app {

continuum::Mesh build_track_mesh(const Scenario& s) {
  const std::string source = s.string("mesh.source");
  if (source == "abaqus") {
    continuum::Mesh m = continuum::read_abaqus_inp(s.path("mesh.file"));
    for (const char* block : {"foundation", "embankment"}) {
      if (std::find(m.block_names.begin(), m.block_names.end(), block) == m.block_names.end()) {
        throw std::invalid_argument(fmt::format(
            "mesh '{}' has no element block '{}'; the track model needs blocks 'foundation' and "
            "'embankment' and the face set 'embankment_top'",
            s.path("mesh.file").string(), block));
      }
    }
    return m;
  }
  if (source == "gmsh") {
    throw std::invalid_argument(
        "mesh.source = \"gmsh\": the Gmsh MSH 4.1 reader is not in trackbed::continuum yet; "
        "convert the mesh to an Abaqus .inp (gmsh -format inp) and use mesh.source = \"abaqus\"");
  }
  continuum::TrackSubstructureSpec spec;
  spec.foundation_length = s.number("geometry.foundation_length");
  spec.foundation_height = s.number("geometry.foundation_height");
  spec.embankment_bottom = s.number("geometry.embankment_bottom_width");
  spec.embankment_top = s.number("geometry.embankment_top_width");
  spec.embankment_height = s.number("geometry.embankment_height");
  spec.slice_width = s.number("geometry.slice_width");
  spec.nx_side = static_cast<int>(s.integer("mesh.elements_x_side"));
  spec.nx_embankment = static_cast<int>(s.integer("mesh.elements_x_embankment"));
  spec.ny = static_cast<int>(s.integer("mesh.elements_y"));
  spec.nz_foundation = static_cast<int>(s.integer("mesh.elements_z_foundation"));
  spec.nz_embankment = static_cast<int>(s.integer("mesh.elements_z_embankment"));
  return continuum::make_track_substructure_mesh(spec);
}

int run_mesh_command(const std::string& scenario, const std::string& out) {
  const Scenario s = load_scenario(scenario);
  const continuum::Mesh m = build_track_mesh(s);
  std::filesystem::path p(out);
  if (p.extension() != ".inp") {
    throw std::invalid_argument(fmt::format(
        "trackbed mesh --out '{}': write an Abaqus/CalculiX deck ending in .inp (the .vtu writer "
        "of trackbed::continuum is not there yet)",
        out));
  }
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  continuum::write_abaqus_inp(m, p);
  std::cout << fmt::format("mesh of '{}': {} hex20 elements, {} nodes, blocks:", s.name,
                           m.elements.size(), m.nodes.size());
  for (const auto& b : m.block_names) std::cout << ' ' << b;
  std::cout << fmt::format("\nwritten to {}\n", p.string());
  return 0;
}

}  // namespace trackbed::app
