#include "trackbed/continuum/mesh_generator.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace trackbed::continuum {
namespace {

/// Offsets of the 20 hex20 nodes in the doubled lattice (corners at 0 or 2,
/// mid-edge nodes at 1 along their edge), in the order of mesh.hpp.
constexpr std::array<std::array<int, 3>, 20> kDoubledOffsets{{
    {0, 0, 0}, {2, 0, 0}, {2, 2, 0}, {0, 2, 0}, {0, 0, 2}, {2, 0, 2}, {2, 2, 2},
    {0, 2, 2}, {1, 0, 0}, {2, 1, 0}, {1, 2, 0}, {0, 1, 0}, {1, 0, 2}, {2, 1, 2},
    {1, 2, 2}, {0, 1, 2}, {0, 0, 1}, {2, 0, 1}, {2, 2, 1}, {0, 2, 1},
}};

/// One structured cell: its lower doubled-lattice corner (2i, 2j, 2k) and block.
struct Cell {
  int i, j, k;
  std::int32_t block;
};

/// A structured lattice of nx x ny x nz cells (some possibly absent) in
/// doubled indices; turns the present cells into a Mesh with shared nodes.
class DoubledLattice {
 public:
  DoubledLattice(int nx, int ny, int nz) : n_{2 * nx + 1, 2 * ny + 1, 2 * nz + 1} {
    id_.assign(static_cast<std::size_t>(n_[0]) * n_[1] * n_[2], -1);
  }

  /// Builds nodes (numbered with x fastest, then y, then z) and connectivity.
  /// position(I, J, K) gives the coordinates of a doubled-lattice point.
  void build(const std::vector<Cell>& cells,
             const std::function<Eigen::Vector3d(int, int, int)>& position, Mesh& mesh) {
    for (const Cell& c : cells) {
      for (const auto& o : kDoubledOffsets)
        id_[index(2 * c.i + o[0], 2 * c.j + o[1], 2 * c.k + o[2])] = 0;
    }
    std::int32_t next = 0;
    for (int K = 0; K < n_[2]; ++K) {
      for (int J = 0; J < n_[1]; ++J) {
        for (int I = 0; I < n_[0]; ++I) {
          std::int32_t& v = id_[index(I, J, K)];
          if (v < 0) continue;
          v = next++;
          mesh.nodes.push_back(position(I, J, K));
        }
      }
    }
    mesh.elements.reserve(cells.size());
    mesh.element_block.reserve(cells.size());
    for (const Cell& c : cells) {
      Hex20Nodes e{};
      for (int a = 0; a < 20; ++a) {
        const auto& o = kDoubledOffsets[static_cast<std::size_t>(a)];
        e[static_cast<std::size_t>(a)] = id_[index(2 * c.i + o[0], 2 * c.j + o[1], 2 * c.k + o[2])];
      }
      mesh.elements.push_back(e);
      mesh.element_block.push_back(c.block);
    }
  }

  /// Mesh node at doubled-lattice point (I, J, K), or -1 if unused.
  [[nodiscard]] std::int32_t node(int I, int J, int K) const { return id_[index(I, J, K)]; }
  /// Number of doubled-lattice points along axis a.
  [[nodiscard]] int extent(int a) const { return n_[static_cast<std::size_t>(a)]; }

  /// Collects, in lattice order, the used points for which pred(I, J, K) holds.
  [[nodiscard]] std::vector<std::int32_t> select(
      const std::function<bool(int, int, int)>& pred) const {
    std::vector<std::int32_t> out;
    for (int K = 0; K < n_[2]; ++K)
      for (int J = 0; J < n_[1]; ++J)
        for (int I = 0; I < n_[0]; ++I)
          if (node(I, J, K) >= 0 && pred(I, J, K)) out.push_back(node(I, J, K));
    return out;
  }

