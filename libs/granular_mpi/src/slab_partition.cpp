// Slab cuts: validation, placement by counts, the slab of a point.
#include "trackbed/granular_mpi/slab_partition.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>

namespace trackbed::granular_mpi {

SlabPartition::SlabPartition(int axis, std::vector<double> cuts, double halo)
    : axis_(axis), cuts_(std::move(cuts)), halo_(halo) {
  if (axis_ < 0 || axis_ > 2)
    throw std::invalid_argument(
        fmt::format("SlabSettings: axis = {} must be 0 (x), 1 (y) or 2 (z)", axis_));
  if (!(halo_ > 0.0 && std::isfinite(halo_)))
    throw std::invalid_argument(
        fmt::format("SlabPartition: halo = {} m must be finite and > 0 (2 r_max + skin)", halo_));
  for (std::size_t k = 0; k < cuts_.size(); ++k) {
    if (!std::isfinite(cuts_[k]))
      throw std::invalid_argument(
          fmt::format("SlabSettings: cuts[{}] = {} m is not finite", k, cuts_[k]));
    if (k > 0 && !(cuts_[k] > cuts_[k - 1]))
      throw std::invalid_argument(fmt::format(
          "SlabSettings: cuts[{}] = {} m does not exceed cuts[{}] = {} m; cuts must increase", k,
          cuts_[k], k - 1, cuts_[k - 1]));
  }
  // An interior slab narrower than the halo: a clump near one of its cuts could
  // touch a clump beyond the other, two slabs away (ghosts come from neighbours only).
  for (std::size_t k = 1; k < cuts_.size(); ++k) {
    const double width = cuts_[k] - cuts_[k - 1];
    if (width < halo_)
      throw std::invalid_argument(fmt::format(
          "SlabSettings: slab {} (rank {}), [{:.6g}, {:.6g}) m along axis {}, is {:.6g} m wide, "
          "less than the halo 2 r_max + skin = {:.6g} m (a clump larger than a slab); use fewer "
          "ranks (at most {} slabs fit {:.6g} m of interior cuts) or cuts at least {:.6g} m apart",
          k, k, cuts_[k - 1], cuts_[k], axis_, width, halo_,
          static_cast<int>(std::floor((cuts_.back() - cuts_.front()) / halo_)) + 2,
          cuts_.back() - cuts_.front(), halo_));
  }
}

SlabPartition SlabPartition::by_counts(int axis, int ranks,
                                       std::span<const Eigen::Vector3d> centres, double halo) {
  if (ranks < 1)
    throw std::invalid_argument(fmt::format("SlabPartition::by_counts: ranks = {} < 1", ranks));
  if (axis < 0 || axis > 2)
    throw std::invalid_argument(
        fmt::format("SlabSettings: axis = {} must be 0 (x), 1 (y) or 2 (z)", axis));
  const std::size_t n = centres.size();
  if (ranks > 1 && n < static_cast<std::size_t>(ranks))
    throw std::invalid_argument(fmt::format(
        "SlabPartition::by_counts: {} clumps cannot fill {} slabs; use at most {} ranks", n, ranks,
        std::max<std::size_t>(1, n)));
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return centres[a][axis] < centres[b][axis];
  });
  std::vector<double> cuts;
  for (int r = 1; r < ranks; ++r) {
    const std::size_t k = n * static_cast<std::size_t>(r) / static_cast<std::size_t>(ranks);
    cuts.push_back(0.5 * (centres[order[k - 1]][axis] + centres[order[k]][axis]));
  }
  return {axis, std::move(cuts), halo};
}

int SlabPartition::slab_of(const Eigen::Vector3d& x) const {
  return static_cast<int>(std::upper_bound(cuts_.begin(), cuts_.end(), x[axis_]) - cuts_.begin());
}

bool SlabPartition::in_halo_of(int r, const Eigen::Vector3d& x) const {
  const double lo =
      r == 0 ? -std::numeric_limits<double>::infinity() : cuts_[static_cast<std::size_t>(r) - 1];
  const double hi = r == slabs() - 1 ? std::numeric_limits<double>::infinity()
                                     : cuts_[static_cast<std::size_t>(r)];
  const double c = x[axis_];
  return c >= lo - halo_ && c < hi + halo_;
}

}  // namespace trackbed::granular_mpi
