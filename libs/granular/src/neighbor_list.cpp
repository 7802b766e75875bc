#include "trackbed/granular/neighbor_list.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace trackbed::granular {
namespace {

constexpr int image_code(int sx, int sy, int sz) { return (sx + 3) + 7 * (sy + 3) + 49 * (sz + 3); }

void fill_shifts(std::array<Eigen::Vector3d, 343>& shifts, const PeriodicBox& box) {
  const Eigen::Vector3d len = box.length();
  for (int sz = -3; sz <= 3; ++sz)
    for (int sy = -3; sy <= 3; ++sy)
      for (int sx = -3; sx <= 3; ++sx)
        shifts[image_code(sx, sy, sz)] = Eigen::Vector3d(box.periodic[0] ? sx * len[0] : 0.0,
                                                         box.periodic[1] ? sy * len[1] : 0.0,
                                                         box.periodic[2] ? sz * len[2] : 0.0);
}

}  // namespace

void NeighborList::assign(std::vector<std::int64_t> offsets, std::vector<Entry> entries,
                          std::vector<Eigen::Vector3d> built_at, std::int64_t builds, double skin,
                          const PeriodicBox& box) {
  offsets_ = std::move(offsets);
  entries_ = std::move(entries);
  built_at_ = std::move(built_at);
  builds_ = builds;
  skin_ = skin;
  fill_shifts(shifts_, box);
}

