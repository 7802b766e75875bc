// Mesh validation (declared in mesh.hpp) and format-independent mesh I/O.
#include "trackbed/continuum/mesh_io.hpp"

#include "trackbed/continuum/abaqus.hpp"
#include "trackbed/continuum/gmsh.hpp"
#include "trackbed/continuum/mesh.hpp"
#include "trackbed/continuum/vtu.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

namespace trackbed::continuum {
namespace {

struct CellKey {
  std::array<std::int64_t, 3> k;
  friend bool operator==(const CellKey&, const CellKey&) = default;
};
struct CellKeyHash {
  std::size_t operator()(const CellKey& c) const noexcept {
    std::uint64_t h = 1469598103934665603ull;
    for (std::int64_t v : c.k) {
      h ^= static_cast<std::uint64_t>(v);
      h *= 1099511628211ull;
    }
    return static_cast<std::size_t>(h);
  }
};

void check_coincident_nodes(const Mesh& mesh, double tol) {
  const std::size_t n = mesh.nodes.size();
  if (n < 2) return;
  Eigen::Vector3d lo = mesh.nodes[0], hi = mesh.nodes[0];
  for (const auto& x : mesh.nodes) {
    if (!x.allFinite())
      throw std::invalid_argument(fmt::format(
          "mesh: node {} has a non-finite coordinate ({}, {}, {}); fix the node coordinates",
          node_id(mesh, &x - mesh.nodes.data()), x.x(), x.y(), x.z()));
    lo = lo.cwiseMin(x);
    hi = hi.cwiseMax(x);
  }
  if (tol < 0.0) tol = 1e-9 * (hi - lo).norm();
  if (tol <= 0.0) {
    throw std::invalid_argument(
        "mesh: all nodes coincide (zero bounding box); the node coordinates are wrong");
  }
  // Spatial hash with cells of size tol: a duplicate lies in one of the 27
  // cells around a node's own cell.
  std::unordered_map<CellKey, std::vector<std::int32_t>, CellKeyHash> grid;
  grid.reserve(n);
  const auto key_of = [&](const Eigen::Vector3d& x) {
    CellKey c{};
    for (int a = 0; a < 3; ++a)
      c.k[static_cast<std::size_t>(a)] =
          static_cast<std::int64_t>(std::floor((x[a] - lo[a]) / tol));
    return c;
  };
  for (std::size_t i = 0; i < n; ++i) {
    const CellKey c = key_of(mesh.nodes[i]);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const CellKey nb{{c.k[0] + dx, c.k[1] + dy, c.k[2] + dz}};
          const auto it = grid.find(nb);
          if (it == grid.end()) continue;
          for (std::int32_t j : it->second) {
            if ((mesh.nodes[i] - mesh.nodes[static_cast<std::size_t>(j)]).norm() <= tol) {
              const auto& x = mesh.nodes[i];
              throw std::invalid_argument(fmt::format(
                  "mesh: nodes {} and {} coincide at ({}, {}, {}) within {} m: the mesh is not "
                  "conforming there; merge the duplicate nodes",
                  node_id(mesh, j), node_id(mesh, static_cast<std::int64_t>(i)), x.x(), x.y(),
                  x.z(), tol));
            }
          }
        }
    grid[c].push_back(static_cast<std::int32_t>(i));
  }
}

}  // namespace

