// pack_crib_bed: the track section's bed with cribs between its sleepers,
// built as a track is (DESIGN.md §9, "Geometry"; the steps: crib_bed.hpp).
#include "trackbed/granular/crib_bed.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "ballast_pack_phases.hpp"
#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/spatial_order.hpp"
#include "trackbed/granular/walls.hpp"

namespace trackbed::granular {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kG = 9.81;  // [m/s^2], pack_ballast's gravity

struct Extent {
  double x0 = kInf, x1 = -kInf, z0 = kInf, z1 = -kInf;
};

Extent extent_of(const std::vector<Eigen::Vector2d>& profile) {
  Extent e;
  for (const auto& p : profile) {
    e.x0 = std::min(e.x0, p.x());
    e.x1 = std::max(e.x1, p.x());
    e.z0 = std::min(e.z0, p.y());
    e.z1 = std::max(e.z1, p.y());
  }
  return e;
}

// The convex profile clipped by the line z = `z`, keeping z <= z (`below`) or
// z >= z (Sutherland-Hodgman with one line); corners closer than `tol` merged,
// so that a line through a corner leaves no repeated corner.
std::vector<Eigen::Vector2d> clip_profile(const std::vector<Eigen::Vector2d>& p, double z,
                                          bool below, double tol) {
  auto inside = [&](const Eigen::Vector2d& q) { return below ? q.y() <= z : q.y() >= z; };
  std::vector<Eigen::Vector2d> out;
  auto push = [&](const Eigen::Vector2d& q) {
    if (out.empty() || (q - out.back()).norm() > tol) out.push_back(q);
  };
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Eigen::Vector2d a = p[i], b = p[(i + 1) % p.size()];
    if (inside(a)) push(a);
    if (inside(a) != inside(b)) {
      const double t = (z - a.y()) / (b.y() - a.y());
      // The crossing on the line exactly; x exact on a vertical edge.
      push({a.x() == b.x() ? a.x() : a.x() + t * (b.x() - a.x()), z});
    }
  }
  while (out.size() > 1 && (out.front() - out.back()).norm() <= tol) out.pop_back();
  return out;
}

// Horizontal distance [m] from (x, y) to the footprint of sleeper s.
double footprint_distance(const SleeperBlock& s, double x, double y) {
  const double dx = std::max({s.x_min - x, 0.0, x - s.x_max});
  const double dy = std::max({s.y_centre - 0.5 * s.width - y, 0.0, y - s.y_centre - 0.5 * s.width});
  return std::hypot(dx, dy);
}

// A held shoulder while the cribs are poured (steps 3's phases): the
// shoulder's sloping edge (a lower, b upper, at the top level) and, above
// the top level, the vertical line through b, as the convex cross-section
// [a, b, (b.x, z_high), (far, z_high), (far, a.z)] of a fixed body outside
// the bed. Below the top it is the held shoulder's plane; above it the pour
// stands in a vertical-sided column, as pack_ballast's pour box, instead of
// the wedge the overhanging planes would leave it.
struct ShoulderBody {
  std::vector<Eigen::Vector2d> section;  // counter-clockwise in (x, z)
};

// The pour's sides: a body for each sloping edge that reaches the top level,
// the held shoulder's plane (material 1) for any other.
struct PourSides {
  std::vector<ShoulderBody> bodies;
  std::vector<std::shared_ptr<PlaneWall>> planes;
};

PourSides pour_sides(const PackRegion& r, double z_high) {
  const Extent ext = extent_of(r.profile);
  const double far = 1.0 + (ext.x1 - ext.x0);  // [m] beyond the bed
  PourSides out;
  for (const auto& w : side_walls(r, 1)) {
    const std::size_t bodies_before = out.bodies.size();
    // The side's edge: the profile's edge on the wall's plane.
    const auto& p = r.profile;
    for (std::size_t i = 0; i < p.size(); ++i) {
      Eigen::Vector2d a = p[i], b = p[(i + 1) % p.size()];
      const Eigen::Vector2d n(w->normal().x(), w->normal().z());
      const Eigen::Vector2d q(w->point().x(), w->point().z());
      if (std::abs((a - q).dot(n)) > 1e-12 || std::abs((b - q).dot(n)) > 1e-12) continue;
      if (a.y() > b.y()) std::swap(a, b);
      if (b.y() != ext.z1 || a.y() == b.y()) continue;  // a plane does (file comment)
      const double out_x = n.x() > 0.0 ? -far : far;    // away from the bed
      ShoulderBody body;
      body.section = {a, b, {b.x(), z_high}, {b.x() + out_x, z_high}, {b.x() + out_x, a.y()}};
      // Counter-clockwise: the left side's list runs clockwise; reverse it.
      double area = 0.0;
      for (std::size_t k = 0; k < body.section.size(); ++k) {
        const auto& u = body.section[k];
        const auto& v = body.section[(k + 1) % body.section.size()];
        area += u.x() * v.y() - v.x() * u.y();
      }
      if (area < 0.0) std::reverse(body.section.begin(), body.section.end());
      out.bodies.push_back(body);
      break;
    }
    if (out.bodies.size() == bodies_before) out.planes.push_back(w);
  }
  return out;
}

