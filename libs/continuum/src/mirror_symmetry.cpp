#include "trackbed/continuum/mirror_symmetry.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <unordered_map>

namespace trackbed::continuum {

namespace {

/// Nodes by their coordinates quantised to cells of the tolerance: a point's
/// match lies in its own cell or a neighbouring one.
class NodeLookup {
 public:
  NodeLookup(const std::vector<Eigen::Vector3d>& nodes, double tolerance)
      : nodes_(nodes), cell_(tolerance) {
    for (std::size_t i = 0; i < nodes.size(); ++i)
      cells_.emplace(key(cell_of(nodes[i])), static_cast<std::int32_t>(i));
  }
  /// The node within the tolerance of p (the nearest), or -1.
  [[nodiscard]] std::int32_t find(const Eigen::Vector3d& p) const {
    const std::array<long long, 3> c = cell_of(p);
    std::int32_t best = -1;
    double best_d = cell_;
    for (long long dx = -1; dx <= 1; ++dx)
      for (long long dy = -1; dy <= 1; ++dy)
        for (long long dz = -1; dz <= 1; ++dz) {
          const auto [lo, hi] = cells_.equal_range(key({c[0] + dx, c[1] + dy, c[2] + dz}));
          for (auto it = lo; it != hi; ++it) {
            const double d = (nodes_[static_cast<std::size_t>(it->second)] - p).norm();
            if (d <= best_d) {
              best_d = d;
              best = it->second;
            }
          }
        }
    return best;
  }

 private:
  [[nodiscard]] std::array<long long, 3> cell_of(const Eigen::Vector3d& p) const {
    return {std::llround(std::floor(p.x() / cell_)), std::llround(std::floor(p.y() / cell_)),
            std::llround(std::floor(p.z() / cell_))};
  }
  static std::size_t key(const std::array<long long, 3>& c) {
    std::size_t h = 1469598103934665603ULL;
    for (const long long v : c) h = (h ^ static_cast<std::size_t>(v)) * 1099511628211ULL;
    return h;
  }
  const std::vector<Eigen::Vector3d>& nodes_;
  double cell_;
  std::unordered_multimap<std::size_t, std::int32_t> cells_;
};

}  // namespace

std::vector<MirrorPlane> find_mirror_planes(const Mesh& mesh, double tolerance) {
  std::vector<MirrorPlane> planes;
  if (mesh.nodes.empty()) return planes;
  Eigen::Vector3d lo = mesh.nodes.front(), hi = lo;
  for (const auto& p : mesh.nodes) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double diagonal = (hi - lo).norm();
  const double tol = tolerance >= 0.0 ? tolerance : 1e-9 * diagonal;
  if (!(tol > 0.0)) return planes;  // a single point: nothing to split
  const NodeLookup lookup(mesh.nodes, tol);
  // Elements by their sorted node lists, for the image test.
  std::map<std::array<std::int32_t, 20>, std::int32_t> element_of;
  auto sorted = [](const Hex20Nodes& e) {
    std::array<std::int32_t, 20> s{};
    std::copy(e.begin(), e.end(), s.begin());
    std::sort(s.begin(), s.end());
    return s;
  };
  for (std::size_t e = 0; e < mesh.elements.size(); ++e)
    element_of.emplace(sorted(mesh.elements[e]), static_cast<std::int32_t>(e));
  for (int axis = 0; axis < 3; ++axis) {
    MirrorPlane plane;
    plane.axis = axis;
    plane.position = 0.5 * (lo[axis] + hi[axis]);
    plane.node_image.resize(mesh.nodes.size());
    bool ok = true;
    for (std::size_t i = 0; i < mesh.nodes.size() && ok; ++i) {
      Eigen::Vector3d p = mesh.nodes[i];
      p[axis] = 2.0 * plane.position - p[axis];
      const std::int32_t j = lookup.find(p);
      ok = j >= 0;
      plane.node_image[i] = j;
    }
    for (std::size_t i = 0; i < mesh.nodes.size() && ok; ++i)
      ok = plane.node_image[static_cast<std::size_t>(plane.node_image[i])] ==
           static_cast<std::int32_t>(i);
    for (std::size_t e = 0; e < mesh.elements.size() && ok; ++e) {
      Hex20Nodes image{};
      for (std::size_t a = 0; a < image.size(); ++a)
        image[a] = plane.node_image[static_cast<std::size_t>(mesh.elements[e][a])];
      const auto it = element_of.find(sorted(image));
      ok = it != element_of.end() &&
           (mesh.element_block.empty() ||
            mesh.element_block[static_cast<std::size_t>(it->second)] == mesh.element_block[e]);
    }
    if (ok) planes.push_back(std::move(plane));
  }
  return planes;
}

}  // namespace trackbed::continuum
