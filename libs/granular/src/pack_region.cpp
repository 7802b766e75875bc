// PackRegion's geometry, the solid volume of spheres in a box or a region (the
// porosity measures), and the trimming of a pack to the region with its side walls.
#include "trackbed/granular/ballast_pack.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <optional>
#include <stdexcept>
#include <utility>

#include "trackbed/granular/walls.hpp"

namespace trackbed::granular {

// ---------------------------------------------------------------- region

namespace {

// The index i of the profile's vertical edge (i, i + 1) at its largest x (the
// symmetry plane of PackRegion::symmetry_x_max), if there is one.
std::optional<std::size_t> symmetry_edge(const PackRegion& r) {
  const auto& p = r.profile;
  double x1 = -std::numeric_limits<double>::infinity();
  for (const auto& q : p) x1 = std::max(x1, q.x());
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Eigen::Vector2d a = p[i], b = p[(i + 1) % p.size()];
    if (a.x() == x1 && b.x() == x1 && b.y() != a.y()) return i;
  }
  return std::nullopt;
}

}  // namespace

PackRegion PackRegion::trapezoid(double x0, double z0, double bottom, double top, double height,
                                 double y0, double width) {
  PackRegion r;
  const double inset = 0.5 * (bottom - top);
  r.profile = {
      {x0, z0}, {x0 + bottom, z0}, {x0 + bottom - inset, z0 + height}, {x0 + inset, z0 + height}};
  r.y_min = y0;
  r.y_max = y0 + width;
  r.validate();
  return r;
}

PackRegion PackRegion::reference_slice(double x0, double z0, double y0) {
  return trapezoid(x0, z0, 2.0, 1.5, 0.3, y0, 0.23);
}

PackRegion PackRegion::box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  PackRegion r;
  r.profile = {{lo.x(), lo.z()}, {hi.x(), lo.z()}, {hi.x(), hi.z()}, {lo.x(), hi.z()}};
  r.y_min = lo.y();
  r.y_max = hi.y();
  r.validate();
  return r;
}

void PackRegion::validate() const {
  if (profile.size() < 3) {
    throw std::invalid_argument("PackRegion: the x-z profile needs at least 3 corners");
  }
  if (!(y_max > y_min)) {
    throw std::invalid_argument(
        fmt::format("PackRegion: y_max = {} must exceed y_min = {} [m]", y_max, y_min));
  }
  const std::size_t n = profile.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d e1 = profile[(i + 1) % n] - profile[i];
    const Eigen::Vector2d e2 = profile[(i + 2) % n] - profile[(i + 1) % n];
    if (e1.x() * e2.y() - e1.y() * e2.x() <= 0.0) {
      throw std::invalid_argument(fmt::format(
          "PackRegion: the profile is not convex and counter-clockwise in (x, z) at corner {}; "
          "list the corners counter-clockwise",
          (i + 1) % n));
    }
  }
  if (symmetry_x_max) {
    if (periodic_x) {
      throw std::invalid_argument(
          "PackRegion: symmetry_x_max and periodic_x are both set; a symmetry plane is a wall, "
          "so unset one of them");
    }
    if (!symmetry_edge(*this)) {
      throw std::invalid_argument(
          "PackRegion: symmetry_x_max is set but the profile has no vertical edge at its largest "
          "x; give the half profile's centre-line edge two corners of equal, largest x");
    }
  }
}

double PackRegion::volume() const {
  double a = 0.0;
  for (std::size_t i = 0; i < profile.size(); ++i) {
    const auto& p = profile[i];
    const auto& q = profile[(i + 1) % profile.size()];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * a * (y_max - y_min);
}

bool PackRegion::contains_xz(double x, double z) const {
  for (std::size_t i = 0; i < profile.size(); ++i) {
    const Eigen::Vector2d e = profile[(i + 1) % profile.size()] - profile[i];
    const Eigen::Vector2d r = Eigen::Vector2d(x, z) - profile[i];
    if (e.x() * r.y() - e.y() * r.x() < 0.0) return false;
  }
  return true;
}

// ------------------------------------------------------- solid volumes

namespace {

// z-range of a convex profile at abscissa x (empty if lo > hi).
std::pair<double, double> profile_z_range(const PackRegion& region, double x) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  const auto& p = region.profile;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Eigen::Vector2d a = p[i], b = p[(i + 1) % p.size()];
    if ((x - a.x()) * (x - b.x()) > 0.0 || a.x() == b.x()) continue;
    const double z = a.y() + (x - a.x()) / (b.x() - a.x()) * (b.y() - a.y());
    lo = std::min(lo, z);
    hi = std::max(hi, z);
  }
  return {lo, hi};
}