// The body's surface: its section extruded over y in [y0, y1], triangles
// facing outwards (a section counter-clockwise in (x, z) faces -y).
TriangleMesh prism_mesh(const std::vector<Eigen::Vector2d>& section, double y0, double y1) {
  TriangleMesh m;
  const auto n = static_cast<std::int32_t>(section.size());
  for (const auto& q : section) m.vertices.emplace_back(q.x(), y0, q.y());
  for (const auto& q : section) m.vertices.emplace_back(q.x(), y1, q.y());
  for (std::int32_t k = 1; k + 1 < n; ++k) {
    m.triangles.push_back({0, k, k + 1});          // the cap at y0, facing -y
    m.triangles.push_back({n, n + k + 1, n + k});  // the cap at y1, facing +y
  }
  for (std::int32_t k = 0; k < n; ++k) {
    const std::int32_t a0 = k, b0 = (k + 1) % n, a1 = a0 + n, b1 = b0 + n;
    m.triangles.push_back({a0, a1, b1});  // outward: the right of the edge a -> b
    m.triangles.push_back({a0, b1, b0});
  }
  return m;
}

// Signed distance [m] from (x, z) to a convex counter-clockwise section
// (negative inside).
double section_distance(const std::vector<Eigen::Vector2d>& s, const Eigen::Vector2d& x) {
  bool in = true;
  double d = kInf;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Eigen::Vector2d a = s[i], e = s[(i + 1) % s.size()] - a;
    const double t = std::clamp((x - a).dot(e) / e.squaredNorm(), 0.0, 1.0);
    d = std::min(d, (x - (a + t * e)).norm());
    if (e.x() * (x.y() - a.y()) - e.y() * (x.x() - a.x()) < 0.0) in = false;  // right of an edge
  }
  return in ? -d : d;
}

void validate_spec(const CribBedSpec& spec) {
  const PackRegion& r = spec.region;
  r.validate();
  if (r.periodic_y) {
    throw std::invalid_argument(
        "pack_crib_bed: region.periodic_y = true; the section's ends are roller walls, so set "
        "periodic_y = false");
  }
  if (r.periodic_x) {
    throw std::invalid_argument(
        "pack_crib_bed: region.periodic_x = true; a track section has shoulders (and maybe a "
        "symmetry plane) across x, so set periodic_x = false");
  }
  const Extent ext = extent_of(r.profile);
  const double height = ext.z1 - ext.z0;
  if (!(spec.layer_height > 0.0 && spec.layer_height < height)) {
    throw std::invalid_argument(fmt::format(
        "pack_crib_bed: layer_height = {} m must lie strictly between 0 and the region's height "
        "{} m (floor z = {} m to the sleepers' top z = {} m); lower it below the top or raise the "
        "profile's top",
        spec.layer_height, height, ext.z0, ext.z1));
  }
  if (spec.sleepers.empty()) {
    throw std::invalid_argument(
        "pack_crib_bed: sleepers is empty; give at least one sleeper (pack_ballast packs a bed "
        "without any)");
  }
  spec.sleeper_material.validate();
  const double z_bottom = ext.z0 + spec.layer_height;
  const double tol = 1e-9 * std::max(1.0, ext.x1 - ext.x0);
  for (std::size_t k = 0; k < spec.sleepers.size(); ++k) {
    const SleeperBlock& s = spec.sleepers[k];
    if (!(s.x_max > s.x_min && s.width > 0.0 && s.height > 0.0)) {
      throw std::invalid_argument(fmt::format(
          "pack_crib_bed: sleepers[{}] has x_min = {} m, x_max = {} m, width = {} m, height = {} "
          "m; give x_max > x_min and a positive width and height",
          k, s.x_min, s.x_max, s.width, s.height));
    }
    const double y0 = s.y_centre - 0.5 * s.width, y1 = s.y_centre + 0.5 * s.width;
    if (y0 < r.y_min - tol || y1 > r.y_max + tol) {
      throw std::invalid_argument(fmt::format(
          "pack_crib_bed: sleepers[{}] spans y = {} to {} m, outside the region's y = {} to {} m; "
          "move its y_centre or narrow it",
          k, y0, y1, r.y_min, r.y_max));
    }
    // Its x-z section from its nominal bottom (the layer's top) to its top,
    // or the region's top, whichever is lower, must lie in the profile.
    const double z_top = std::min(z_bottom + s.height, ext.z1);
    for (const double x : {s.x_min, s.x_max})
      for (const double z : {z_bottom, z_top}) {
        bool in = true;
        for (std::size_t i = 0; i < r.profile.size() && in; ++i) {
          const Eigen::Vector2d a = r.profile[i], b = r.profile[(i + 1) % r.profile.size()];
          const Eigen::Vector2d e = (b - a).normalized();
          in = e.x() * (z - a.y()) - e.y() * (x - a.x()) >= -tol;
        }
        if (!in) {
          throw std::invalid_argument(fmt::format(
              "pack_crib_bed: sleepers[{}] (x = {} to {} m) lies outside the region: its corner "
              "(x = {} m, z = {} m) is outside the profile; move or shorten it, or widen the "
              "region",
              k, s.x_min, s.x_max, x, z));
        }
      }
    for (std::size_t j = 0; j < k; ++j) {
      const SleeperBlock& o = spec.sleepers[j];
      const double overlap_x = std::min(s.x_max, o.x_max) - std::max(s.x_min, o.x_min);
      const double overlap_y =
          std::min(y1, o.y_centre + 0.5 * o.width) - std::max(y0, o.y_centre - 0.5 * o.width);
      if (overlap_x > tol && overlap_y > tol) {
        throw std::invalid_argument(fmt::format(
            "pack_crib_bed: sleepers[{}] (y_centre {} m) and sleepers[{}] (y_centre {} m) "
            "overlap by {} m along y; space them at least their widths apart",
            j, o.y_centre, k, s.y_centre, overlap_y));
      }
    }
  }
}

