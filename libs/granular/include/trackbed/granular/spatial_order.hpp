#pragma once
// A spatial numbering of clumps (or any points) for the engine's memory order.

#include <Eigen/Core>

#include <cstdint>
#include <span>
#include <vector>

namespace trackbed::granular {

/// The order in which to number points (clump centres) so that the engine's thread
/// parts are compact in space.
///
/// Why: the engine splits its force pass into contiguous ranges of sphere index, one
/// per thread (balanced by contact cost), and a clump's spheres follow its index. A
/// pack numbered as it was poured, layer by layer, is cut between the threads along a
/// whole horizontal layer: every pair across the cut reads data the other core has
/// just written. Numbered along the pack's longest axis, the cut is a cross-section.
/// (The issue-3 benchmark's pack of 1,728 six-sphere clumps in a 0.23 m x 2.0 m box:
/// 1 -> 2 threads 1.61x layer by layer, 1.81x along the long axis; docs/notes/dem.md.)
///
/// The points are binned in cubic cells of edge `cell` [m] from the corner of their
/// bounding box and sorted by cell, the cell's coordinate along the axis of the largest
/// extent first, then the second largest, then the smallest (ties of equal extent in
/// x, y, z order); points in one cell keep their input order.
///
/// Returns `order`: the point to number k-th is points[order[k]] (a permutation of
/// 0 .. points.size() - 1). Deterministic.
///
/// Throws std::invalid_argument unless `cell` > 0 and finite, every point is finite
/// and the points span fewer than 2^31 cells per axis.
[[nodiscard]] std::vector<std::int32_t> spatial_order(std::span<const Eigen::Vector3d> points,
                                                      double cell);

}  // namespace trackbed::granular
