#include "trackbed/granular/spatial_order.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace trackbed::granular {

std::vector<std::int32_t> spatial_order(std::span<const Eigen::Vector3d> points, double cell) {
  if (!(cell > 0.0) || !std::isfinite(cell))
    throw std::invalid_argument(
        fmt::format("spatial_order: cell = {} m must be positive and finite", cell));
  if (points.size() > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
    throw std::invalid_argument("spatial_order: more than 2^31 - 1 points");
  const auto n = points.size();
  std::vector<std::int32_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  if (n == 0) return order;
  Eigen::Vector3d lo = points[0], hi = points[0];
  for (std::size_t k = 0; k < n; ++k) {
    if (!points[k].allFinite())
      throw std::invalid_argument(fmt::format("spatial_order: point {} is not finite", k));
    lo = lo.cwiseMin(points[k]);
    hi = hi.cwiseMax(points[k]);
  }
  const Eigen::Vector3d extent = hi - lo;
  // Axes by decreasing extent (stable: equal extents keep x, y, z order).
  std::array<int, 3> axis{0, 1, 2};
  std::stable_sort(axis.begin(), axis.end(), [&](int a, int b) { return extent[a] > extent[b]; });
  if (extent.maxCoeff() / cell >= static_cast<double>(std::numeric_limits<std::int32_t>::max()))
    throw std::invalid_argument(fmt::format(
        "spatial_order: cell = {} m is too small for an extent of {} m", cell, extent.maxCoeff()));
  std::vector<std::array<std::int32_t, 3>> key(n);
  for (std::size_t k = 0; k < n; ++k)
    for (int a = 0; a < 3; ++a)
      key[k][static_cast<std::size_t>(a)] = static_cast<std::int32_t>(std::floor(
          (points[k][axis[static_cast<std::size_t>(a)]] - lo[axis[static_cast<std::size_t>(a)]]) /
          cell));
  std::stable_sort(order.begin(), order.end(), [&](std::int32_t a, std::int32_t b) {
    return key[static_cast<std::size_t>(a)] < key[static_cast<std::size_t>(b)];
  });
  return order;
}

}  // namespace trackbed::granular