// The crib phases' engine: materials 0-3 (file comment of crib_bed.hpp), the
// floor, the rollers, the shoulders (held) and the symmetry plane, the fixed
// sleepers and `clumps`.
std::unique_ptr<Engine> crib_engine(const CribBed& bed, const CribBedSpec& spec,
                                    const BallastPackParams& pp, const Material& sleeper,
                                    const std::shared_ptr<Boundary>& floor, bool held,
                                    const PourSides* pour, const std::vector<PackedClump>& clumps,
                                    double top) {
  const PackRegion& r = spec.region;
  const Extent ext = extent_of(r.profile);
  EngineSettings s;
  s.gravity = Eigen::Vector3d(0.0, 0.0, -kG);
  s.local_damping = pp.local_damping;
  s.time_step_fraction = pp.time_step_fraction;
  s.threads = pp.threads;
  s.track_energy = true;
  s.periodic.periodic = {false, false, false};
  s.periodic.lower = Eigen::Vector3d(ext.x0, r.y_min, ext.z0 - 1.0);
  s.periodic.upper = Eigen::Vector3d(ext.x1, r.y_max, top + 1.0);
  auto e = std::make_unique<Engine>(s);
  e->add_material(pp.stone);
  e->add_material(pp.boundary_material);
  Material roller = pp.stone;  // rollers and the symmetry plane (pack_ballast's)
  roller.friction = 0.0;
  e->add_material(roller);
  e->add_material(sleeper);
  for (const auto& t : bed.templates) e->add_template(t);
  e->add_boundary(floor);
  e->add_boundary(std::make_shared<PlaneWall>("y-min roller", Eigen::Vector3d(0, r.y_min, 0),
                                              Eigen::Vector3d::UnitY(), 2));
  e->add_boundary(std::make_shared<PlaneWall>("y-max roller", Eigen::Vector3d(0, r.y_max, 0),
                                              -Eigen::Vector3d::UnitY(), 2));
  if (r.symmetry_x_max) e->add_boundary(symmetry_wall(r, 2));
  if (held && pour) {
    int k = 0;
    for (const auto& body : pour->bodies)
      e->add_boundary(
          std::make_shared<RigidWall>(fmt::format("shoulder {} while pouring", ++k),
                                      prism_mesh(body.section, r.y_min - 1.0, r.y_max + 1.0), 1));
    for (const auto& w : pour->planes) e->add_boundary(w);
  } else if (held) {
    for (auto& w : side_walls(r, 1)) e->add_boundary(std::move(w));
  }
  for (std::size_t k = 0; k < spec.sleepers.size(); ++k) {
    const SleeperBlock& b = spec.sleepers[k];
    const Eigen::Vector3d half(0.5 * (b.x_max - b.x_min), 0.5 * b.width, 0.5 * b.height);
    TriangleMesh box;
    box.add_box(-half, half);
    RigidPose pose;
    pose.position = bed.sleeper_centres[k];
    e->add_boundary(std::make_shared<RigidWall>(fmt::format("sleeper {}", k), box, 3, pose));
  }
  // The stones numbered in space (spatial_order, cells of the largest stone),
  // not in pour order, where the layer's and the cribs' stones would lie apart
  // in memory and each thread's part would span the whole section. Measured
  // (docs/notes/app.md, session 20): the quick section's pour 4.5 -> 3.5 min;
  // the full section's stiff phases 7.1e6 sphere-steps/s either way, there
  // bound by the pair histories' memory traffic.
  double cell = 0.0;
  for (const auto& t : bed.templates)
    for (std::size_t i = 0; i < t.size(); ++i)
      cell = std::max(cell, 2.0 * (t.positions[i].norm() + t.radii[i]));
  std::vector<Eigen::Vector3d> centres;
  centres.reserve(clumps.size());
  for (const auto& c : clumps) centres.push_back(c.position);
  const std::vector<std::int32_t> order =
      clumps.empty() ? std::vector<std::int32_t>{} : spatial_order(centres, cell);
  for (const std::int32_t k : order) {
    const PackedClump& c = clumps[static_cast<std::size_t>(k)];
    ClumpInit init;
    init.position = c.position;
    init.orientation = c.orientation;
    e->add_clump(c.template_id, init);
  }
  return e;
}

std::vector<PackedClump> state_of(const Engine& e) {
  std::vector<PackedClump> out;
  for (std::size_t c = 0; c < e.clump_count(); ++c) {
    const ClumpState st = e.clump_state(static_cast<int>(c));
    out.push_back({st.template_id, st.position, st.orientation});
  }
  return out;
}