void NeighborList::build(std::span<const Eigen::Vector3d> position, std::span<const double> radius,
                         std::span<const std::int32_t> clump, double skin, const PeriodicBox& box,
                         int threads) {
  const auto n = static_cast<std::int64_t>(position.size());
  if (radius.size() != position.size() || clump.size() != position.size())
    throw std::invalid_argument("NeighborList::build: position, radius and clump sizes differ");
  if (!(skin >= 0.0))
    throw std::invalid_argument(fmt::format("NeighborList: skin = {} m must be >= 0", skin));
  skin_ = skin;
  fill_shifts(shifts_, box);
  ++builds_;
  built_at_.assign(position.begin(), position.end());
  offsets_.assign(static_cast<std::size_t>(n) + 1, 0);
  entries_.clear();
  if (n == 0) return;

  double rmax = 0.0;
  for (double r : radius) rmax = std::max(rmax, r);
  double cell = 2.0 * rmax + skin;
  const Eigen::Vector3d len = box.length();

  // Wrapped positions (periodic axes) and each sphere's own image offset k_i.
  std::vector<Eigen::Vector3d> xw(static_cast<std::size_t>(n));
  std::vector<std::array<std::int8_t, 3>> kimg(static_cast<std::size_t>(n));
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (std::int64_t i = 0; i < n; ++i) {
    Eigen::Vector3d x = position[i];
    std::array<std::int8_t, 3> k{0, 0, 0};
    for (int a = 0; a < 3; ++a) {
      if (!box.periodic[a]) continue;
      const double f = std::floor((x[a] - box.lower[a]) / len[a]);
      if (std::abs(f) > 1.0)
        throw std::runtime_error(
            fmt::format("NeighborList: sphere {} lies more than one box length outside the "
                        "periodic box on axis "
                        "{}; wrap clump positions into the box",
                        i, a));
      k[a] = static_cast<std::int8_t>(f);
      x[a] -= f * len[a];
    }
    if (!x.allFinite())
      throw std::runtime_error(fmt::format("NeighborList: sphere {} has a non-finite position", i));
    xw[i] = x;
    kimg[i] = k;
    lo = lo.cwiseMin(x);
    hi = hi.cwiseMax(x);
  }
  std::array<int, 3> nc{};
  Eigen::Vector3d origin, csize;
  // Keep the cell count bounded for sparse clouds.
  for (int attempt = 0;; ++attempt) {
    std::int64_t total = 1;
    for (int a = 0; a < 3; ++a) {
      if (box.periodic[a]) {
        origin[a] = box.lower[a];
        nc[a] = static_cast<int>(std::floor(len[a] / cell));
        // Two cells suffice: the stencil then visits the other cell twice, with the two
        // shifts, and since the box is at least twice the largest cut-off at most one image
        // of a sphere lies within it (minimum image unique).
        if (nc[a] < 2)
          throw std::invalid_argument(
              fmt::format("NeighborList: periodic axis {} is {} m long, shorter than 2 cells of {} "
                          "m (2 r_max + skin); enlarge the periodic box",
                          a, len[a], cell));
        csize[a] = len[a] / nc[a];
      } else {
        origin[a] = lo[a];
        const double ext = hi[a] - lo[a];
        nc[a] = std::max(1, static_cast<int>(std::floor(ext / cell)));
        csize[a] = std::max(ext / nc[a], cell);
      }
      total *= nc[a];
    }
    if (total <= std::max<std::int64_t>(8 * n, 4096) || attempt > 60) break;
    cell *= 1.5;
  }
  const int ncx = nc[0], ncy = nc[1], ncz = nc[2];
  const std::int64_t ncells = static_cast<std::int64_t>(ncx) * ncy * ncz;
  std::vector<std::int32_t> cell_of(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) {
    int c[3];
    for (int a = 0; a < 3; ++a) {
      c[a] = static_cast<int>((xw[i][a] - origin[a]) / csize[a]);
      c[a] = std::clamp(c[a], 0, nc[a] - 1);  // rounding at the upper edge only
    }
    cell_of[i] = c[0] + ncx * (c[1] + ncy * c[2]);
  }
  cell_start_.assign(static_cast<std::size_t>(ncells) + 1, 0);
  for (std::int64_t i = 0; i < n; ++i) ++cell_start_[cell_of[i] + 1];
  for (std::int64_t c = 0; c < ncells; ++c) cell_start_[c + 1] += cell_start_[c];
  cell_sphere_.resize(static_cast<std::size_t>(n));
  {
    std::vector<std::int32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
    for (std::int64_t i = 0; i < n; ++i)
      cell_sphere_[fill[cell_of[i]]++] = static_cast<std::int32_t>(i);
  }

  const int nthreads = threads > 0 ? threads : std::max(1, omp_get_max_threads());
  thread_entries_.resize(static_cast<std::size_t>(nthreads));
  for (auto& e : thread_entries_) e.clear();
  std::vector<std::int64_t> count(static_cast<std::size_t>(n), 0);
  std::vector<std::int64_t> thread_begin(static_cast<std::size_t>(nthreads) + 1, 0);
  const double sk = skin;
#pragma omp parallel num_threads(nthreads)
  {
    const int t = omp_get_thread_num();
    const int nt = omp_get_num_threads();
    auto& local = thread_entries_[static_cast<std::size_t>(t)];
    const std::int64_t i0 = n * t / nt, i1 = n * (t + 1) / nt;
    thread_begin[static_cast<std::size_t>(t)] = i0;
    for (std::int64_t i = i0; i < i1; ++i) {
      const std::int32_t ci = cell_of[i];
      const int cx = ci % ncx, cy = (ci / ncx) % ncy, cz = ci / (ncx * ncy);
      const Eigen::Vector3d xi = xw[i];
      const double ri = radius[i];
      const std::int32_t clump_i = clump[i];
      const std::size_t before = local.size();
      for (int dz = -1; dz <= 1; ++dz) {
        int z = cz + dz, sz = 0;
        if (z < 0 || z >= ncz) {
          if (!box.periodic[2]) continue;
          sz = z < 0 ? -1 : 1;
          z -= sz * ncz;
        }
        for (int dy = -1; dy <= 1; ++dy) {
          int y = cy + dy, sy = 0;
          if (y < 0 || y >= ncy) {
            if (!box.periodic[1]) continue;
            sy = y < 0 ? -1 : 1;
            y -= sy * ncy;
          }
          for (int dx = -1; dx <= 1; ++dx) {
            int x = cx + dx, sx = 0;
            if (x < 0 || x >= ncx) {
              if (!box.periodic[0]) continue;
              sx = x < 0 ? -1 : 1;
              x -= sx * ncx;
            }
            const std::int64_t c =
                x + static_cast<std::int64_t>(ncx) * (y + static_cast<std::int64_t>(ncy) * z);
            const Eigen::Vector3d shift(sx * len[0], sy * len[1], sz * len[2]);
            for (std::int32_t p = cell_start_[c]; p < cell_start_[c + 1]; ++p) {
              const std::int32_t j = cell_sphere_[p];
              if (j <= i || clump[j] == clump_i) continue;
              const double cut = ri + radius[j] + sk;
              const Eigen::Vector3d d = xi - (xw[j] + shift);
              if (d.squaredNorm() >= cut * cut) continue;
              // Shift to add to the unwrapped x_j: (k_i - k_j + s) box lengths.
              const auto& ki = kimg[i];
              const auto& kj = kimg[j];
              local.push_back(
                  {j, image_code(ki[0] - kj[0] + sx, ki[1] - kj[1] + sy, ki[2] - kj[2] + sz)});
            }
          }
        }
      }
      count[i] = static_cast<std::int64_t>(local.size() - before);
    }
  }
  for (std::int64_t i = 0; i < n; ++i) offsets_[i + 1] = offsets_[i] + count[i];
  entries_.resize(static_cast<std::size_t>(offsets_[n]));
  for (int t = 0; t < nthreads; ++t) {
    const auto& local = thread_entries_[static_cast<std::size_t>(t)];
    if (local.empty()) continue;
    std::copy(local.begin(), local.end(),
              entries_.begin() + offsets_[thread_begin[static_cast<std::size_t>(t)]]);
  }
}

std::vector<std::pair<std::int32_t, std::int32_t>> brute_force_pairs(
    std::span<const Eigen::Vector3d> position, std::span<const double> radius,
    std::span<const std::int32_t> clump, double range, const PeriodicBox& box) {
  std::vector<std::pair<std::int32_t, std::int32_t>> out;
  const Eigen::Vector3d len = box.length();
  const auto n = static_cast<std::int32_t>(position.size());
  for (std::int32_t i = 0; i < n; ++i)
    for (std::int32_t j = i + 1; j < n; ++j) {
      if (clump[i] == clump[j]) continue;
      Eigen::Vector3d d = position[i] - position[j];
      for (int a = 0; a < 3; ++a)
        if (box.periodic[a]) d[a] -= len[a] * std::round(d[a] / len[a]);
      const double cut = radius[i] + radius[j] + range;
      if (d.squaredNorm() < cut * cut) out.emplace_back(i, j);
    }
  return out;
}

}  // namespace trackbed::granular