double solid_volume_columns(std::span<const Eigen::Vector3d> centres, std::span<const double> radii,
                            const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double h, bool px,
                            bool py,
                            const std::function<std::pair<double, double>(double)>& zrange) {
  if (!(h > 0.0)) throw std::invalid_argument("solid volume: column size h must be positive");
  const int nx = std::max(1, static_cast<int>(std::ceil((hi.x() - lo.x()) / h)));
  const int ny = std::max(1, static_cast<int>(std::ceil((hi.y() - lo.y()) / h)));
  const double hx = (hi.x() - lo.x()) / nx, hy = (hi.y() - lo.y()) / ny;
  const Eigen::Vector3d len = hi - lo;
  // Intervals per column (CSR after a counting pass would be leaner; the
  // packing is measured a few times per run, so clarity wins).
  std::vector<std::vector<std::pair<double, double>>> col(static_cast<std::size_t>(nx) * ny);
  auto add = [&](const Eigen::Vector3d& c, double r) {
    const int i0 = std::max(0, static_cast<int>(std::floor((c.x() - r - lo.x()) / hx)));
    const int i1 = std::min(nx - 1, static_cast<int>(std::floor((c.x() + r - lo.x()) / hx)));
    const int j0 = std::max(0, static_cast<int>(std::floor((c.y() - r - lo.y()) / hy)));
    const int j1 = std::min(ny - 1, static_cast<int>(std::floor((c.y() + r - lo.y()) / hy)));
    for (int i = i0; i <= i1; ++i) {
      const double x = lo.x() + (i + 0.5) * hx;
      for (int j = j0; j <= j1; ++j) {
        const double y = lo.y() + (j + 0.5) * hy;
        const double q = r * r - (x - c.x()) * (x - c.x()) - (y - c.y()) * (y - c.y());
        if (q <= 0.0) continue;
        const double s = std::sqrt(q);
        col[static_cast<std::size_t>(i) * ny + j].emplace_back(c.z() - s, c.z() + s);
      }
    }
  };
  for (std::size_t k = 0; k < centres.size(); ++k) {
    for (int sx = (px ? -1 : 0); sx <= (px ? 1 : 0); ++sx)
      for (int sy = (py ? -1 : 0); sy <= (py ? 1 : 0); ++sy)
        add(centres[k] + Eigen::Vector3d(sx * len.x(), sy * len.y(), 0.0), radii[k]);
  }
  double volume = 0.0;
  for (int i = 0; i < nx; ++i) {
    const auto [zlo, zhi] = zrange(lo.x() + (i + 0.5) * hx);
    if (!(zhi > zlo)) continue;
    for (int j = 0; j < ny; ++j) {
      auto& seg = col[static_cast<std::size_t>(i) * ny + j];
      if (seg.empty()) continue;
      std::sort(seg.begin(), seg.end());
      double l = 0.0, a = -std::numeric_limits<double>::infinity(), b = a;
      auto close = [&] {
        const double s0 = std::max(a, zlo), s1 = std::min(b, zhi);
        if (s1 > s0) l += s1 - s0;
      };
      for (const auto& [s0, s1] : seg) {
        if (s0 > b) {
          close();
          a = s0;
          b = s1;
        } else {
          b = std::max(b, s1);
        }
      }
      close();
      volume += l * hx * hy;
    }
  }
  return volume;
}

}  // namespace

