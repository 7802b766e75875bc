#include "trackbed/continuum/abaqus.hpp"

#include "abaqus_reader.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdint>
#include <fstream>
#include <istream>
#include <map>
#include <optional>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace trackbed::continuum {
namespace {

using abaqus_detail::DeckReader;
using abaqus_detail::upper;

void check_name(const std::string& name, const char* what) {
  if (name.empty() || name.find_first_of(",= \t\r\n*") != std::string::npos)
    throw std::invalid_argument(fmt::format(
        "abaqus export: {} name '{}' cannot be written to an .inp (it must be non-empty, without "
        "commas, '=', '*' or white space); rename it",
        what, name));
}

/// Writes the ids `id_of(v)` of the indices in `set`, 16 per line.
template <class IdOf>
void write_id_list(std::ostream& out, const std::vector<std::int32_t>& set, IdOf id_of) {
  for (std::size_t i = 0; i < set.size(); ++i) {
    out << id_of(set[i]);
    out << ((i + 1) % 16 == 0 || i + 1 == set.size() ? "\n" : ", ");
  }
}

}  // namespace

Mesh parse_abaqus_inp(std::istream& in, const std::string& source_name,
                      const std::filesystem::path& base_dir, AbaqusElementTypes* types) {
  DeckReader reader;
  reader.read(in, source_name, base_dir);
  if (types) *types = reader.element_types();
  Mesh mesh = reader.take();
  // Sets created by a keyword without data are removed only if empty, so a
  // valid deck always yields a mesh that validate_mesh() accepts.
  std::erase_if(mesh.node_sets, [](const auto& kv) { return kv.second.empty(); });
  std::erase_if(mesh.element_sets, [](const auto& kv) { return kv.second.empty(); });
  std::erase_if(mesh.face_sets, [](const auto& kv) { return kv.second.empty(); });
  return mesh;
}

Mesh read_abaqus_inp(const std::filesystem::path& path, AbaqusElementTypes* types) {
  std::ifstream in(path);
  if (!in)
    throw std::runtime_error(
        fmt::format("{}: cannot open the Abaqus/CalculiX deck (check the path)", path.string()));
  return parse_abaqus_inp(in, path.string(), path.parent_path(), types);
}

void write_abaqus_inp(const Mesh& mesh, std::ostream& out, const AbaqusWriteOptions& options) {
  const std::string type = upper(options.element_type);
  if (type != "C3D20" && type != "C3D20R")
    throw std::invalid_argument(
        fmt::format("abaqus export: element type '{}' is not a hex20 type; use C3D20 or C3D20R",
                    options.element_type));
  if (mesh.element_block.size() != mesh.elements.size())
    throw std::invalid_argument(
        "abaqus export: element_block must have one entry per element (run validate_mesh)");
  for (const auto& b : mesh.block_names) check_name(b, "block");
  for (const auto& [n, s] : mesh.node_sets) check_name(n, "node set");
  for (const auto& [n, s] : mesh.element_sets) check_name(n, "element set");
  for (const auto& [n, s] : mesh.face_sets) check_name(n, "face set");

  if (!options.heading.empty()) out << "*HEADING\n" << options.heading << "\n";
  out << "** trackbed hex20 mesh: " << mesh.nodes.size() << " nodes, " << mesh.elements.size()
      << " elements\n*NODE\n";
  for (std::size_t i = 0; i < mesh.nodes.size(); ++i) {
    const auto& x = mesh.nodes[i];
    // fmt's "{}" is the shortest representation that reads back bit-identical.
    out << fmt::format("{}, {}, {}, {}\n", node_id(mesh, static_cast<std::int64_t>(i)), x.x(),
                       x.y(), x.z());
  }
  for (std::size_t e = 0; e < mesh.elements.size();) {
    const std::int32_t blk = mesh.element_block[e];
    if (blk < 0 || static_cast<std::size_t>(blk) >= mesh.block_names.size())
      throw std::invalid_argument(
          fmt::format("abaqus export: element {} has block {} without a name (run validate_mesh)",
                      element_id(mesh, static_cast<std::int64_t>(e)), blk));
    out << "*ELEMENT, TYPE=" << type
        << ", ELSET=" << mesh.block_names[static_cast<std::size_t>(blk)] << "\n";
    for (; e < mesh.elements.size() && mesh.element_block[e] == blk; ++e) {
      const auto& c = mesh.elements[e];
      // At most 16 entries per data line: id + 15 nodes, then the last 5.
      out << element_id(mesh, static_cast<std::int64_t>(e));
      for (std::size_t a = 0; a < 20; ++a) out << (a == 15 ? ",\n" : ", ") << node_id(mesh, c[a]);
      out << "\n";
    }
  }
  for (const auto& [name, set] : mesh.node_sets) {
    out << "*NSET, NSET=" << name << "\n";
    write_id_list(out, set, [&](std::int32_t n) { return node_id(mesh, n); });
  }
  for (const auto& [name, set] : mesh.element_sets) {
    out << "*ELSET, ELSET=" << name << "\n";
    write_id_list(out, set, [&](std::int32_t e) { return element_id(mesh, e); });
  }
  for (const auto& [name, set] : mesh.face_sets) {
    out << "*SURFACE, NAME=" << name << ", TYPE=ELEMENT\n";
    for (const FaceRef& f : set)
      out << element_id(mesh, f.element) << ", S" << (f.face + 1) << "\n";
  }
  if (!out) throw std::runtime_error("abaqus export: write error");
}

void write_abaqus_inp(const Mesh& mesh, const std::filesystem::path& path,
                      const AbaqusWriteOptions& options) {
  std::ofstream out(path);
  if (!out)
    throw std::runtime_error(
        fmt::format("{}: cannot open for writing (check the directory exists)", path.string()));
  write_abaqus_inp(mesh, out, options);
  out.close();
  if (!out) throw std::runtime_error(fmt::format("{}: write error", path.string()));
}

}  // namespace trackbed::continuum