void validate_mesh(const Mesh& mesh, const MeshValidationOptions& options) {
  const auto nn = static_cast<std::int64_t>(mesh.nodes.size());
  const auto ne = static_cast<std::int64_t>(mesh.elements.size());
  if (mesh.element_block.size() != mesh.elements.size())
    throw std::invalid_argument(fmt::format(
        "mesh: element_block has {} entries but there are {} elements; give every element a block",
        mesh.element_block.size(), mesh.elements.size()));
  if (!mesh.element_ids.empty() && mesh.element_ids.size() != mesh.elements.size())
    throw std::invalid_argument(fmt::format(
        "mesh: element_ids has {} entries but there are {} elements; give one id per element or "
        "none",
        mesh.element_ids.size(), mesh.elements.size()));
  if (!mesh.node_ids.empty() && mesh.node_ids.size() != mesh.nodes.size())
    throw std::invalid_argument(
        fmt::format("mesh: node_ids has {} entries but there are {} nodes; give one id per node or "
                    "none",
                    mesh.node_ids.size(), mesh.nodes.size()));
  std::vector<char> used(mesh.nodes.size(), 0);
  for (std::int64_t e = 0; e < ne; ++e) {
    const auto& conn = mesh.elements[static_cast<std::size_t>(e)];
    const std::int32_t blk = mesh.element_block[static_cast<std::size_t>(e)];
    if (blk < 0 || static_cast<std::size_t>(blk) >= mesh.block_names.size())
      throw std::invalid_argument(fmt::format(
          "mesh: element {} has block {} but only {} block names exist; add the block name or fix "
          "element_block",
          element_id(mesh, e), blk, mesh.block_names.size()));
    for (std::size_t a = 0; a < 20; ++a) {
      if (conn[a] < 0 || conn[a] >= nn)
        throw std::invalid_argument(fmt::format(
            "mesh: element {} local node {} references node {} but the mesh has {} nodes "
            "(valid: 0..{}); fix the connectivity",
            element_id(mesh, e), a, conn[a], nn, nn - 1));
      for (std::size_t b = 0; b < a; ++b)
        if (conn[b] == conn[a])
          throw std::invalid_argument(fmt::format(
              "mesh: element {} uses node {} twice (local nodes {} and {}); a hex20 needs 20 "
              "distinct nodes",
              element_id(mesh, e), node_id(mesh, conn[a]), b, a));
      used[static_cast<std::size_t>(conn[a])] = 1;
    }
  }
  if (!options.allow_unused_nodes) {
    for (std::size_t i = 0; i < used.size(); ++i)
      if (!used[i])
        throw std::invalid_argument(
            fmt::format("mesh: node {} is used by no element; remove it (or allow unused nodes)",
                        node_id(mesh, static_cast<std::int64_t>(i))));
  }
  for (const auto& [name, set] : mesh.node_sets) {
    if (set.empty())
      throw std::invalid_argument(
          fmt::format("mesh: node set '{}' is empty (an orphan set); remove it", name));
    std::vector<std::int32_t> sorted = set;
    for (std::int32_t v : set)
      if (v < 0 || v >= nn)
        throw std::invalid_argument(fmt::format(
            "mesh: node set '{}' references node {} but the mesh has {} nodes; fix the set", name,
            v, nn));
    std::sort(sorted.begin(), sorted.end());
    const auto dup = std::adjacent_find(sorted.begin(), sorted.end());
    if (dup != sorted.end())
      throw std::invalid_argument(
          fmt::format("mesh: node set '{}' lists node {} more than once; list each node once", name,
                      node_id(mesh, *dup)));
  }
  for (const auto& [name, set] : mesh.element_sets) {
    if (set.empty())
      throw std::invalid_argument(
          fmt::format("mesh: element set '{}' is empty (an orphan set); remove it", name));
    for (std::int32_t v : set)
      if (v < 0 || v >= ne)
        throw std::invalid_argument(fmt::format(
            "mesh: element set '{}' references element {} but the mesh has {} elements; fix the "
            "set",
            name, v, ne));
    std::vector<std::int32_t> sorted = set;
    std::sort(sorted.begin(), sorted.end());
    const auto dup = std::adjacent_find(sorted.begin(), sorted.end());
    if (dup != sorted.end())
      throw std::invalid_argument(fmt::format(
          "mesh: element set '{}' lists element {} more than once; list each element once", name,
          element_id(mesh, *dup)));
  }
  for (const auto& [name, set] : mesh.face_sets) {
    if (set.empty())
      throw std::invalid_argument(
          fmt::format("mesh: face set '{}' is empty (an orphan set); remove it", name));
    std::vector<std::int64_t> keys;
    keys.reserve(set.size());
    for (const FaceRef& f : set) {
      if (f.element < 0 || f.element >= ne)
        throw std::invalid_argument(fmt::format(
            "mesh: face set '{}' references element {} but the mesh has {} elements; fix the set",
            name, f.element, ne));
      if (f.face < 0 || f.face > 5)
        throw std::invalid_argument(
            fmt::format("mesh: face set '{}' gives element {} local face {}; local faces are 0..5",
                        name, f.element, static_cast<int>(f.face)));
      keys.push_back(static_cast<std::int64_t>(f.element) * 6 + f.face);
    }
    std::sort(keys.begin(), keys.end());
    const auto dup = std::adjacent_find(keys.begin(), keys.end());
    if (dup != keys.end())
      throw std::invalid_argument(fmt::format(
          "mesh: face set '{}' lists face S{} of element {} more than once; list each face once",
          name, *dup % 6 + 1, element_id(mesh, *dup / 6)));
  }
  check_coincident_nodes(mesh, options.coincident_node_tolerance);
}

namespace {
std::string lower_extension(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}
}  // namespace

Mesh read_mesh(const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  Mesh mesh;
  if (ext == ".inp") {
    mesh = read_abaqus_inp(path);
  } else if (ext == ".msh") {
    mesh = read_gmsh_msh(path);
  } else {
    throw std::runtime_error(fmt::format(
        "{}: unknown mesh format '{}'; use an Abaqus/CalculiX .inp or a Gmsh .msh (4.1 ASCII)",
        path.string(), ext));
  }
  try {
    validate_mesh(mesh);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(fmt::format("{}: {}", path.string(), e.what()));
  }
  return mesh;
}

void write_mesh(const Mesh& mesh, const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".inp") {
    write_abaqus_inp(mesh, path);
  } else if (ext == ".msh") {
    write_gmsh_msh(mesh, path);
  } else if (ext == ".vtu") {
    write_vtu(path, mesh);
  } else {
    throw std::runtime_error(
        fmt::format("{}: unknown mesh format '{}'; write .inp, .msh or .vtu", path.string(), ext));
  }
}

}  // namespace trackbed::continuum
