#include "trackbed/continuum/gmsh.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <fstream>
#include <istream>
#include <map>
#include <optional>
#include <ostream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace trackbed::continuum {
namespace {

/// Number of nodes of the Gmsh element types we may meet (0 = unknown).
int gmsh_nodes_per_element(int type) {
  switch (type) {
    case 1:
      return 2;  // line
    case 2:
      return 3;  // triangle
    case 3:
      return 4;  // quadrangle
    case 4:
      return 4;  // tetrahedron
    case 5:
      return 8;  // hexahedron
    case 6:
      return 6;  // prism
    case 7:
      return 5;  // pyramid
    case 8:
      return 3;  // 3-node line
    case 9:
      return 6;  // 6-node triangle
    case 10:
      return 9;  // 9-node quadrangle
    case 11:
      return 10;  // 10-node tetrahedron
    case 12:
      return 27;  // 27-node hexahedron
    case 13:
      return 18;  // 18-node prism
    case 14:
      return 14;  // 14-node pyramid
    case 15:
      return 1;  // point
    case 16:
      return 8;  // 8-node quadrangle
    case 17:
      return 20;  // 20-node hexahedron
    case 18:
      return 15;  // 15-node prism
    case 19:
      return 13;  // 13-node pyramid
    case 20:
      return 9;  // 9-node incomplete triangle
    case 21:
      return 10;  // 10-node triangle
    case 26:
      return 4;  // 4-node line
    case 29:
      return 20;  // 20-node tetrahedron
    default:
      return 0;
  }
}

/// Whitespace-separated tokens with their line numbers; "$Section" lines are
/// tokens too.
class TokenStream {
 public:
  TokenStream(std::istream& in, const std::string& source) : in_(in), source_(source) {}

  /// Next token, or nullopt at end of file.
  std::optional<std::string> next() {
    while (pos_ >= tokens_.size()) {
      std::string line;
      if (!std::getline(in_, line)) return std::nullopt;
      ++line_no_;
      tokens_.clear();
      pos_ = 0;
      std::istringstream ls(line);
      std::string t;
      while (ls >> t) tokens_.push_back(t);
    }
    return tokens_[pos_++];
  }

  /// Next token; a truncated file is an error naming `what` was expected.
  std::string expect(const char* what) {
    auto t = next();
    if (!t) fail(fmt::format("file ends while reading {}; the file is truncated", what));
    return *t;
  }

  long long integer(const char* what) {
    const std::string t = expect(what);
    long long v = 0;
    const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
    if (r.ec != std::errc() || r.ptr != t.data() + t.size())
      fail(fmt::format("'{}' is not an integer ({})", t, what));
    return v;
  }

  double real(const char* what) {
    const std::string t = expect(what);
    double v = 0;
    const char* b = t.data() + (t.starts_with('+') ? 1 : 0);
    const auto r = std::from_chars(b, t.data() + t.size(), v);
    if (r.ec != std::errc() || r.ptr != t.data() + t.size())
      fail(fmt::format("'{}' is not a number ({})", t, what));
    return v;
  }

  /// A quoted name, which may contain blanks.
  std::string quoted(const char* what) {
    std::string t = expect(what);
    if (!t.starts_with('"')) fail(fmt::format("expected a quoted name ({}), got '{}'", what, t));
    while (t.size() < 2 || !t.ends_with('"')) {
      t.push_back(' ');
      t.append(expect(what));
    }
    return t.substr(1, t.size() - 2);
  }

  /// Skips to the "$End<name>" token.
  void skip_section(const std::string& name) {
    const std::string end = "$End" + name;
    while (true) {
      const std::string t = expect(("$End" + name).c_str());
      if (t == end) return;
    }
  }

  void expect_end(const std::string& name) {
    const std::string t = expect(("$End" + name).c_str());
    if (t != "$End" + name)
      fail(
          fmt::format("expected $End{} but found '{}'; the section has more data than its "
                      "header announced",
                      name, t));
  }

