#pragma once
/// \file
/// Finding mesh entities by coordinates: the node nearest a point (within a
/// tolerance) and the element and natural coordinates of a point. The point
/// location is Model::locate() (Newton on the hex20 map, the one the app's
/// probes and observation points use); locate_point() adds the error a user
/// needs when the point lies outside the mesh.

#include "trackbed/continuum/mesh.hpp"
#include "trackbed/continuum/model.hpp"

#include <Eigen/Core>

#include <cstdint>

namespace trackbed::continuum {

/// A node found by its coordinates.
struct NearestNode {
  std::int32_t node = -1;  ///< node index (node_id() gives the user's id)
  double distance = 0.0;   ///< Euclidean distance from the point [m], >= 0
};

/// The node nearest to point x [m] (the lowest index among equally near ones).
/// Throws std::invalid_argument if the mesh has no nodes or the nearest node
/// lies farther than `tolerance` [m] (>= 0), naming the point, the nearest
/// node's id and its distance. A scan of every node: O(nodes) per call.
[[nodiscard]] NearestNode nearest_node(const Mesh& mesh, const Eigen::Vector3d& x,
                                       double tolerance);

/// Where a point lies in the mesh.
struct PointLocation {
  std::int32_t element = -1;                          ///< element index
  Eigen::Vector3d natural = Eigen::Vector3d::Zero();  ///< (xi, eta, zeta), each in [-1, 1]
};

/// The element containing point x [m] and x's natural coordinates in it, by
/// Model::locate() (the first element in mesh order whose inverse map converges
/// inside it, so a point on a shared face gets the lower-numbered element).
/// Throws std::invalid_argument naming the point and the nearest node (id,
/// distance) if no element contains it.
[[nodiscard]] PointLocation locate_point(const Model& model, const Eigen::Vector3d& x);

/// The displacement [m] at a located point: the hex20 shape functions at its
/// natural coordinates times its element's nodal displacements, u holding 3
/// entries per node [m] in the Model's dof order. Model::probe()'s
/// interpolation without its stress recovery: cheap enough to sample points
/// every time-series row. Throws std::invalid_argument if the element is not
/// one of the mesh's or u is shorter than 3 x nodes.
[[nodiscard]] Eigen::Vector3d displacement_at(const Mesh& mesh, const PointLocation& point,
                                              const Eigen::VectorXd& u);

}  // namespace trackbed::continuum