 private:
  [[nodiscard]] std::size_t index(int I, int J, int K) const {
    return (static_cast<std::size_t>(K) * static_cast<std::size_t>(n_[1]) +
            static_cast<std::size_t>(J)) *
               static_cast<std::size_t>(n_[0]) +
           static_cast<std::size_t>(I);
  }
  std::array<int, 3> n_;
  std::vector<std::int32_t> id_;
};

void require_positive(double v, const char* what) {
  if (!(v > 0.0))
    throw std::invalid_argument(fmt::format(
        "mesh generator: {} = {} must be > 0 (give a positive size in metres)", what, v));
}
void require_count(int v, const char* what) {
  if (v < 1)
    throw std::invalid_argument(
        fmt::format("mesh generator: {} = {} must be >= 1 (give at least one element)", what, v));
}

/// Face sets from the cells: every cell for which on(cell) holds contributes
/// its local face `face`.
std::vector<FaceRef> faces_where(const std::vector<Cell>& cells, int face,
                                 const std::function<bool(const Cell&)>& on) {
  std::vector<FaceRef> out;
  for (std::size_t e = 0; e < cells.size(); ++e)
    if (on(cells[e])) out.push_back({static_cast<std::int32_t>(e), static_cast<std::int8_t>(face)});
  return out;
}

}  // namespace

Mesh make_box_mesh(const BoxMeshSpec& spec) {
  require_positive(spec.lengths.x(), "BoxMeshSpec::lengths.x");
  require_positive(spec.lengths.y(), "BoxMeshSpec::lengths.y");
  require_positive(spec.lengths.z(), "BoxMeshSpec::lengths.z");
  require_count(spec.nx, "BoxMeshSpec::nx");
  require_count(spec.ny, "BoxMeshSpec::ny");
  require_count(spec.nz, "BoxMeshSpec::nz");
  if (spec.block_name.empty())
    throw std::invalid_argument(
        "mesh generator: BoxMeshSpec::block_name is empty (name the block)");

  Mesh mesh;
  mesh.block_names = {spec.block_name};
  std::vector<Cell> cells;
  cells.reserve(static_cast<std::size_t>(spec.nx) * spec.ny * spec.nz);
  for (int k = 0; k < spec.nz; ++k)
    for (int j = 0; j < spec.ny; ++j)
      for (int i = 0; i < spec.nx; ++i) cells.push_back({i, j, k, 0});

  DoubledLattice lattice(spec.nx, spec.ny, spec.nz);
  const std::array<int, 3> n{spec.nx, spec.ny, spec.nz};
  lattice.build(
      cells,
      [&](int I, int J, int K) {
        const std::array<int, 3> idx{I, J, K};
        Eigen::Vector3d x;
        for (int a = 0; a < 3; ++a)
          x[a] = spec.origin[a] + spec.lengths[a] * (0.5 * idx[static_cast<std::size_t>(a)]) /
                                      n[static_cast<std::size_t>(a)];
        return x;
      },
      mesh);

  const int IX = lattice.extent(0) - 1, IY = lattice.extent(1) - 1, IZ = lattice.extent(2) - 1;
  mesh.node_sets["x_min"] = lattice.select([](int I, int, int) { return I == 0; });
  mesh.node_sets["x_max"] = lattice.select([IX](int I, int, int) { return I == IX; });
  mesh.node_sets["y_min"] = lattice.select([](int, int J, int) { return J == 0; });
  mesh.node_sets["y_max"] = lattice.select([IY](int, int J, int) { return J == IY; });
  mesh.node_sets["z_min"] = lattice.select([](int, int, int K) { return K == 0; });
  mesh.node_sets["z_max"] = lattice.select([IZ](int, int, int K) { return K == IZ; });

  mesh.face_sets["x_min"] = faces_where(cells, 5, [](const Cell& c) { return c.i == 0; });
  mesh.face_sets["x_max"] =
      faces_where(cells, 3, [&](const Cell& c) { return c.i == spec.nx - 1; });
  mesh.face_sets["y_min"] = faces_where(cells, 2, [](const Cell& c) { return c.j == 0; });
  mesh.face_sets["y_max"] =
      faces_where(cells, 4, [&](const Cell& c) { return c.j == spec.ny - 1; });
  mesh.face_sets["z_min"] = faces_where(cells, 0, [](const Cell& c) { return c.k == 0; });
  mesh.face_sets["z_max"] =
      faces_where(cells, 1, [&](const Cell& c) { return c.k == spec.nz - 1; });
  return mesh;
}