  [[noreturn]] void fail(const std::string& msg) const {
    throw std::runtime_error(fmt::format("{}:{}: {}", source_, line_no_, msg));
  }
  [[nodiscard]] int line() const { return line_no_; }

 private:
  std::istream& in_;
  const std::string& source_;
  std::vector<std::string> tokens_;
  std::size_t pos_ = 0;
  int line_no_ = 0;
};

struct RawElementBlock {
  int dim = 0;
  int entity = 0;
  int type = 0;
  int line = 0;
  std::vector<long long> tags;
  std::vector<long long> nodes;  // type's node count per element, Gmsh order
};

std::array<std::int32_t, 4> sorted4(std::int32_t a, std::int32_t b, std::int32_t c,
                                    std::int32_t d) {
  std::array<std::int32_t, 4> k{a, b, c, d};
  std::sort(k.begin(), k.end());
  return k;
}

}  // namespace

Mesh parse_gmsh_msh(std::istream& in, const std::string& source_name) {
  TokenStream ts(in, source_name);
  bool have_format = false;
  std::map<std::pair<int, int>, std::string> physical_names;      // (dim, tag) -> name
  std::map<std::pair<int, int>, std::vector<int>> entity_groups;  // (dim, entity) -> physical tags
  std::vector<long long> node_tags;
  std::vector<Eigen::Vector3d> node_coords;
  std::vector<RawElementBlock> blocks;

  while (auto tok = ts.next()) {
    const std::string& t = *tok;
    if (!t.starts_with('$'))
      ts.fail(fmt::format("expected a section header ($Name), found '{}'", t));
    const std::string name = t.substr(1);
    if (name == "MeshFormat") {
      const std::string version = ts.expect("the MSH version");
      if (version != "4.1")
        ts.fail(
            fmt::format("MSH version {} is not supported; save the mesh as MSH 4.1 ASCII "
                        "(gmsh -save -format msh41)",
                        version));
      if (ts.integer("the file type") != 0)
        ts.fail("binary MSH is not supported; save as ASCII (Mesh.Binary = 0)");
      (void)ts.integer("the data size");
      ts.expect_end(name);
      have_format = true;
    } else if (!have_format) {
      ts.fail("the file must begin with $MeshFormat; is this a Gmsh .msh file?");
    } else if (name == "PhysicalNames") {
      const long long n = ts.integer("the number of physical names");
      for (long long i = 0; i < n; ++i) {
        const int dim = static_cast<int>(ts.integer("a physical group dimension"));
        const int tag = static_cast<int>(ts.integer("a physical group tag"));
        physical_names[{dim, tag}] = ts.quoted("a physical group name");
      }
      ts.expect_end(name);
    } else if (name == "Entities") {
      long long count[4];
      for (auto& c : count) c = ts.integer("the number of entities");
      for (int dim = 0; dim < 4; ++dim) {
        for (long long i = 0; i < count[dim]; ++i) {
          const int tag = static_cast<int>(ts.integer("an entity tag"));
          for (int k = 0; k < (dim == 0 ? 3 : 6); ++k) (void)ts.real("an entity bounding box");
          const long long np = ts.integer("the number of physical tags");
          auto& groups = entity_groups[{dim, tag}];
          for (long long k = 0; k < np; ++k)
            groups.push_back(static_cast<int>(ts.integer("a physical tag")));
          if (dim > 0) {
            const long long nb = ts.integer("the number of bounding entities");
            for (long long k = 0; k < nb; ++k) (void)ts.integer("a bounding entity tag");
          }
        }
      }
      ts.expect_end(name);
    } else if (name == "PartitionedEntities") {
      ts.fail("partitioned meshes are not supported; save the unpartitioned mesh");
    } else if (name == "Nodes") {
      const long long nblocks = ts.integer("the number of node blocks");
      const long long nnodes = ts.integer("the number of nodes");
      (void)ts.integer("the minimum node tag");
      (void)ts.integer("the maximum node tag");
      node_tags.reserve(static_cast<std::size_t>(nnodes));
      node_coords.reserve(static_cast<std::size_t>(nnodes));
      for (long long b = 0; b < nblocks; ++b) {
        const int dim = static_cast<int>(ts.integer("a node block dimension"));
        (void)ts.integer("a node block entity tag");
        const long long parametric = ts.integer("the parametric flag");
        const long long n = ts.integer("the number of nodes in the block");
        for (long long i = 0; i < n; ++i) node_tags.push_back(ts.integer("a node tag"));
        for (long long i = 0; i < n; ++i) {
          Eigen::Vector3d x;
          for (int a = 0; a < 3; ++a) x[a] = ts.real("a node coordinate");
          if (parametric)
            for (int a = 0; a < dim; ++a) (void)ts.real("a parametric coordinate");
          node_coords.push_back(x);
        }
      }
      if (static_cast<long long>(node_tags.size()) != nnodes)
        ts.fail(fmt::format("$Nodes announced {} nodes but its blocks hold {}", nnodes,
                            node_tags.size()));
      ts.expect_end(name);
    } else if (name == "Elements") {
      const long long nblocks = ts.integer("the number of element blocks");
      (void)ts.integer("the number of elements");
      (void)ts.integer("the minimum element tag");
      (void)ts.integer("the maximum element tag");
      for (long long b = 0; b < nblocks; ++b) {
        RawElementBlock blk;
        blk.dim = static_cast<int>(ts.integer("an element block dimension"));
        blk.entity = static_cast<int>(ts.integer("an element block entity tag"));
        blk.type = static_cast<int>(ts.integer("an element type"));
        blk.line = ts.line();
        const long long n = ts.integer("the number of elements in the block");
        const int nn = gmsh_nodes_per_element(blk.type);
        if (nn == 0) ts.fail(fmt::format("unknown Gmsh element type {}", blk.type));
        if (blk.dim == 3 && blk.type != 17)
          ts.fail(fmt::format(
              "volume elements of Gmsh type {} are not supported: trackbed needs 20-node "
              "hexahedra (type 17); mesh with hexahedra (Recombine) and set "
              "Mesh.ElementOrder = 2, Mesh.SecondOrderIncomplete = 1",
              blk.type));
        blk.tags.reserve(static_cast<std::size_t>(n));
        blk.nodes.reserve(static_cast<std::size_t>(n * nn));
        for (long long i = 0; i < n; ++i) {
          blk.tags.push_back(ts.integer("an element tag"));
          for (int a = 0; a < nn; ++a) blk.nodes.push_back(ts.integer("an element node tag"));
        }
        blocks.push_back(std::move(blk));
      }
      ts.expect_end(name);
    } else {
      ts.skip_section(name);  // $NodeData, $Periodic, comments, ...: not mesh data
    }
  }
  if (!have_format) ts.fail("no $MeshFormat section: not a Gmsh .msh file");

  // Node tags -> provisional indices (file order).
  std::unordered_map<long long, std::int32_t> tag_index;
  tag_index.reserve(node_tags.size());
  for (std::size_t i = 0; i < node_tags.size(); ++i)
    if (!tag_index.emplace(node_tags[i], static_cast<std::int32_t>(i)).second)
      throw std::runtime_error(
          fmt::format("{}: node tag {} appears twice in $Nodes; the file is "
                      "corrupt (re-save it from Gmsh)",
                      source_name, node_tags[i]));
  const auto node_of = [&](long long tag, int line) {
    const auto it = tag_index.find(tag);
    if (it == tag_index.end())
      throw std::runtime_error(
          fmt::format("{}:{}: element node {} is not in $Nodes; the file is inconsistent",
                      source_name, line, tag));
    return it->second;
  };
  const auto group_name = [&](int dim, int tag) {
    const auto it = physical_names.find({dim, tag});
    return it != physical_names.end() ? it->second : fmt::format("physical_{}", tag);
  };

  Mesh mesh;
  std::map<std::string, std::int32_t> block_of_name;
  std::vector<Hex20Nodes> hexes;  // provisional node indices
  for (const RawElementBlock& blk : blocks) {
    if (blk.dim != 3) continue;
    const auto git = entity_groups.find({3, blk.entity});
    const std::vector<int> groups = git != entity_groups.end() ? git->second : std::vector<int>{};
    const std::string bname =
        groups.empty() ? fmt::format("volume_{}", blk.entity) : group_name(3, groups.front());
    auto [bit, inserted] =
        block_of_name.emplace(bname, static_cast<std::int32_t>(mesh.block_names.size()));
    if (inserted) mesh.block_names.push_back(bname);
    for (std::size_t e = 0; e < blk.tags.size(); ++e) {
      Hex20Nodes conn{};
      for (std::size_t k = 0; k < 20; ++k)
        conn[k] =
            node_of(blk.nodes[e * 20 + static_cast<std::size_t>(kGmshHex20Order[k])], blk.line);
      for (std::size_t g = 1; g < groups.size(); ++g)
        mesh.element_sets[group_name(3, groups[g])].push_back(
            static_cast<std::int32_t>(hexes.size()));
      hexes.push_back(conn);
      mesh.element_ids.push_back(blk.tags[e]);
      mesh.element_block.push_back(bit->second);
    }
  }
  if (hexes.empty())
    throw std::runtime_error(fmt::format(
        "{}: no 20-node hexahedra (type 17) found; mesh the volume with second-order hexahedra",
        source_name));

  // Drop nodes that no hexahedron uses, keeping file order.
  std::vector<std::int32_t> new_index(node_tags.size(), -1);
  for (const auto& h : hexes)
    for (auto n : h) new_index[static_cast<std::size_t>(n)] = 0;
  for (std::size_t i = 0; i < new_index.size(); ++i) {
    if (new_index[i] < 0) continue;
    new_index[i] = static_cast<std::int32_t>(mesh.nodes.size());
    mesh.nodes.push_back(node_coords[i]);
    mesh.node_ids.push_back(node_tags[i]);
  }
  for (auto& h : hexes)
    for (auto& n : h) n = new_index[static_cast<std::size_t>(n)];
  mesh.elements = std::move(hexes);

  // Hexahedron faces by their sorted corner nodes.
  std::map<std::array<std::int32_t, 4>, FaceRef> faces;
  for (std::size_t e = 0; e < mesh.elements.size(); ++e)
    for (int f = 0; f < 6; ++f) {
      const auto& fn = kHex20FaceNodes[static_cast<std::size_t>(f)];
      const auto& c = mesh.elements[e];
      faces[sorted4(c[static_cast<std::size_t>(fn[0])], c[static_cast<std::size_t>(fn[1])],
                    c[static_cast<std::size_t>(fn[2])], c[static_cast<std::size_t>(fn[3])])] = {
          static_cast<std::int32_t>(e), static_cast<std::int8_t>(f)};
    }

  std::map<std::string, std::set<std::int32_t>> node_sets;
  for (const RawElementBlock& blk : blocks) {
    if (blk.dim == 3) continue;
    const auto git = entity_groups.find({blk.dim, blk.entity});
    if (git == entity_groups.end() || git->second.empty()) continue;  // not in a physical group
    const int nn = gmsh_nodes_per_element(blk.type);
    const bool quad = blk.type == 3 || blk.type == 16 || blk.type == 10;
    if (blk.dim == 2 && !quad)
      throw std::runtime_error(fmt::format(
          "{}:{}: surface elements of Gmsh type {} in a physical surface cannot be faces of "
          "hexahedra; recombine the surface mesh into quadrangles",
          source_name, blk.line, blk.type));
    for (int g : git->second) {
      const std::string gname = group_name(blk.dim, g);
      auto& nodes = node_sets[gname];
      for (std::size_t e = 0; e < blk.tags.size(); ++e) {
        std::array<std::int32_t, 4> corners{};
        for (int a = 0; a < nn; ++a) {
          const std::int32_t n =
              new_index[static_cast<std::size_t>(node_of(blk.nodes[e * nn + a], blk.line))];
          if (n < 0) {
            if (blk.dim == 2)
              throw std::runtime_error(
                  fmt::format("{}:{}: surface element {} (physical group '{}') uses a node of no "
                              "hexahedron; it is not on the volume mesh",
                              source_name, blk.line, blk.tags[e], gname));
            continue;  // a point or curve node outside the volume mesh
          }
          nodes.insert(n);
          if (a < 4) corners[static_cast<std::size_t>(a)] = n;
        }
        if (blk.dim == 2) {
          const auto it = faces.find(sorted4(corners[0], corners[1], corners[2], corners[3]));
          if (it == faces.end())
            throw std::runtime_error(
                fmt::format("{}:{}: surface element {} (physical group '{}') is not a face of any "
                            "hexahedron; the surface and volume meshes do not conform",
                            source_name, blk.line, blk.tags[e], gname));
          mesh.face_sets[gname].push_back(it->second);
        }
      }
    }
  }
  for (auto& [name, set] : node_sets)
    if (!set.empty()) mesh.node_sets[name].assign(set.begin(), set.end());
  return mesh;
}

