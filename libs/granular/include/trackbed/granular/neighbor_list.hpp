#pragma once
/// \file
/// Cell-grid neighbour search with per-sphere (half) neighbour lists and a skin
/// (DESIGN.md §3.4). A pair (i, j), i < j, of spheres of different clumps is
/// listed under i when |x_i - x_j| < r_i + r_j + skin; the list is rebuilt only
/// when some sphere moved more than skin/2 since the last build, so no contact
/// can be missed in between. Periodic directions use minimum images: each entry
/// stores the image shift of j, fixed between builds.

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <span>
#include <vector>

namespace trackbed::granular {

/// Axis-aligned periodic box: along each periodic axis, x and x + length are the same point.
struct PeriodicBox {
  std::array<bool, 3> periodic{false, false, false};  ///< which axes are periodic
  Eigen::Vector3d lower = Eigen::Vector3d::Zero();    ///< box corner [m]
  Eigen::Vector3d upper = Eigen::Vector3d::Ones();    ///< opposite corner [m]
  /// True if any axis is periodic.
  [[nodiscard]] bool any() const { return periodic[0] || periodic[1] || periodic[2]; }
  /// Box length along each axis [m].
  [[nodiscard]] Eigen::Vector3d length() const { return upper - lower; }
};

/// Statistics of the neighbour lists.
struct NeighborStats {
  std::int64_t builds = 0;             ///< number of list builds so far
  double skin = 0.0;                   ///< skin [m]
  double mean_neighbors = 0.0;         ///< mean half-list length per sphere at the last build
  std::size_t pairs = 0;               ///< listed pairs at the last build
  std::int64_t steps_since_build = 0;  ///< steps since the last build
};

/// Half neighbour lists in compressed-row form, built on a cell grid.
class NeighborList {
 public:
  /// One listed pair partner of sphere i.
  struct Entry {
    std::int32_t j;  ///< partner sphere, > i
    /// Periodic image code of j: (sx+3) + 7 (sy+3) + 49 (sz+3) for the shift
    /// (sx, sy, sz) in box lengths, each in -3..3; kNoImage (171) = no shift.
    std::int32_t image;
  };
  /// Image code of a zero shift.
  static constexpr std::int32_t kNoImage = 171;

  /// Builds the lists for spheres at `position` with `radius`, in clump `clump`
  /// (pairs of the same clump are skipped), with `skin` [m] and periodic box `box`.
  /// O(N) with a cell size of 2 r_max + skin. Deterministic (the list order does not
  /// depend on the thread count); parallel with `threads` OpenMP threads (0 = default).
  void build(std::span<const Eigen::Vector3d> position, std::span<const double> radius,
             std::span<const std::int32_t> clump, double skin, const PeriodicBox& box,
             int threads = 0);

  /// Offsets: the partners of sphere i are entries()[offsets()[i] .. offsets()[i+1]).
  [[nodiscard]] std::span<const std::int64_t> offsets() const { return offsets_; }
  /// All entries, grouped by i.
  [[nodiscard]] std::span<const Entry> entries() const { return entries_; }
  /// Shift vector [m] to add to x_j for image code `image`.
  [[nodiscard]] const Eigen::Vector3d& shift(std::int32_t image) const { return shifts_[image]; }
  /// The 343 shift vectors, indexed by image code.
  [[nodiscard]] const std::array<Eigen::Vector3d, 343>& shifts() const { return shifts_; }
  /// Positions at the last build (for the half-skin rebuild test).
  [[nodiscard]] std::span<const Eigen::Vector3d> build_positions() const { return built_at_; }
  /// Number of builds so far.
  [[nodiscard]] std::int64_t builds() const { return builds_; }
  /// Skin of the last build [m].
  [[nodiscard]] double skin() const { return skin_; }

  /// Replaces the whole state (used by Engine::load); `offsets` has N+1 entries.
  void assign(std::vector<std::int64_t> offsets, std::vector<Entry> entries,
              std::vector<Eigen::Vector3d> built_at, std::int64_t builds, double skin,
              const PeriodicBox& box);

 private:
  std::vector<std::int64_t> offsets_{0};
  std::vector<Entry> entries_;
  std::vector<Eigen::Vector3d> built_at_;
  std::array<Eigen::Vector3d, 343> shifts_{};
  std::int64_t builds_ = 0;
  double skin_ = 0.0;
  // Work arrays of the cell grid (kept to avoid reallocation).
  std::vector<std::int32_t> cell_start_, cell_sphere_;
  std::vector<std::vector<Entry>> thread_entries_;
};

/// Brute-force reference: all pairs i < j of different clumps with
/// |x_i - x_j (minimum image)| < r_i + r_j + range. O(N^2), for tests.
[[nodiscard]] std::vector<std::pair<std::int32_t, std::int32_t>> brute_force_pairs(
    std::span<const Eigen::Vector3d> position, std::span<const double> radius,
    std::span<const std::int32_t> clump, double range, const PeriodicBox& box);

}  // namespace trackbed::granular