// Step 3's placement: clumps dropped vertically at random (x, y) onto the
// spheres already there (`obstacles`: centre, radius), the sleepers' tops and
// the floor, as pack_ballast places its pour, kept where every sphere lies
// inside the y walls, the planes `sides` and outside the pour's shoulder
// bodies at the height it lands at. Appends to `placed`; returns the highest
// sphere top [m].
double place_crib_clumps(const CribBed& bed, const CribBedSpec& spec, const PourSides& pour,
                         const std::vector<std::shared_ptr<PlaneWall>>& sides, int count,
                         std::vector<Eigen::Vector4d> obstacles, ShapeRandom& rng,
                         std::vector<PackedClump>& placed) {
  const PackRegion& r = spec.region;
  const Extent ext = extent_of(r.profile);
  const Extent above = extent_of(
      clip_profile(r.profile, ext.z0 + spec.layer_height, false, 1e-12 * (ext.x1 - ext.x0)));
  double r_max = 0.0;
  for (const auto& t : bed.templates)
    for (double q : t.radii) r_max = std::max(r_max, q);
  const double gap = 0.02 * r_max;  // clearance between spheres [m], pack_ballast's
  const double lx = ext.x1 - ext.x0, ly = r.y_max - r.y_min;
  const double cell = 2.0 * r_max + gap;
  const int ncx = std::max(1, static_cast<int>(std::floor(lx / cell)));
  const int ncy = std::max(1, static_cast<int>(std::floor(ly / cell)));
  const double hx = lx / ncx, hy = ly / ncy;
  std::vector<std::vector<Eigen::Vector4d>> bins(static_cast<std::size_t>(ncx) * ncy);
  auto bin = [&](double x, double y) -> std::vector<Eigen::Vector4d>& {
    const int i = std::clamp(static_cast<int>(std::floor((x - ext.x0) / hx)), 0, ncx - 1);
    const int j = std::clamp(static_cast<int>(std::floor((y - r.y_min) / hy)), 0, ncy - 1);
    return bins[static_cast<std::size_t>(i) * ncy + j];
  };
  for (const auto& q : obstacles) bin(q.x(), q.y()).push_back(q);
  obstacles.clear();
  std::vector<double> sleeper_top;
  for (std::size_t k = 0; k < spec.sleepers.size(); ++k)
    sleeper_top.push_back(bed.sleeper_centres[k].z() + 0.5 * spec.sleepers[k].height);
  double top = ext.z1;
  std::vector<Eigen::Vector3d> offset;
  constexpr int kTries = 64;  // random places tried per clump before it is given up
  for (int n = 0; n < count; ++n) {
    PackedClump c;
    c.template_id = static_cast<int>(rng.next() % bed.templates.size());
    const ClumpTemplate& t = bed.templates[static_cast<std::size_t>(c.template_id)];
    for (int attempt = 0; attempt < kTries; ++attempt) {
      c.orientation = detail::random_orientation(rng);
      offset.clear();
      Eigen::Vector3d lo = Eigen::Vector3d::Constant(kInf), hi = -lo;
      for (std::size_t i = 0; i < t.size(); ++i) {
        offset.push_back(c.orientation * t.positions[i]);
        lo = lo.cwiseMin(offset.back() - Eigen::Vector3d::Constant(t.radii[i]));
        hi = hi.cwiseMax(offset.back() + Eigen::Vector3d::Constant(t.radii[i]));
      }
      const double x = above.x0 - lo.x() + (above.x1 - hi.x() - above.x0 + lo.x()) * rng.uniform();
      const double y = r.y_min - lo.y() + (r.y_max - hi.y() - r.y_min + lo.y()) * rng.uniform();
      // The landing height: the first contact (within gap) going down.
      double z = ext.z0 + gap - lo.z();
      for (std::size_t i = 0; i < t.size(); ++i) {
        const double sx = x + offset[i].x(), sy = y + offset[i].y();
        const int bx = std::clamp(static_cast<int>(std::floor((sx - ext.x0) / hx)), 0, ncx - 1);
        const int by = std::clamp(static_cast<int>(std::floor((sy - r.y_min) / hy)), 0, ncy - 1);
        for (int wx = std::max(0, bx - 1); wx <= std::min(ncx - 1, bx + 1); ++wx)
          for (int wy = std::max(0, by - 1); wy <= std::min(ncy - 1, by + 1); ++wy)
            for (const auto& q : bins[static_cast<std::size_t>(wx) * ncy + wy]) {
              const double dx = sx - q.x(), dy = sy - q.y();
              const double reach = t.radii[i] + q.w() + gap;
              const double d2 = dx * dx + dy * dy;
              if (d2 >= reach * reach) continue;
              z = std::max(z, q.z() - offset[i].z() + std::sqrt(reach * reach - d2));
            }
        // A sleeper's top, its edges rounded by the sphere (the box's
        // Minkowski sum with the sphere, from above).
        for (std::size_t k = 0; k < spec.sleepers.size(); ++k) {
          const double d = footprint_distance(spec.sleepers[k], sx, sy);
          const double reach = t.radii[i] + gap;
          if (d >= reach) continue;
          z = std::max(z, sleeper_top[k] - offset[i].z() + std::sqrt(reach * reach - d * d));
        }
      }
      c.position = Eigen::Vector3d(x, y, z);
      bool inside = true;
      for (std::size_t i = 0; i < t.size() && inside; ++i) {
        const Eigen::Vector3d p = c.position + offset[i];
        for (const auto& w : sides)
          if ((p - w->point()).dot(w->normal()) < t.radii[i] + gap) inside = false;
        for (const auto& body : pour.bodies)
          if (section_distance(body.section, {p.x(), p.z()}) < t.radii[i] + gap) inside = false;
      }
      if (!inside) continue;
      for (std::size_t i = 0; i < t.size(); ++i) {
        const Eigen::Vector3d p = c.position + offset[i];
        bin(p.x(), p.y()).emplace_back(p.x(), p.y(), p.z(), t.radii[i]);
      }
      placed.push_back(c);
      top = std::max(top, z + hi.z());
      break;
    }
  }
  return top;
}

