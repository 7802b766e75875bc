#include "trackbed/continuum/mesh_lookup.hpp"

#include "trackbed/continuum/hex20.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <stdexcept>

namespace trackbed::continuum {

namespace {
NearestNode scan(const Mesh& mesh, const Eigen::Vector3d& x) {
  NearestNode best{-1, std::numeric_limits<double>::infinity()};
  for (std::size_t n = 0; n < mesh.nodes.size(); ++n) {
    const double d2 = (mesh.nodes[n] - x).squaredNorm();
    if (d2 < best.distance) {
      best.distance = d2;
      best.node = static_cast<std::int32_t>(n);
    }
  }
  best.distance = std::sqrt(best.distance);
  return best;
}
}  // namespace

NearestNode nearest_node(const Mesh& mesh, const Eigen::Vector3d& x, double tolerance) {
  if (!(tolerance >= 0.0))
    throw std::invalid_argument(
        fmt::format("nearest_node: tolerance {} m must be >= 0; give a distance", tolerance));
  if (mesh.nodes.empty()) throw std::invalid_argument("nearest_node: the mesh has no nodes");
  const NearestNode best = scan(mesh, x);
  if (!(best.distance <= tolerance))
    throw std::invalid_argument(fmt::format(
        "no node lies within {} m of the point ({}, {}, {}) m: the nearest, node {}, is {} m "
        "away; check the point or widen the tolerance",
        tolerance, x[0], x[1], x[2], node_id(mesh, best.node), best.distance));
  return best;
}

Eigen::Vector3d displacement_at(const Mesh& mesh, const PointLocation& point,
                                const Eigen::VectorXd& u) {
  if (point.element < 0 || static_cast<std::size_t>(point.element) >= mesh.elements.size())
    throw std::invalid_argument(fmt::format(
        "displacement_at: element index {} is not one of the mesh's {} elements; locate the "
        "point first (locate_point)",
        point.element, mesh.elements.size()));
  if (u.size() < 3 * static_cast<Eigen::Index>(mesh.nodes.size()))
    throw std::invalid_argument(
        fmt::format("displacement_at: u has {} entries, the mesh's {} nodes need {}", u.size(),
                    mesh.nodes.size(), 3 * mesh.nodes.size()));
  const auto n = hex20::shape(point.natural.x(), point.natural.y(), point.natural.z());
  const auto& el = mesh.elements[static_cast<std::size_t>(point.element)];
  Eigen::Vector3d d;
  for (int c = 0; c < 3; ++c) {
    double s = 0.0;
    for (std::size_t k = 0; k < 20; ++k) s += n[k] * u[3 * el[k] + c];
    d[c] = s;
  }
  return d;
}

PointLocation locate_point(const Model& model, const Eigen::Vector3d& x) {
  const auto loc = model.locate(x);
  if (!loc) {
    const Mesh& mesh = model.mesh();
    const NearestNode near = scan(mesh, x);
    throw std::invalid_argument(fmt::format(
        "the point ({}, {}, {}) m lies in no element of the mesh (the nearest node, {}, is {} m "
        "away); give a point inside the mesh",
        x[0], x[1], x[2], near.node >= 0 ? node_id(mesh, near.node) : -1, near.distance));
  }
  return {loc->first, loc->second};
}

}  // namespace trackbed::continuum