Mesh make_track_substructure_mesh(const TrackSubstructureSpec& spec) {
  require_positive(spec.foundation_length, "TrackSubstructureSpec::foundation_length");
  require_positive(spec.foundation_height, "TrackSubstructureSpec::foundation_height");
  require_positive(spec.embankment_bottom, "TrackSubstructureSpec::embankment_bottom");
  require_positive(spec.embankment_top, "TrackSubstructureSpec::embankment_top");
  require_positive(spec.embankment_height, "TrackSubstructureSpec::embankment_height");
  require_positive(spec.slice_width, "TrackSubstructureSpec::slice_width");
  require_count(spec.nx_side, "TrackSubstructureSpec::nx_side");
  require_count(spec.nx_embankment, "TrackSubstructureSpec::nx_embankment");
  require_count(spec.ny, "TrackSubstructureSpec::ny");
  require_count(spec.nz_foundation, "TrackSubstructureSpec::nz_foundation");
  require_count(spec.nz_embankment, "TrackSubstructureSpec::nz_embankment");
  if (spec.embankment_top > spec.embankment_bottom)
    throw std::invalid_argument(fmt::format(
        "mesh generator: TrackSubstructureSpec::embankment_top = {} exceeds embankment_bottom = {} "
        "(the embankment is a trapezoid narrowing upwards; swap or correct the widths)",
        spec.embankment_top, spec.embankment_bottom));
  if (!(spec.embankment_bottom < spec.foundation_length))
    throw std::invalid_argument(fmt::format(
        "mesh generator: TrackSubstructureSpec::embankment_bottom = {} must be smaller than "
        "foundation_length = {} (the embankment stands on the foundation with free toes beside it)",
        spec.embankment_bottom, spec.foundation_length));

  if (spec.half && spec.nx_embankment % 2 != 0)
    throw std::invalid_argument(fmt::format(
        "mesh generator: TrackSubstructureSpec::nx_embankment = {} is odd; a half cross-section "
        "(half = true) ends at the centre line, between two of its columns: give an even count",
        spec.nx_embankment));
  // The half mesh keeps the columns left of the centre line: i < ns + ne / 2.
  const int ns = spec.nx_side, ne = spec.nx_embankment;
  const int nx = spec.half ? ns + ne / 2 : 2 * ns + ne;
  const int nzf = spec.nz_foundation, nze = spec.nz_embankment, nz = nzf + nze;
  const double L = spec.foundation_length, b = spec.embankment_bottom, t = spec.embankment_top;
  const double hf = spec.foundation_height, he = spec.embankment_height;
  const double x0 = 0.5 * (L - b);  // left toe of the embankment

  Mesh mesh;
  mesh.block_names = {"foundation", "embankment"};
  std::vector<Cell> cells;
  for (int k = 0; k < nzf; ++k)
    for (int j = 0; j < spec.ny; ++j)
      for (int i = 0; i < nx; ++i) cells.push_back({i, j, k, 0});
  for (int k = nzf; k < nz; ++k)
    for (int j = 0; j < spec.ny; ++j)
      for (int i = ns; i < std::min(ns + ne, nx); ++i) cells.push_back({i, j, k, 1});

  // x of a doubled column index I in the foundation (piecewise uniform).
  const auto foundation_x = [&](int I) {
    const double c = 0.5 * I;  // column coordinate in element units
    if (c <= ns) return x0 * c / ns;
    if (c <= ns + ne) return x0 + b * (c - ns) / ne;
    return x0 + b + x0 * (c - ns - ne) / ns;
  };
  DoubledLattice lattice(nx, spec.ny, nz);
  lattice.build(
      cells,
      [&](int I, int J, int K) {
        const double y = spec.slice_width * (0.5 * J) / spec.ny;
        const double kk = 0.5 * K;
        if (kk <= nzf) return Eigen::Vector3d(foundation_x(I), y, hf * kk / nzf);
        // Embankment (eq. of TrackSubstructureSpec): width shrinks linearly with s.
        const double s = (kk - nzf) / nze;
        const double left = x0 + 0.5 * s * (b - t), width = b - s * (b - t);
        const double x = left + width * (0.5 * I - ns) / ne;
        return Eigen::Vector3d(x, y, hf + he * s);
      },
      mesh);
  // The interface layer K = 2 nzf is produced by the foundation branch; the
  // embankment branch at s = 0 gives the same x (x0 + b (c - ns)/ne), so the
  // two blocks share these nodes exactly.

  const int IX = 2 * nx, IY = 2 * spec.ny, KF = 2 * nzf, KT = 2 * nz;
  mesh.node_sets["x_min"] = lattice.select([](int I, int, int) { return I == 0; });
  mesh.node_sets["x_max"] = lattice.select([IX](int I, int, int) { return I == IX; });
  mesh.node_sets["y_min"] = lattice.select([](int, int J, int) { return J == 0; });
  mesh.node_sets["y_max"] = lattice.select([IY](int, int J, int) { return J == IY; });
  mesh.node_sets["bottom"] = lattice.select([](int, int, int K) { return K == 0; });
  mesh.node_sets["interface"] = lattice.select([&](int I, int, int K) {
    return K == KF && I >= 2 * ns && I <= std::min(2 * (ns + ne), IX);
  });
  mesh.node_sets["embankment_top"] = lattice.select([KT](int, int, int K) { return K == KT; });

  mesh.face_sets["embankment_top"] =
      faces_where(cells, 1, [&](const Cell& c) { return c.block == 1 && c.k == nz - 1; });
  // Everything a ballast stone can reach from above: the embankment top, its
  // two slopes and the foundation top beside them (the track model's DEM
  // boundary with free shoulders).
  mesh.face_sets["embankment_slopes"] =
      faces_where(cells, 5, [&](const Cell& c) { return c.block == 1 && c.i == ns; });
  if (!spec.half)
    for (const FaceRef f :
         faces_where(cells, 3, [&](const Cell& c) { return c.block == 1 && c.i == ns + ne - 1; }))
      mesh.face_sets["embankment_slopes"].push_back(f);
  mesh.face_sets["foundation_top"] = faces_where(cells, 1, [&](const Cell& c) {
    return c.block == 0 && c.k == nzf - 1 && (c.i < ns || c.i >= ns + ne);
  });
  auto& support = mesh.face_sets["ballast_support"];
  for (const char* part : {"embankment_top", "embankment_slopes", "foundation_top"})
    support.insert(support.end(), mesh.face_sets[part].begin(), mesh.face_sets[part].end());
  mesh.face_sets["x_min"] = faces_where(cells, 5, [](const Cell& c) { return c.i == 0; });
  mesh.face_sets["x_max"] = faces_where(cells, 3, [&](const Cell& c) { return c.i == nx - 1; });
  mesh.face_sets["y_min"] = faces_where(cells, 2, [](const Cell& c) { return c.j == 0; });
  mesh.face_sets["y_max"] =
      faces_where(cells, 4, [&](const Cell& c) { return c.j == spec.ny - 1; });
  mesh.face_sets["bottom"] = faces_where(cells, 0, [](const Cell& c) { return c.k == 0; });
  return mesh;
}

}  // namespace trackbed::continuum