// 1 - solid volume / box volume [-] of the box [lo, hi] (0 for an empty box).
double box_porosity(const Engine& e, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                    double h) {
  if (!((hi - lo).minCoeff() > 0.0)) return 0.0;
  return 1.0 -
         solid_volume_in_box(e.sphere_positions(), e.sphere_radii(), lo, hi, h) / (hi - lo).prod();
}

}  // namespace

PackRegion region_below(const PackRegion& region, double z) {
  region.validate();
  const Extent ext = extent_of(region.profile);
  if (!(z > ext.z0 && z < ext.z1)) {
    throw std::invalid_argument(
        fmt::format("region_below: z = {} m must lie strictly between the region's floor z = {} "
                    "m and its top z = {} m",
                    z, ext.z0, ext.z1));
  }
  PackRegion out = region;
  out.profile = clip_profile(region.profile, z, true, 1e-12 * (ext.x1 - ext.x0));
  out.validate();
  return out;
}

namespace {

// The spec as both halves use it: validated, its y faces rollers.
CribBedSpec checked_spec(const TemplateLibrary& library, const CribBedSpec& spec_in,
                         const std::shared_ptr<Boundary>& floor) {
  if (library.shapes.empty())
    throw std::invalid_argument("pack_crib_bed: the template library is empty; generate shapes");
  if (!floor) throw std::invalid_argument("pack_crib_bed: no floor boundary given");
  validate_spec(spec_in);
  CribBedSpec spec = spec_in;
  spec.region.roller_y = true;  // the section's ends (crib_bed.hpp)
  return spec;
}

}  // namespace

BallastPack pack_crib_layer(const TemplateLibrary& library, const SieveGradation& target,
                            const CribBedSpec& spec_in, std::shared_ptr<Boundary> floor,
                            const BallastPackParams& params) {
  const CribBedSpec spec = checked_spec(library, spec_in, floor);
  const double z_cut = extent_of(spec.region.profile).z0 + spec.layer_height;
  return pack_ballast(library, target, region_below(spec.region, z_cut), floor, params);
}

CribBed pack_crib_bed(const TemplateLibrary& library, const SieveGradation& target,
                      const CribBedSpec& spec, std::shared_ptr<Boundary> floor,
                      const BallastPackParams& params) {
  return pack_cribs_on(pack_crib_layer(library, target, spec, floor, params), library, target, spec,
                       floor, params);
}

CribBed pack_cribs_on(const BallastPack& layer, const TemplateLibrary& library,
                      const SieveGradation& target, const CribBedSpec& spec,
                      std::shared_ptr<Boundary> floor, const BallastPackParams& params) {
  return settle_cribs(pour_cribs_on(layer, library, target, spec, floor, params), library, target,
                      spec, floor, params);
}

namespace {

double mean_diameter_of(const TemplateLibrary& library) {
  double d = 0.0;
  for (const auto& s : library.shapes) d += s.equivalent_diameter();
  return d / static_cast<double>(library.shapes.size());
}

// Whether the pour is softened, and slippery (pour_cribs_on's phases).
bool soft_pour(const BallastPackParams& p) { return p.pour_youngs_modulus > 0.0; }
bool slippery_pour(const BallastPackParams& p) {
  return p.pour_friction >= 0.0 && p.pour_friction != p.stone.friction;
}

// The crib phases' bounds [s], in the order they run (the progress reports').
std::vector<double> crib_phase_limits(const BallastPackParams& p) {
  std::vector<double> limits{detail::soft_settle_time(p)};
  if (soft_pour(p)) limits.push_back(p.pour_stiffening_time);
  if (soft_pour(p) || slippery_pour(p)) limits.push_back(p.max_settle_time);
  limits.push_back(p.max_settle_time);
  return limits;
}

// Runs settle phases of the cribs, counting them into `rep`.
class CribPhases {
 public:
  CribPhases(const BallastPackParams& p, double mean_diameter, BallastPackReport& rep,
             detail::ProgressReporter& progress)
      : p_(p), d_(mean_diameter), rep_(rep), progress_(progress) {}
  // Settles `e` as phase `phase` (at least `min_time`, at most `limit` [s]);
  // returns whether it came to rest.
  bool run(Engine& e, const char* phase, double min_time, double limit) {
    progress_.begin(phase, e, limit);
    const bool ok = note(detail::settle(e, min_time, d_, p_, last_, progress_, limit), phase);
    progress_.end(e);
    rep_.simulated_time += e.time();
    rep_.steps += e.step_count();
    return ok;
  }