Mesh read_gmsh_msh(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in)
    throw std::runtime_error(
        fmt::format("{}: cannot open the Gmsh mesh (check the path)", path.string()));
  return parse_gmsh_msh(in, path.string());
}

void write_gmsh_msh(const Mesh& mesh, std::ostream& out) {
  const auto check = [](const std::string& n, const char* what) {
    if (n.empty() || n.find('"') != std::string::npos)
      throw std::invalid_argument(fmt::format(
          "gmsh export: {} name '{}' must be non-empty and without '\"'; rename it", what, n));
  };
  for (const auto& b : mesh.block_names) check(b, "block");
  for (const auto& [n, s] : mesh.face_sets) check(n, "face set");
  if (mesh.element_block.size() != mesh.elements.size())
    throw std::invalid_argument("gmsh export: element_block must have one entry per element");

  const auto nb = mesh.block_names.size(), ns = mesh.face_sets.size();
  out << "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$PhysicalNames\n" << nb + ns << "\n";
  for (std::size_t b = 0; b < nb; ++b)
    out << "3 " << b + 1 << " \"" << mesh.block_names[b] << "\"\n";
  {
    std::size_t s = 0;
    for (const auto& [name, set] : mesh.face_sets) out << "2 " << ++s << " \"" << name << "\"\n";
  }
  out << "$EndPhysicalNames\n";

  // Bounding boxes of the entities.
  const auto bbox = [&](const auto& node_ids) {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(0.0), hi = lo;
    bool first = true;
    for (auto n : node_ids) {
      const auto& x = mesh.nodes[static_cast<std::size_t>(n)];
      lo = first ? x : Eigen::Vector3d(lo.cwiseMin(x));
      hi = first ? x : Eigen::Vector3d(hi.cwiseMax(x));
      first = false;
    }
    return fmt::format("{} {} {} {} {} {}", lo.x(), lo.y(), lo.z(), hi.x(), hi.y(), hi.z());
  };
  std::vector<std::vector<std::int32_t>> block_nodes(nb);
  for (std::size_t e = 0; e < mesh.elements.size(); ++e)
    for (auto n : mesh.elements[e])
      block_nodes[static_cast<std::size_t>(mesh.element_block[e])].push_back(n);
  out << "$Entities\n0 0 " << ns << " " << nb << "\n";
  {
    std::size_t s = 0;
    for (const auto& [name, set] : mesh.face_sets) {
      std::vector<std::int32_t> ids;
      for (const FaceRef& f : set)
        for (int a : kHex20FaceNodes[static_cast<std::size_t>(f.face)])
          ids.push_back(
              mesh.elements[static_cast<std::size_t>(f.element)][static_cast<std::size_t>(a)]);
      ++s;
      out << s << " " << bbox(ids) << " 1 " << s << " 0\n";
    }
  }
  for (std::size_t b = 0; b < nb; ++b)
    out << b + 1 << " " << bbox(block_nodes[b]) << " 1 " << b + 1 << " 0\n";
  out << "$EndEntities\n";

  // Tags: the mesh's own ids (Mesh::node_ids / element_ids, index + 1 where
  // empty); the face quads follow the largest element id.
  const auto nn = mesh.nodes.size();
  std::int64_t node_lo = nn ? node_id(mesh, 0) : 1, node_hi = node_lo;
  for (std::size_t i = 0; i < nn; ++i) {
    node_lo = std::min(node_lo, node_id(mesh, static_cast<std::int64_t>(i)));
    node_hi = std::max(node_hi, node_id(mesh, static_cast<std::int64_t>(i)));
  }
  std::int64_t elem_lo = mesh.elements.empty() ? 1 : element_id(mesh, 0), elem_hi = elem_lo;
  for (std::size_t e = 0; e < mesh.elements.size(); ++e) {
    elem_lo = std::min(elem_lo, element_id(mesh, static_cast<std::int64_t>(e)));
    elem_hi = std::max(elem_hi, element_id(mesh, static_cast<std::int64_t>(e)));
  }
  out << "$Nodes\n1 " << nn << " " << node_lo << " " << node_hi << "\n3 1 0 " << nn << "\n";
  for (std::size_t i = 0; i < nn; ++i) out << node_id(mesh, static_cast<std::int64_t>(i)) << "\n";
  for (const auto& x : mesh.nodes) out << fmt::format("{} {} {}\n", x.x(), x.y(), x.z());
  out << "$EndNodes\n";

  std::size_t nfaces = 0;
  for (const auto& [name, set] : mesh.face_sets) nfaces += set.size();
  const std::size_t ntotal = mesh.elements.size() + nfaces;
  out << "$Elements\n"
      << nb + ns << " " << ntotal << " " << std::min<std::int64_t>(elem_lo, elem_hi + 1) << " "
      << elem_hi + static_cast<std::int64_t>(nfaces) << "\n";
  std::int64_t tag = elem_hi;
  {
    std::size_t s = 0;
    for (const auto& [name, set] : mesh.face_sets) {
      out << "2 " << ++s << " 16 " << set.size() << "\n";
      for (const FaceRef& f : set) {
        out << ++tag;
        for (int a : kHex20FaceNodes[static_cast<std::size_t>(f.face)])
          out << " "
              << node_id(mesh, mesh.elements[static_cast<std::size_t>(f.element)]
                                            [static_cast<std::size_t>(a)]);
        out << "\n";
      }
    }
  }
  for (std::size_t b = 0; b < nb; ++b) {
    const auto count = static_cast<std::size_t>(std::count(
        mesh.element_block.begin(), mesh.element_block.end(), static_cast<std::int32_t>(b)));
    out << "3 " << b + 1 << " 17 " << count << "\n";
    for (std::size_t e = 0; e < mesh.elements.size(); ++e) {
      if (mesh.element_block[e] != static_cast<std::int32_t>(b)) continue;
      std::array<std::int32_t, 20> gmsh{};
      for (std::size_t k = 0; k < 20; ++k)
        gmsh[static_cast<std::size_t>(kGmshHex20Order[k])] = mesh.elements[e][k];
      out << element_id(mesh, static_cast<std::int64_t>(e));
      for (auto n : gmsh) out << " " << node_id(mesh, n);
      out << "\n";
    }
  }
  out << "$EndElements\n";
  if (!out) throw std::runtime_error("gmsh export: write error");
}

void write_gmsh_msh(const Mesh& mesh, const std::filesystem::path& path) {
  std::ofstream out(path);
  if (!out)
    throw std::runtime_error(
        fmt::format("{}: cannot open for writing (check the directory exists)", path.string()));
  write_gmsh_msh(mesh, out);
  out.close();
  if (!out) throw std::runtime_error(fmt::format("{}: write error", path.string()));
}

}  // namespace trackbed::continuum
