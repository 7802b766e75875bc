// RankSurface: the FE face set mirrored on every rank, the forces summed onto rank 0.
#include "trackbed/coupling_mpi/rank_surface.hpp"

#include <fmt/format.h>

#include <stdexcept>
#include <type_traits>

namespace trackbed::coupling_mpi {

namespace {

static_assert(std::is_trivially_copyable_v<continuum::SurfaceFace>);

// Sends `v` (resized on the other ranks to rank 0's size) from rank 0 to all.
// (Eigen::Vector3d is three contiguous doubles, though not trivially copyable by the
// standard's rules.)
template <class T>
void broadcast_vector(MPI_Comm comm, int rank, std::vector<T>& v) {
  static_assert(std::is_trivially_copyable_v<T> || std::is_same_v<T, Eigen::Vector3d>);
  long long n = static_cast<long long>(v.size());
  MPI_Bcast(&n, 1, MPI_LONG_LONG, 0, comm);
  if (rank != 0) v.resize(static_cast<std::size_t>(n));
  const long long bytes = n * static_cast<long long>(sizeof(T));
  if (bytes > 2147483647LL)
    throw std::runtime_error(fmt::format(
        "RankSurface: {} bytes of the surface's description exceed MPI's int counts", bytes));
  MPI_Bcast(v.data(), static_cast<int>(bytes), MPI_BYTE, 0, comm);
}

}  // namespace

RankSurface::RankSurface(MPI_Comm comm, continuum::CoupledSurface* fe_surface) {
  MPI_Comm_dup(comm, &comm_);
  MPI_Comm_rank(comm_, &rank_);
  MPI_Comm_size(comm_, &ranks_);
  int have = rank_ != 0 || fe_surface != nullptr ? 1 : 0;
  MPI_Bcast(&have, 1, MPI_INT, 0, comm_);
  if (have == 0) {
    MPI_Comm_free(&comm_);
    throw std::invalid_argument(
        "RankSurface: rank 0 passed no FE surface; the FE runs on rank 0, which must pass "
        "its CoupledSurface (the other ranks may pass null)");
  }
  if (rank_ == 0) {
    fe_ = fe_surface;
    const auto f = fe_->faces();
    faces_.assign(f.begin(), f.end());
    const auto m = fe_->mesh_nodes();
    mesh_nodes_.assign(m.begin(), m.end());
    reference_.resize(fe_->node_count());
    fe_->reference_positions(reference_);
  }
  broadcast_vector(comm_, rank_, faces_);
  broadcast_vector(comm_, rank_, mesh_nodes_);
  broadcast_vector(comm_, rank_, reference_);
  if (reference_.size() != mesh_nodes_.size())
    throw std::logic_error("RankSurface: the FE surface gave a wrong number of reference nodes");
}

RankSurface::~RankSurface() {
  if (comm_ != MPI_COMM_NULL) MPI_Comm_free(&comm_);
}

void RankSurface::reference_positions(std::span<Eigen::Vector3d> out) const {
  std::copy(reference_.begin(), reference_.end(), out.begin());
}

void RankSurface::broadcast_state(std::span<Eigen::Vector3d> out, bool velocity) const {
  if (out.size() != node_count())
    throw std::invalid_argument(fmt::format(
        "RankSurface: the output holds {} nodes, the surface {}", out.size(), node_count()));
  if (rank_ == 0) {
    if (velocity)
      fe_->velocities(out);
    else
      fe_->displacements(out);
  }
  // Eigen::Vector3d is three contiguous doubles.
  MPI_Bcast(out.data()->data(), static_cast<int>(3 * out.size()), MPI_DOUBLE, 0, comm_);
}

void RankSurface::displacements(std::span<Eigen::Vector3d> out) const {
  broadcast_state(out, false);
}

void RankSurface::velocities(std::span<Eigen::Vector3d> out) const { broadcast_state(out, true); }

void RankSurface::sum_onto_rank0(std::span<const Eigen::Vector3d> force) {
  const std::size_t n = node_count();
  if (force.size() != n)
    throw std::invalid_argument(fmt::format(
        "RankSurface::set_nodal_forces: {} forces for {} surface nodes", force.size(), n));
  // A gather and the sum in rank order on rank 0 (not MPI_Reduce, whose order of
  // additions the implementation chooses): the same bits for a given rank count.
  if (rank_ == 0) gathered_.resize(3 * n * static_cast<std::size_t>(ranks_));
  MPI_Gather(force.data()->data(), static_cast<int>(3 * n), MPI_DOUBLE, gathered_.data(),
             static_cast<int>(3 * n), MPI_DOUBLE, 0, comm_);
  if (rank_ != 0) return;
  sum_.assign(force.begin(), force.end());
  for (int r = 1; r < ranks_; ++r) {
    const double* q = gathered_.data() + 3 * n * static_cast<std::size_t>(r);
    for (std::size_t i = 0; i < n; ++i)
      sum_[i] += Eigen::Vector3d(q[3 * i], q[3 * i + 1], q[3 * i + 2]);
  }
}

void RankSurface::set_nodal_forces(std::span<const Eigen::Vector3d> force) {
  sum_onto_rank0(force);
  if (rank_ == 0) fe_->set_nodal_forces(sum_);
}

void RankSurface::restore_nodal_forces(std::span<const Eigen::Vector3d> force) {
  sum_onto_rank0(force);
  if (rank_ == 0) fe_->restore_nodal_forces(sum_);
}

}  // namespace trackbed::coupling_mpi