 private:
  bool note(bool ok, const char* phase) {
    rep_.rest_failures = ok ? "" : fmt::format("{}: {}", phase, last_.failures(p_.rest));
    if (!ok)
      rep_.phases_not_at_rest +=
          fmt::format("{}{}", rep_.phases_not_at_rest.empty() ? "" : ", ", phase);
    return ok;
  }
  const BallastPackParams& p_;
  double d_;
  BallastPackReport& rep_;
  detail::ProgressReporter& progress_;
  RestMeasures last_;
};

}  // namespace

CribPour pour_cribs_on(const BallastPack& layer, const TemplateLibrary& library,
                       const SieveGradation& /*target: measured once the bed is finished*/,
                       const CribBedSpec& spec_in, std::shared_ptr<Boundary> floor,
                       const BallastPackParams& params) {
  const CribBedSpec spec = checked_spec(library, spec_in, floor);
  if (layer.clumps.empty() || layer.templates.size() != library.shapes.size())
    throw std::invalid_argument(fmt::format(
        "pack_cribs_on: the layer has {} clumps and {} templates, the library {} shapes; give the "
        "layer pack_crib_layer made from this library and spec",
        layer.clumps.size(), layer.templates.size(), library.shapes.size()));
  for (const auto& c : layer.clumps)
    if (c.template_id < 0 || static_cast<std::size_t>(c.template_id) >= layer.templates.size())
      throw std::invalid_argument(fmt::format(
          "pack_cribs_on: a layer clump has template {} of {}; give the layer pack_crib_layer made",
          c.template_id, layer.templates.size()));
  const PackRegion& region = spec.region;
  const Extent ext = extent_of(region.profile);
  const double z_cut = ext.z0 + spec.layer_height;
  const bool held = params.trim && params.shoulders == Shoulders::Held;

  CribPour out;
  CribBed& bed = out.bed;
  bed.templates = layer.templates;
  bed.template_sieve = layer.template_sieve;
  bed.layer = layer.report;
  double mean_volume = 0.0;
  for (const auto& s : library.shapes) mean_volume += s.volume;
  mean_volume /= static_cast<double>(library.shapes.size());
  const double mean_diameter = mean_diameter_of(library);

  // 2. The sleepers: each box lowered until it touches the highest sphere
  //    under its footprint (the floor if there is none).
  std::vector<Eigen::Vector4d> spheres;  // the layer's: centre, radius
  for (const auto& c : layer.clumps) {
    const ClumpTemplate& t = bed.templates[static_cast<std::size_t>(c.template_id)];
    for (std::size_t i = 0; i < t.size(); ++i) {
      const Eigen::Vector3d p = c.position + c.orientation * t.positions[i];
      spheres.emplace_back(p.x(), p.y(), p.z(), t.radii[i]);
    }
  }
  double sleeper_volume = 0.0;  // inside the profile [m^3]
  for (const auto& s : spec.sleepers) {
    double bottom = ext.z0;
    for (const auto& q : spheres) {
      const double d = footprint_distance(s, q.x(), q.y());
      if (d < q.w()) bottom = std::max(bottom, q.z() + std::sqrt(q.w() * q.w() - d * d));
    }
    bed.sleeper_centres.emplace_back(0.5 * (s.x_min + s.x_max), s.y_centre,
                                     bottom + 0.5 * s.height);
    sleeper_volume +=
        (s.x_max - s.x_min) * s.width * std::max(0.0, std::min(s.height, ext.z1 - bottom));
    if (std::abs(bottom + s.height - ext.z1) > mean_diameter)
      spdlog::warn(
          "pack_crib_bed: a sleeper's top lies at z = {:.4f} m, more than a mean stone diameter "
          "({:.4f} m) from the top level z = {:.4f} m the cribs are trimmed to; check "
          "layer_height + height against the profile's top",
          bottom + s.height, mean_diameter, ext.z1);
  }

  // 3. The cribs and the shoulder: enough clumps to fill the profile above
  //    the cut, less the sleepers, overfilled as the layer's pour.
  const std::vector<Eigen::Vector2d> upper =
      clip_profile(region.profile, z_cut, false, 1e-12 * (ext.x1 - ext.x0));
  PackRegion upper_region = region;
  upper_region.profile = upper;
  const double fill = std::max(0.0, upper_region.volume() - sleeper_volume);
  const int n_crib = static_cast<int>(
      std::ceil(fill * params.overfill * (1.0 - params.porosity_guess) / mean_volume));
  // The placement's sides: the shoulders as the pour's walls, reaching up
  // without end (the bodies' tops are set once the pour's top is known).
  PourSides pour_walls = pour_sides(region, ext.z1 + 1e3);
  std::vector<std::shared_ptr<PlaneWall>> sides = pour_walls.planes;
  if (region.symmetry_x_max) sides.push_back(symmetry_wall(region, 2));
  // The placement's own random stream (the layer's is seeded with params.seed).
  ShapeRandom rng(params.seed + 0x9E3779B97F4A7C15ull);
  std::vector<PackedClump> all = layer.clumps;
  const double top = place_crib_clumps(bed, spec, pour_walls, sides, n_crib, spheres, rng, all);
  pour_walls = pour_sides(region, top + 1.0);
  bed.crib_poured = static_cast<int>(all.size() - layer.clumps.size());

  // The pour's materials (softened and slippery as the layer's), then the
  // stone's own.
  const bool soft = soft_pour(params);
  BallastPackParams pour = params;
  Material pour_sleeper = spec.sleeper_material;
  if (soft) {
    const double factor = params.pour_youngs_modulus / params.stone.youngs_modulus;
    pour.stone.youngs_modulus = params.pour_youngs_modulus;
    pour.boundary_material.youngs_modulus *= factor;
    pour_sleeper.youngs_modulus *= factor;
  }
  if (slippery_pour(params)) pour.stone.friction = params.pour_friction;
  detail::ProgressReporter progress(params, crib_phase_limits(params));
  progress.continue_after(layer.report.simulated_time, layer.report.steps);
  BallastPackReport& rep = bed.report;
  rep.simulated_time = layer.report.simulated_time;
  rep.steps = layer.report.steps;
  rep.phases_not_at_rest = layer.report.phases_not_at_rest;
  CribPhases phases(params, mean_diameter, rep, progress);
  auto e = crib_engine(bed, spec, pour, pour_sleeper, floor, held, &pour_walls, all, top);
  e->set_time_step(e->estimate_time_step());
  rep.pour_time_step = e->time_step();
  const double fall = std::sqrt(2.0 * (top - z_cut) / (kG * (1.0 - params.local_damping)));
  phases.run(*e, "cribs: pour", fall, detail::soft_settle_time(params));
  if (soft) {
    // Stiffened at the pour's friction (BallastPackParams::pour_stiffening_time).
    const double t0 = e->time();
    const std::int64_t s0 = e->step_count();
    detail::stiffen_phase(*e, "cribs: stiffen", params, progress);
    rep.simulated_time += e->time() - t0;
    rep.steps += e->step_count() - s0;
  }
  bed.clumps = state_of(*e);
  out.top = top;
  // Same step as the pour unless it was softened (then the real one's).
  out.time_step = soft ? 0.0 : e->time_step();
  out.crib_sought = n_crib;
  out.sleeper_volume = sleeper_volume;
  return out;
}

