#pragma once
/// \file
/// CoupledSurface (coupled_surface.hpp) of a face set of the dynamic solver: the
/// ballast–embankment interface of DESIGN.md §5 seen from the FE side. Motion is
/// read from the Newmark solver's current state; forces go into its extra-force
/// vector, held constant over the next FE step.

#include "trackbed/continuum/coupled_surface.hpp"
#include "trackbed/continuum/newmark.hpp"

#include <string>
#include <vector>

namespace trackbed::continuum {

/// A face set of a Newmark-driven model as a CoupledSurface.
class FaceSetSurface final : public CoupledSurface {
 public:
  /// Surface of the faces of `face_set` (a name in mesh.face_sets) of the
  /// solver's model. The solver must outlive the surface. Throws
  /// std::invalid_argument if the set is absent or empty.
  FaceSetSurface(Newmark& solver, const std::string& face_set);
  /// Surface of an explicit list of faces.
  FaceSetSurface(Newmark& solver, std::vector<FaceRef> faces);

  [[nodiscard]] std::span<const SurfaceFace> faces() const override { return faces_; }
  [[nodiscard]] std::size_t node_count() const override { return nodes_.size(); }
  [[nodiscard]] std::span<const std::int32_t> mesh_nodes() const override { return nodes_; }
  void reference_positions(std::span<Eigen::Vector3d> out) const override;
  void displacements(std::span<Eigen::Vector3d> out) const override;
  void velocities(std::span<Eigen::Vector3d> out) const override;
  /// Replaces this surface's previous forces in the solver's extra force; other
  /// entries of the extra force are left alone. Throws std::invalid_argument on
  /// a size mismatch.
  void set_nodal_forces(std::span<const Eigen::Vector3d> force) override;
  /// Records `force` as this surface's contribution already in the solver's
  /// extra force (restored from a saved state); throws std::invalid_argument on
  /// a size mismatch.
  void restore_nodal_forces(std::span<const Eigen::Vector3d> force) override;

 private:
  Newmark& solver_;
  std::vector<SurfaceFace> faces_;
  std::vector<std::int32_t> nodes_;
  std::vector<Eigen::Vector3d> last_;  ///< forces last put in the extra force
};

}  // namespace trackbed::continuum
