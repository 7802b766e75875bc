#pragma once
/// \file
/// The FE face set as every rank of a decomposed DEM sees it, with the FE on rank 0
/// (issue 22; docs/notes/mpi.md, "The coupling over ranks"): a continuum::CoupledSurface
/// that on rank 0 forwards to the FE's own surface and on the other ranks mirrors it.
///  - Construction (collective) broadcasts rank 0's faces, mesh node numbers and
///    reference positions to every rank.
///  - displacements() and velocities() (collective) read the FE state on rank 0 and
///    broadcast it: every rank's FeSurfaceBoundary then moves its faces to the same
///    bits before the next DEM sub-steps.
///  - set_nodal_forces() (collective) gathers every rank's nodal forces (those of its
///    own spheres' contacts) onto rank 0 and adds them there in rank order, starting
///    from rank 0's (deterministic for a given rank count; MPI_Reduce's order is the
///    implementation's), then passes the sum to the FE's surface.
/// Every rank must make the same calls in the same order (each rank's FeSurfaceBoundary
/// and SubcyclingDriver do).

#include <mpi.h>

#include <Eigen/Core>

#include <cstdint>
#include <span>
#include <vector>

#include "trackbed/continuum/coupled_surface.hpp"

namespace trackbed::coupling_mpi {

/// The FE face set on every rank, the FE on rank 0 (see the file comment).
class RankSurface final : public continuum::CoupledSurface {
 public:
  /// Over `comm` (duplicated; collective). `fe_surface`: on rank 0 the FE's surface
  /// (kept by reference; it must outlive this object), on the others ignored (may be
  /// null). Throws std::invalid_argument on every rank if rank 0 passes null.
  RankSurface(MPI_Comm comm, continuum::CoupledSurface* fe_surface);
  ~RankSurface() override;
  RankSurface(const RankSurface&) = delete;
  RankSurface& operator=(const RankSurface&) = delete;

  [[nodiscard]] std::span<const continuum::SurfaceFace> faces() const override { return faces_; }
  [[nodiscard]] std::size_t node_count() const override { return mesh_nodes_.size(); }
  [[nodiscard]] std::span<const std::int32_t> mesh_nodes() const override { return mesh_nodes_; }
  /// Rank 0's reference coordinates [m] (local: broadcast at construction).
  void reference_positions(std::span<Eigen::Vector3d> out) const override;
  /// Rank 0's displacements [m], broadcast (collective).
  void displacements(std::span<Eigen::Vector3d> out) const override;
  /// Rank 0's velocities [m/s], broadcast (collective).
  void velocities(std::span<Eigen::Vector3d> out) const override;
  /// The sum over the ranks of `force` [N] (each rank's own spheres' share), added in
  /// rank order on rank 0 and passed to the FE's surface (collective).
  void set_nodal_forces(std::span<const Eigen::Vector3d> force) override;
  /// As set_nodal_forces, for CoupledSurface::restore_nodal_forces (collective).
  void restore_nodal_forces(std::span<const Eigen::Vector3d> force) override;

  /// This rank.
  [[nodiscard]] int rank() const { return rank_; }
  /// The last nodal forces set on the FE [N] (the sum; on rank 0 only, empty elsewhere).
  [[nodiscard]] std::span<const Eigen::Vector3d> summed_nodal_forces() const { return sum_; }

 private:
  // Rank 0's `read` of the FE surface, broadcast into `out`.
  void broadcast_state(std::span<Eigen::Vector3d> out, bool velocities) const;
  // The sum over the ranks of `force` into sum_ on rank 0.
  void sum_onto_rank0(std::span<const Eigen::Vector3d> force);

  MPI_Comm comm_ = MPI_COMM_NULL;
  int rank_ = 0, ranks_ = 1;
  continuum::CoupledSurface* fe_ = nullptr;  // rank 0 only
  std::vector<continuum::SurfaceFace> faces_;
  std::vector<std::int32_t> mesh_nodes_;
  std::vector<Eigen::Vector3d> reference_;
  std::vector<double> gathered_;      // rank 0: every rank's forces, rank after rank
  std::vector<Eigen::Vector3d> sum_;  // rank 0: their sum
};

}  // namespace trackbed::coupling_mpi
