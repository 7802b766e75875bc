#pragma once
/// \file
/// Slabs of a DEM domain along one axis (issue 22, docs/notes/mpi.md): rank r holds
/// the slab [cut_{r-1}, cut_r) (the first and last slabs are open to -inf and
/// +inf), owns the clumps whose centre of mass lies in it, and keeps ghost copies
/// of the other ranks' clumps whose centre lies within the halo of it.
///
/// The halo is h = 2 r_max + skin, r_max the largest clump radius (a template's
/// largest |p_k| + r_k about its centre of mass) and skin the migration skin s_m: the
/// ghost sets are kept while no clump has moved its centre more than s_m / 2
/// since, so a clump outside them stays more than 2 r_max away from every owned
/// clump (no contact is missed). Invariant: every interior slab is at least h
/// wide, so ghosts come only from the two neighbouring ranks.
///
/// No MPI here: a partition is a pure function of the cuts (or of the clump
/// centres they are placed by), the same on every rank.

#include <Eigen/Core>

#include <cstddef>
#include <span>
#include <vector>

namespace trackbed::granular_mpi {

/// The cuts of a domain into slabs and the halo of each slab.
class SlabPartition {
 public:
  /// Slabs with the given interior cuts [m] (strictly increasing; ranks - 1 of
  /// them) along `axis` (0 = x, 1 = y, 2 = z) and halo width `halo` [m] (> 0).
  /// Throws std::invalid_argument naming the offending cut, or an interior slab
  /// narrower than the halo ("a clump larger than a slab"), with the fix.
  SlabPartition(int axis, std::vector<double> cuts, double halo);

  /// Cuts placed by counts: `ranks` slabs holding equal numbers of the centres
  /// `centres` (to one), each cut half-way between the last centre of one slab
  /// and the first of the next in the order of their `axis` coordinate (ties by
  /// index). Deterministic. Throws as the constructor does, and for ranks < 1.
  static SlabPartition by_counts(int axis, int ranks, std::span<const Eigen::Vector3d> centres,
                                 double halo);

  /// Number of slabs (= ranks).
  [[nodiscard]] int slabs() const { return static_cast<int>(cuts_.size()) + 1; }
  /// The axis of the cuts.
  [[nodiscard]] int axis() const { return axis_; }
  /// The interior cuts [m].
  [[nodiscard]] const std::vector<double>& cuts() const { return cuts_; }
  /// The halo width h [m].
  [[nodiscard]] double halo() const { return halo_; }
  /// The slab holding point x: the r with cut_{r-1} <= x_axis < cut_r.
  [[nodiscard]] int slab_of(const Eigen::Vector3d& x) const;
  /// True if x lies in slab r widened by the halo on both sides (a ghost there if
  /// another slab owns it).
  [[nodiscard]] bool in_halo_of(int r, const Eigen::Vector3d& x) const;

 private:
  int axis_ = 0;
  std::vector<double> cuts_;
  double halo_ = 0.0;
};

}  // namespace trackbed::granular_mpi