CribBed settle_cribs(const CribPour& pour, const TemplateLibrary& library,
                     const SieveGradation& target, const CribBedSpec& spec_in,
                     std::shared_ptr<Boundary> floor, const BallastPackParams& params) {
  const CribBedSpec spec = checked_spec(library, spec_in, floor);
  if (pour.bed.templates.size() != library.shapes.size() ||
      pour.bed.sleeper_centres.size() != spec.sleepers.size())
    throw std::invalid_argument(fmt::format(
        "settle_cribs: the pour has {} templates and {} sleepers, the library {} shapes and the "
        "spec {} sleepers; give the pour pour_cribs_on made from this library and spec",
        pour.bed.templates.size(), pour.bed.sleeper_centres.size(), library.shapes.size(),
        spec.sleepers.size()));
  const PackRegion& region = spec.region;
  const Extent ext = extent_of(region.profile);
  const bool held = params.trim && params.shoulders == Shoulders::Held;
  const double mean_diameter = mean_diameter_of(library);
  const double top = pour.top;
  const double sleeper_volume = pour.sleeper_volume;
  const int n_crib = pour.crib_sought;
  const PourSides pour_walls = pour_sides(region, top + 1.0);
  CribBed bed = pour.bed;
  BallastPackReport& rep = bed.report;
  const BallastPackReport& layer_report = bed.layer;
  // The phases after pour_cribs_on's (its pour, and its stiffening if soft).
  detail::ProgressReporter progress(params, crib_phase_limits(params));
  progress.continue_after(rep.simulated_time, rep.steps, soft_pour(params) ? 2 : 1);
  CribPhases phases(params, mean_diameter, rep, progress);
  std::vector<PackedClump> state = bed.clumps;
  double dt = pour.time_step;
  if (soft_pour(params) || slippery_pour(params)) {
    auto e =
        crib_engine(bed, spec, params, spec.sleeper_material, floor, held, &pour_walls, state, top);
    e->set_time_step(dt > 0.0 ? dt : e->estimate_time_step());
    phases.run(*e, "cribs: settle", 10.0 * params.rest.interval, params.max_settle_time);
    state = state_of(*e);
    dt = e->time_step();
  }

  // 4. Trim to the profile (centres above the top level or outside) and off
  //    the sleepers' tops, settle.
  //    Held: also those with a sphere above the top level that the shoulder's
  //    plane, which replaces the pour's vertical side there, would cut.
  std::vector<PackedClump> kept;
  const auto planes = held ? side_walls(region, 1) : std::vector<std::shared_ptr<PlaneWall>>{};
  for (const auto& c : trim_to_profile(state, region)) {
    bool out = false;  // its centre over a sleeper's top face, or cut by a plane
    for (std::size_t k = 0; k < spec.sleepers.size() && !out; ++k)
      out = footprint_distance(spec.sleepers[k], c.position.x(), c.position.y()) == 0.0 &&
            c.position.z() > bed.sleeper_centres[k].z();
    const ClumpTemplate& t = bed.templates[static_cast<std::size_t>(c.template_id)];
    for (std::size_t i = 0; i < t.size() && !out; ++i) {
      const Eigen::Vector3d x = c.position + c.orientation * t.positions[i];
      if (x.z() <= ext.z1) continue;
      for (const auto& w : planes)
        if ((x - w->point()).dot(w->normal()) < t.radii[i]) out = true;
    }
    if (!out) kept.push_back(c);
  }
  auto e = crib_engine(bed, spec, params, spec.sleeper_material, floor, held, nullptr, kept, top);
  e->set_time_step(dt);
  rep.time_step = dt;
  rep.settled =
      phases.run(*e, "cribs: final settle", 10.0 * params.rest.interval, params.max_settle_time);
  rep.rest = measure_rest(*e, mean_diameter);

  // Report, as pack_ballast's.
  bed.clumps = state_of(*e);
  std::vector<double> sizes, masses;
  for (const auto& c : bed.clumps) {
    const ClumpTemplate& t = bed.templates[static_cast<std::size_t>(c.template_id)];
    sizes.push_back(bed.template_sieve[static_cast<std::size_t>(c.template_id)]);
    masses.push_back(t.mass);
    rep.mass += t.mass;
  }
  rep.clumps = static_cast<int>(e->clump_count());
  rep.spheres = static_cast<int>(e->sphere_count());
  rep.weight = rep.mass * kG;
  rep.floor_reaction = e->boundary(0).force();
  rep.coordination_number = e->coordination_number();
  rep.sieve = target.sieve();
  rep.passing = passing_by_mass(rep.sieve, sizes, masses);
  rep.target_passing = target.passing();
  rep.poured_clumps = layer_report.poured_clumps + bed.crib_poured;
  for (const auto& c : e->contacts()) {
    if (c.sphere_b < 0) continue;
    const double rmin = std::min(e->sphere_radii()[static_cast<std::size_t>(c.sphere_a)],
                                 e->sphere_radii()[static_cast<std::size_t>(c.sphere_b)]);
    rep.max_overlap_ratio = std::max(rep.max_overlap_ratio, c.overlap / rmin);
  }
  const double h = 0.1 * mean_diameter;
  rep.profile_porosity =
      1.0 - solid_volume_in_region(e->sphere_positions(), e->sphere_radii(), region, h) /
                (region.volume() - sleeper_volume);

  // The cribs' and the layer's solid fractions (CribBed::crib_porosity).
  double cx0 = -kInf, cx1 = kInf, bottom_min = kInf;
  for (std::size_t k = 0; k < spec.sleepers.size(); ++k) {
    cx0 = std::max(cx0, spec.sleepers[k].x_min);
    cx1 = std::min(cx1, spec.sleepers[k].x_max);
    bottom_min = std::min(bottom_min, bed.sleeper_centres[k].z() - 0.5 * spec.sleepers[k].height);
  }
  bed.layer_porosity =
      box_porosity(*e, {cx0, region.y_min, ext.z0}, {cx1, region.y_max, bottom_min}, h);
  std::vector<std::size_t> by_y(spec.sleepers.size());
  for (std::size_t k = 0; k < by_y.size(); ++k) by_y[k] = k;
  std::sort(by_y.begin(), by_y.end(), [&](std::size_t a, std::size_t b) {
    return spec.sleepers[a].y_centre < spec.sleepers[b].y_centre;
  });
  double crib_volume = 0.0, crib_solid = 0.0;
  for (std::size_t n = 1; n < by_y.size(); ++n) {
    const SleeperBlock &a = spec.sleepers[by_y[n - 1]], &b = spec.sleepers[by_y[n]];
    const Eigen::Vector3d &ca = bed.sleeper_centres[by_y[n - 1]],
                          &cb = bed.sleeper_centres[by_y[n]];
    const Eigen::Vector3d lo(std::max(a.x_min, b.x_min), a.y_centre + 0.5 * a.width,
                             std::max(ca.z() - 0.5 * a.height, cb.z() - 0.5 * b.height));
    const Eigen::Vector3d hi(
        std::min(a.x_max, b.x_max), b.y_centre - 0.5 * b.width,
        std::min({ca.z() + 0.5 * a.height, cb.z() + 0.5 * b.height, ext.z1}) - 0.5 * mean_diameter);
    if (!((hi - lo).minCoeff() > 0.0)) continue;
    crib_volume += (hi - lo).prod();
    crib_solid += solid_volume_in_box(e->sphere_positions(), e->sphere_radii(), lo, hi, h);
  }
  bed.crib_porosity = crib_volume > 0.0 ? 1.0 - crib_solid / crib_volume : 0.0;
  rep.porosity = bed.layer_porosity;
  spdlog::info(
      "pack_crib_bed: {} clumps ({} spheres, {:.2f} kg): {} in the layer, {} poured above it "
      "({} places not found); porosity of the cribs {:.3f}, of the layer under the sleepers "
      "{:.3f}; {} steps, settled {}",
      rep.clumps, rep.spheres, rep.mass, layer_report.clumps, bed.crib_poured,
      n_crib - bed.crib_poured, bed.crib_porosity, bed.layer_porosity, rep.steps, rep.settled);
  return bed;
}

}  // namespace trackbed::granular
