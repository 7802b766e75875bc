// spatial_order: the numbering that keeps the engine's thread parts compact.
#include "trackbed/granular/spatial_order.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <stdexcept>
#include <vector>

namespace trackbed::granular {
namespace {

// A 3 (x) x 40 (y) x 10 (z) lattice of pitch 0.05 m, jittered, (y is the long axis, then z),
// listed z slowest, as a pour would number it, and shuffled.
struct Lattice {
  std::vector<Eigen::Vector3d> points;
  std::vector<std::array<int, 3>> ijk;
};
Lattice layer_lattice(std::uint64_t seed, bool shuffle) {
  Lattice l;
  std::mt19937_64 rng(seed);
  // Cells are counted from the bounding box's corner: node (0, 0, 0) sits on it, every
  // other node 0.5 to 4 mm above its cell's lower faces (clear of rounding).
  std::uniform_real_distribution<double> jitter(0.0005, 0.004);
  for (int k = 0; k < 10; ++k)
    for (int j = 0; j < 40; ++j)
      for (int i = 0; i < 3; ++i) {
        const bool corner = i == 0 && j == 0 && k == 0;
        auto at = [&](int n) { return 0.05 * n + (corner ? 0.0 : jitter(rng)); };
        const double x = at(i), y = at(j), z = at(k);
        l.points.emplace_back(x, y, z);
        l.ijk.push_back({i, j, k});
      }
  if (shuffle) {
    std::vector<std::size_t> p(l.points.size());
    for (std::size_t k = 0; k < p.size(); ++k) p[k] = k;
    std::shuffle(p.begin(), p.end(), rng);
    Lattice s;
    for (const auto k : p) {
      s.points.push_back(l.points[k]);
      s.ijk.push_back(l.ijk[k]);
    }
    return s;
  }
  return l;
}

TEST(SpatialOrder, IsAPermutationOrderedByLongAxisThenMiddleThenShort) {
  for (const bool shuffle : {false, true}) {
    const Lattice l = layer_lattice(7, shuffle);
    const auto order = spatial_order(l.points, 0.05);
    ASSERT_EQ(order.size(), l.points.size());
    std::set<std::int32_t> seen(order.begin(), order.end());
    EXPECT_EQ(seen.size(), l.points.size());
    EXPECT_EQ(*seen.begin(), 0);
    EXPECT_EQ(*seen.rbegin(), static_cast<std::int32_t>(l.points.size()) - 1);
    // One point per cell: the k-th point is lattice node (i, j, k) with
    // k-th = (j * 10 + kz) * 3 + i: y slowest, then z, then x.
    for (std::size_t n = 0; n < order.size(); ++n) {
      const auto& c = l.ijk[static_cast<std::size_t>(order[n])];
      EXPECT_EQ(static_cast<std::size_t>((c[1] * 10 + c[2]) * 3 + c[0]), n) << "position " << n;
    }
  }
}

TEST(SpatialOrder, PointsOfOneCellKeepTheirInputOrder) {
  // Cell 1 m: all of the lattice lies in one cell along x and z, two along y.
  const Lattice l = layer_lattice(3, true);
  const auto order = spatial_order(l.points, 1.0);
  std::size_t first_upper = 0;
  while (first_upper < order.size() &&
         l.points[static_cast<std::size_t>(order[first_upper])].y() < 1.0)
    ++first_upper;
  EXPECT_GT(first_upper, 0u);
  for (std::size_t n = first_upper; n < order.size(); ++n)
    EXPECT_GE(l.points[static_cast<std::size_t>(order[n])].y(), 1.0);
  for (std::size_t n = 1; n < order.size(); ++n) {
    if (n != first_upper) {
      EXPECT_LT(order[n - 1], order[n]) << "stable within a cell";
    }
  }
}

TEST(SpatialOrder, EmptyAndSinglePoint) {
  EXPECT_TRUE(spatial_order({}, 0.1).empty());
  const std::vector<Eigen::Vector3d> one{Eigen::Vector3d(1.0, -2.0, 3.0)};
  EXPECT_EQ(spatial_order(one, 0.1), std::vector<std::int32_t>{0});
}

TEST(SpatialOrder, BadInputIsAnError) {
  const std::vector<Eigen::Vector3d> p{Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()};
  EXPECT_THROW((void)spatial_order(p, 0.0), std::invalid_argument);
  EXPECT_THROW((void)spatial_order(p, -1.0), std::invalid_argument);
  EXPECT_THROW((void)spatial_order(p, std::numeric_limits<double>::quiet_NaN()),
               std::invalid_argument);
  EXPECT_THROW((void)spatial_order(p, 1e-12), std::invalid_argument);  // 1e12 cells
  std::vector<Eigen::Vector3d> q = p;
  q[1].y() = std::numeric_limits<double>::infinity();
  EXPECT_THROW((void)spatial_order(q, 0.1), std::invalid_argument);
}

}  // namespace
}  // namespace trackbed::granular
