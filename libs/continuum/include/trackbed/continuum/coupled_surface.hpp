#pragma once
/// \file
/// The FE side of the ballast–embankment interface (DESIGN.md §5): a face set
/// whose nodes' motion another code (the DEM) can read and on whose nodes it
/// can put forces. trackbed::coupling uses only this interface of the FE code.

#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

namespace trackbed::continuum {

/// One 8-node quadrilateral face of a coupled surface.
struct SurfaceFace {
  /// Indices into the surface's node list, in 8-node-quad order: corners
  /// counter-clockwise seen from outside (dX/ds x dX/dt is the outward
  /// normal), then the mid-sides of edges 0-1, 1-2, 2-3, 3-0.
  std::array<std::int32_t, 8> nodes{};
  std::int32_t element = -1;    ///< mesh element the face belongs to
  std::int8_t local_face = -1;  ///< local face number of that hex20 (see mesh.hpp)
};

/// A face set of the FE model as seen from outside the FE code.
class CoupledSurface {
 public:
  virtual ~CoupledSurface();

  /// The faces; their node indices refer to this surface's own node list.
  [[nodiscard]] virtual std::span<const SurfaceFace> faces() const = 0;
  /// Number of distinct nodes of the surface.
  [[nodiscard]] virtual std::size_t node_count() const = 0;
  /// Mesh node index of each surface node (size node_count()).
  [[nodiscard]] virtual std::span<const std::int32_t> mesh_nodes() const = 0;
  /// Reference (undeformed) coordinates of the surface nodes [m].
  virtual void reference_positions(std::span<Eigen::Vector3d> out) const = 0;
  /// Current displacements of the surface nodes at the current FE time [m].
  virtual void displacements(std::span<Eigen::Vector3d> out) const = 0;
  /// Current velocities of the surface nodes at the current FE time [m/s].
  virtual void velocities(std::span<Eigen::Vector3d> out) const = 0;
  /// External nodal forces [N] on the surface nodes, held constant over the
  /// next FE step; replaces the previous set. Size node_count().
  virtual void set_nodal_forces(std::span<const Eigen::Vector3d> force) = 0;
  /// Declares `force` [N] as the nodal forces the FE side already carries from
  /// an earlier set_nodal_forces, without applying them again: after a restart
  /// the FE solver's restored state holds them, and the next set_nodal_forces
  /// must replace, not add to, them. Size node_count(). The default does
  /// nothing (for surfaces whose set_nodal_forces does not depend on the
  /// previous set).
  virtual void restore_nodal_forces(std::span<const Eigen::Vector3d> force);
};

}  // namespace trackbed::continuum