double solid_volume_in_box(std::span<const Eigen::Vector3d> centres, std::span<const double> radii,
                           const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double h,
                           bool periodic_x, bool periodic_y) {
  return solid_volume_columns(centres, radii, lo, hi, h, periodic_x, periodic_y, [&](double) {
    return std::pair{lo.z(), hi.z()};
  });
}

double solid_volume_in_region(std::span<const Eigen::Vector3d> centres,
                              std::span<const double> radii, const PackRegion& region, double h) {
  region.validate();
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, z0 = x0, z1 = -x0;
  for (const auto& p : region.profile) {
    x0 = std::min(x0, p.x());
    x1 = std::max(x1, p.x());
    z0 = std::min(z0, p.y());
    z1 = std::max(z1, p.y());
  }
  return solid_volume_columns(centres, radii, {x0, region.y_min, z0}, {x1, region.y_max, z1}, h,
                              region.periodic_x, region.periodic_y,
                              [&](double x) { return profile_z_range(region, x); });
}

// ------------------------------------------------- trimming and side walls

std::vector<PackedClump> trim_to_profile(std::span<const PackedClump> clumps,
                                         const PackRegion& region) {
  region.validate();
  std::vector<PackedClump> kept;
  for (const auto& c : clumps)
    if (region.contains_xz(c.position.x(), c.position.z())) kept.push_back(c);
  return kept;
}

namespace {

// The sloping (non-horizontal) edges of the profile: start point and inward
// unit normal in (x, z) (the profile is counter-clockwise: inward = left of the edge).
std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> sloping_sides(const PackRegion& region) {
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> out;
  const auto& p = region.profile;
  const auto symmetry = region.symmetry_x_max ? symmetry_edge(region) : std::nullopt;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Eigen::Vector2d e = p[(i + 1) % p.size()] - p[i];
    if (std::abs(e.y()) <= 1e-12 * e.norm()) continue;  // floor or top
    if (symmetry && *symmetry == i) continue;           // a wall, not a shoulder
    out.emplace_back(p[i], Eigen::Vector2d(-e.y(), e.x()).normalized());
  }
  return out;
}

}  // namespace

std::vector<std::shared_ptr<PlaneWall>> side_walls(const PackRegion& region, int material) {
  region.validate();
  std::vector<std::shared_ptr<PlaneWall>> walls;
  int k = 0;
  for (const auto& [a, n] : sloping_sides(region)) {
    walls.push_back(std::make_shared<PlaneWall>(fmt::format("shoulder {}", ++k),
                                                Eigen::Vector3d(a.x(), 0.0, a.y()),
                                                Eigen::Vector3d(n.x(), 0.0, n.y()), material));
  }
  return walls;
}

std::shared_ptr<PlaneWall> symmetry_wall(const PackRegion& region, int material) {
  region.validate();
  if (!region.symmetry_x_max) return nullptr;
  const Eigen::Vector2d a = region.profile[*symmetry_edge(region)];
  return std::make_shared<PlaneWall>("symmetry plane", Eigen::Vector3d(a.x(), 0.0, a.y()),
                                     -Eigen::Vector3d::UnitX(), material);
}

std::vector<PackedClump> trim_inside_sides(std::span<const PackedClump> clumps,
                                           std::span<const ClumpTemplate> templates,
                                           const PackRegion& region) {
  region.validate();
  const auto sides = sloping_sides(region);
  std::vector<PackedClump> kept;
  for (const auto& c : clumps) {
    if (!region.contains_xz(c.position.x(), c.position.z())) continue;
    const ClumpTemplate& t = templates[static_cast<std::size_t>(c.template_id)];
    bool inside = true;
    for (std::size_t i = 0; i < t.size() && inside; ++i) {
      const Eigen::Vector3d x = c.position + c.orientation * t.positions[i];
      for (const auto& [a, n] : sides) {
        if ((x.x() - a.x()) * n.x() + (x.z() - a.y()) * n.y() < t.radii[i]) {
          inside = false;
          break;
        }
      }
    }
    if (inside) kept.push_back(c);
  }
  return kept;
}

}  // namespace trackbed::granular
