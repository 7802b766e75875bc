// pack_ballast: the pour, settle and vibration phases of a ballast bed, and its report
// (the region geometry, solid volumes and trimming: pack_region.cpp).
#include "trackbed/granular/ballast_pack.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "ballast_pack_phases.hpp"
#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/walls.hpp"

namespace trackbed::granular {

namespace {

using detail::ProgressReporter;
using detail::random_orientation;
using detail::settle;

struct Extent {
  double x0, x1, z0, z1;
};

Extent extent_of(const PackRegion& r) {
  Extent e{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
           std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  for (const auto& p : r.profile) {
    e.x0 = std::min(e.x0, p.x());
    e.x1 = std::max(e.x1, p.x());
    e.z0 = std::min(e.z0, p.y());
    e.z1 = std::max(e.z1, p.y());
  }
  return e;
}

// Engine for a phase: materials, templates, periodic box, walls, floor.
Engine make_engine(const BallastPack& pack, const PackRegion& region, const Extent& ext, double top,
                   const BallastPackParams& params, std::shared_ptr<Boundary> floor, bool x_walls,
                   bool held_sides = false) {
  EngineSettings s;
  s.gravity = Eigen::Vector3d(0.0, 0.0, -9.81);
  s.local_damping = params.local_damping;
  s.time_step_fraction = params.time_step_fraction;
  s.threads = params.threads;
  s.track_energy = true;
  s.periodic.periodic = {region.periodic_x, region.periodic_y, false};
  s.periodic.lower = Eigen::Vector3d(ext.x0, region.y_min, ext.z0 - 1.0);
  s.periodic.upper = Eigen::Vector3d(ext.x1, region.y_max, top + 1.0);
  Engine e(s);
  e.add_material(params.stone);
  e.add_material(params.boundary_material);
  // A track section's rollers and symmetry plane (DESIGN.md §9): material 2,
  // the stone without friction, as the loaded stage's: a mirror of the bed, so
  // that the bed is settled against the walls it is loaded against (they were
  // the boundary material, 200 times softer, until session 21); only such
  // regions have it.
  const bool frictionless = region.roller_y || region.symmetry_x_max;
  if (frictionless) {
    Material roller = params.stone;
    roller.friction = 0.0;
    e.add_material(roller);
  }
  for (const auto& t : pack.templates) e.add_template(t);
  e.add_boundary(std::move(floor));
  if (!region.periodic_y) {
    const int m = region.roller_y ? 2 : 1;
    e.add_boundary(std::make_shared<PlaneWall>("y-min wall", Eigen::Vector3d(0, region.y_min, 0),
                                               Eigen::Vector3d::UnitY(), m));
    e.add_boundary(std::make_shared<PlaneWall>("y-max wall", Eigen::Vector3d(0, region.y_max, 0),
                                               -Eigen::Vector3d::UnitY(), m));
  }
  if (x_walls && !region.periodic_x) {
    e.add_boundary(std::make_shared<PlaneWall>("x-min wall", Eigen::Vector3d(ext.x0, 0, 0),
                                               Eigen::Vector3d::UnitX(), 1));
    if (!region.symmetry_x_max)
      e.add_boundary(std::make_shared<PlaneWall>("x-max wall", Eigen::Vector3d(ext.x1, 0, 0),
                                                 -Eigen::Vector3d::UnitX(), 1));
  }
  // The symmetry plane is the x-max wall in every phase, pour box or trimmed.
  if (region.symmetry_x_max) e.add_boundary(symmetry_wall(region, 2));
  if (held_sides)
    for (auto& w : side_walls(region, 1)) e.add_boundary(std::move(w));
  return e;
}

// Core porosity (BallastPackReport::porosity): from one stone diameter above
// the floor to one below the highest clump centre, over the profile's top
// width, one diameter away from walled y-sides.
double interior_porosity(const Engine& e, const PackRegion& region, const Extent& ext,
                         double mean_diameter) {
  const auto xs = e.sphere_positions();
  const auto rs = e.sphere_radii();
  const double h = 0.1 * mean_diameter;
  double zc_max = ext.z0;
  for (std::size_t c = 0; c < e.clump_count(); ++c)
    zc_max = std::max(zc_max, e.clump_positions()[c].z());
  const double z_lo = ext.z0 + mean_diameter, z_hi = zc_max - mean_diameter;
  double tx0 = ext.x1, tx1 = ext.x0;
  for (const auto& p : region.profile)
    if (p.y() >= ext.z1 - 1e-12) {
      tx0 = std::min(tx0, p.x());
      tx1 = std::max(tx1, p.x());
    }
  if (region.periodic_x) {
    tx0 = ext.x0;
    tx1 = ext.x1;
  }
  if (region.symmetry_x_max) tx1 -= mean_diameter;  // a walled side too
  if (!(z_hi > z_lo && tx1 > tx0)) return 0.0;
  // Away from walled y-sides too (the wall's layer of stones is looser).
  const double yin = region.periodic_y ? 0.0 : mean_diameter;
  if (!(region.y_max - region.y_min > 2.0 * yin)) return 0.0;
  const Eigen::Vector3d lo(tx0, region.y_min + yin, z_lo), hi(tx1, region.y_max - yin, z_hi);
  const double v = solid_volume_in_box(xs, rs, lo, hi, h, region.periodic_x, region.periodic_y);
  return 1.0 - v / ((hi - lo).prod());
}

}  // namespace

BallastPack pack_ballast(const TemplateLibrary& library, const SieveGradation& target,
                         const PackRegion& region, std::shared_ptr<Boundary> floor,
                         const BallastPackParams& params) {
  if (library.shapes.empty()) {
    throw std::invalid_argument("pack_ballast: the template library is empty; generate shapes");
  }
  if (!floor) throw std::invalid_argument("pack_ballast: no floor boundary given");
  if (floor->material() != 0 && floor->material() != 1) {
    throw std::invalid_argument(fmt::format(
        "pack_ballast: the floor uses material index {}; use 0 (stone) or 1 (boundary_material)",
        floor->material()));
  }
  if (!(params.pour_youngs_modulus >= 0.0)) {
    throw std::invalid_argument(fmt::format(
        "pack_ballast: pour_youngs_modulus = {} Pa; use 0 (real stiffness) or a positive modulus",
        params.pour_youngs_modulus));
  }
  if (!(params.overfill >= 1.0) || !(params.porosity_guess > 0.0 && params.porosity_guess < 1.0)) {
    throw std::invalid_argument("pack_ballast: overfill must be >= 1 and porosity_guess in (0, 1)");
  }
  region.validate();
  const Extent ext = extent_of(region);
  BallastPack pack;
  double mean_volume = 0.0, mean_diameter = 0.0;
  for (const auto& s : library.shapes) {
    pack.templates.push_back(to_clump_template(s, params.stone.density, 0));
    pack.template_sieve.push_back(s.sieve_size);
    mean_volume += s.volume;
    mean_diameter += s.equivalent_diameter();
  }
  mean_volume /= static_cast<double>(library.shapes.size());
  mean_diameter /= static_cast<double>(library.shapes.size());

  // 1. Number to pour: fill the x-extent box to overfill x profile height.
  const double width = region.y_max - region.y_min;
  const double height = ext.z1 - ext.z0;
  const bool held = params.trim && params.shoulders == Shoulders::Held;
  const double box_volume = (ext.x1 - ext.x0) * width * height * params.overfill;
  const int n_pour =
      static_cast<int>(std::ceil(box_volume * (1.0 - params.porosity_guess) / mean_volume));

  // 2. Placement without overlap: ballistic deposition of the clumps' own
  //    spheres. Each clump gets a random template, orientation and (x, y)
  //    (its spheres inside the x-walls / y-walls); it is dropped vertically
  //    from above and stops at the first height where one of its spheres
  //    comes within `gap` of a sphere placed before (minimum image across
  //    periodic sides) or of the floor level: for spheres i (offset o_i) and
  //    j (centre p_j) at horizontal distance d < reach = r_i + r_j + gap the
  //    drop stops at z = p_j.z - o_i.z + sqrt(reach^2 - d^2). The deposit is
  //    as dense as sequential deposition without rolling (solid fraction
  //    ~0.3), against ~0.08 when the elongated stones' bounding spheres are
  //    stacked instead, so the pour falls ~4x less far.
  ShapeRandom rng(params.seed);
  std::vector<PackedClump> poured;
  const double lx = ext.x1 - ext.x0;
  double r_max = 0.0;
  for (const auto& t : pack.templates)
    for (double r : t.radii) r_max = std::max(r_max, r);
  const double gap = 0.02 * r_max;  // clearance between spheres [m]
  // Placed spheres binned on an x-y grid of cells >= the largest reach.
  const double cell = 2.0 * r_max + gap;
  const int ncx = std::max(1, static_cast<int>(std::floor(lx / cell)));
  const int ncy = std::max(1, static_cast<int>(std::floor(width / cell)));
  const double hx = lx / ncx, hy = width / ncy;
  std::vector<std::vector<Eigen::Vector4d>> bins(static_cast<std::size_t>(ncx) * ncy);
  auto bin_of = [&](double v, double lo, double h, int n) {
    return std::clamp(static_cast<int>(std::floor((v - lo) / h)), 0, n - 1);
  };
  // The distinct bins next to bin b (itself included) along an axis of n
  // bins; -1 marks an unused entry.
  auto neighbour_bins = [](int b, int n, bool periodic) {
    std::array<int, 3> out{-1, -1, -1};
    int k = 0;
    for (int i = b - 1; i <= b + 1; ++i) {
      int w = i;
      if (periodic) {
        w = (i % n + n) % n;
      } else if (i < 0 || i >= n) {
        continue;
      }
      if (std::find(out.begin(), out.begin() + k, w) == out.begin() + k) out[k++] = w;
    }
    return out;
  };
  std::vector<Eigen::Vector3d> offset;
  double top = ext.z0;
  // The height at which a clump (spheres at `offset` from its centre, the
  // lowest sphere bottom `lowest` below it) dropped vertically at (x, y) first
  // comes within `gap` of a placed sphere or of the floor level.
  auto landing_height = [&](double x, double y, const ClumpTemplate& t, double lowest) {
    double z = ext.z0 + gap - lowest;
    for (std::size_t i = 0; i < t.size(); ++i) {
      const double sx = x + offset[i].x(), sy = y + offset[i].y();
      const int bx = bin_of(sx, ext.x0, hx, ncx), by = bin_of(sy, region.y_min, hy, ncy);
      const auto bx_list = neighbour_bins(bx, ncx, region.periodic_x);
      const auto by_list = neighbour_bins(by, ncy, region.periodic_y);
      for (int wx : bx_list) {
        if (wx < 0) continue;
        for (int wy : by_list) {
          if (wy < 0) continue;
          for (const auto& q : bins[static_cast<std::size_t>(wx) * ncy + wy]) {
            double dx = sx - q.x(), dy = sy - q.y();
            if (region.periodic_x) dx -= lx * std::round(dx / lx);
            if (region.periodic_y) dy -= width * std::round(dy / width);
            const double reach = t.radii[i] + q.w() + gap;
            const double d2 = dx * dx + dy * dy;
            if (d2 >= reach * reach) continue;
            z = std::max(z, q.z() - offset[i].z() + std::sqrt(reach * reach - d2));
          }
        }
      }
    }
    return z;
  };
  for (int k = 0; k < n_pour; ++k) {
    PackedClump c;
    c.template_id = static_cast<int>(rng.next() % library.shapes.size());
    const ClumpTemplate& t = pack.templates[static_cast<std::size_t>(c.template_id)];
    c.orientation = random_orientation(rng);
    offset.clear();
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector3d hi = -lo;
    for (std::size_t i = 0; i < t.size(); ++i) {
      offset.push_back(c.orientation * t.positions[i]);
      lo = lo.cwiseMin(offset.back() - Eigen::Vector3d::Constant(t.radii[i]));
      hi = hi.cwiseMax(offset.back() + Eigen::Vector3d::Constant(t.radii[i]));
    }
    // Centre range that keeps every sphere inside [a, b] (periodic: anywhere).
    auto coord = [&](double a, double b, double slo, double shi, bool periodic) {
      if (periodic) return a + (b - a) * rng.uniform();
      const double c0 = a - slo, c1 = b - shi;
      if (c1 <= c0) return 0.5 * (c0 + c1);
      return c0 + (c1 - c0) * rng.uniform();
    };
    const double x = coord(ext.x0, ext.x1, lo.x(), hi.x(), region.periodic_x);
    const double y = coord(region.y_min, region.y_max, lo.y(), hi.y(), region.periodic_y);
    const double z = landing_height(x, y, t, lo.z());
    c.position = Eigen::Vector3d(x, y, z);
    for (std::size_t i = 0; i < t.size(); ++i) {
      Eigen::Vector3d p = c.position + offset[i];
      if (region.periodic_x) p.x() -= lx * std::floor((p.x() - ext.x0) / lx);
      if (region.periodic_y) p.y() -= width * std::floor((p.y() - region.y_min) / width);
      bins[static_cast<std::size_t>(bin_of(p.x(), ext.x0, hx, ncx)) * ncy +
           static_cast<std::size_t>(bin_of(p.y(), region.y_min, hy, ncy))]
          .emplace_back(p.x(), p.y(), p.z(), t.radii[i]);
    }
    poured.push_back(c);
    top = std::max(top, z + hi.z());
  }

  double total_mass = 0.0;
  for (const auto& c : poured) total_mass += pack.templates[c.template_id].mass;
  BallastPackReport& rep = pack.report;
  rep.poured_clumps = static_cast<int>(poured.size());

  // 3. Pour and settle (walls on non-periodic sides), with the softened
  //    stone in the two-stiffness pour.
  const bool soft_pour = params.pour_youngs_modulus > 0.0;
  BallastPackParams pour_params = params;
  if (soft_pour) {
    const double factor = params.pour_youngs_modulus / params.stone.youngs_modulus;
    pour_params.stone.youngs_modulus = params.pour_youngs_modulus;
    pour_params.boundary_material.youngs_modulus *= factor;
  }
  // Low inter-stone friction while pouring (restored for the final settle).
  const bool slippery_pour =
      params.pour_friction >= 0.0 && params.pour_friction != params.stone.friction;
  if (slippery_pour) pour_params.stone.friction = params.pour_friction;
  Engine e1 = make_engine(pack, region, ext, top, pour_params, floor, true);
  for (const auto& c : poured) {
    ClumpInit init;
    init.position = c.position;
    init.orientation = c.orientation;
    e1.add_clump(c.template_id, init);
  }
  const double g = 9.81;
  // The top layer falls to the floor in about sqrt(2 H / (g (1 - damping))).
  const double fall = std::sqrt(2.0 * (top - ext.z0) / (g * (1.0 - params.local_damping)));
  // The verdict is the last phase's (the bed the caller gets); a phase before
  // it that ended at max_settle_time is recorded, not fatal: the low-friction
  // pour creeps for long, and the phases after it settle the bed anyway.
  RestMeasures last;
  auto note = [&](bool ok, const char* phase) {
    rep.rest_failures = ok ? "" : fmt::format("{}: {}", phase, last.failures(params.rest));
    if (!ok)
      rep.phases_not_at_rest +=
          fmt::format("{}{}", rep.phases_not_at_rest.empty() ? "" : ", ", phase);
    return ok;
  };
  const bool resettle = params.trim || soft_pour || slippery_pour;
  // The phases at the pour's modulus may run longer (soft_settle_time).
  const double soft_limit = detail::soft_settle_time(params);
  std::vector<double> limits{soft_limit};  // the phases' bounds, in the order they run
  if (params.vibration_time > 0.0) limits.push_back(params.vibration_time + soft_limit);
  if (soft_pour && !(held && slippery_pour)) limits.push_back(params.pour_stiffening_time);
  if (resettle && held && slippery_pour) {
    limits.push_back(soft_pour ? soft_limit : params.max_settle_time);
    if (soft_pour) limits.push_back(params.pour_stiffening_time);
  }
  if (resettle) limits.push_back(params.max_settle_time);
  ProgressReporter progress(params, std::move(limits));
  progress.begin("pour", e1, soft_limit);
  bool settled = note(settle(e1, fall, mean_diameter, params, last, progress, soft_limit), "pour");
  progress.end(e1);

  if (params.vibration_time > 0.0) {
    // Container frame: pseudo-force -m a(t), a(t) = A g sin(2 pi f t) z, updated
    // 32 times per period; then settle again with the pseudo-force removed.
    rep.porosity_before_vibration = interior_porosity(e1, region, ext, mean_diameter);
    const double period = 1.0 / params.vibration_frequency;
    const auto chunk = std::max<std::int64_t>(1, std::llround(period / 32.0 / e1.time_step()));
    const double t_start = e1.time();
    progress.begin("vibration", e1, params.vibration_time + soft_limit);
    while (e1.time() - t_start < params.vibration_time) {
      const double t = e1.time() - t_start + 0.5 * chunk * e1.time_step();
      const double a = params.vibration_acceleration * g *
                       std::sin(2.0 * std::numbers::pi * params.vibration_frequency * t);
      for (std::size_t c = 0; c < e1.clump_count(); ++c) {
        const double m = pack.templates[e1.clump_state(static_cast<int>(c)).template_id].mass;
        e1.set_external_load(static_cast<int>(c), Eigen::Vector3d(0.0, 0.0, -m * a),
                             Eigen::Vector3d::Zero());
      }
      e1.step(chunk);
      progress.report(e1, nullptr);
    }
    for (std::size_t c = 0; c < e1.clump_count(); ++c)
      e1.set_external_load(static_cast<int>(c), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
    settled = note(
        settle(e1, 10.0 * params.rest.interval, mean_diameter, params, last, progress, soft_limit),
        "vibration");
    progress.end(e1);
  }
  rep.time_step = e1.time_step();
  rep.pour_time_step = e1.time_step();
  // Held shoulders at a low friction stiffen after their settle against the
  // walls (step 4), which then runs at the pour's step too.
  if (soft_pour && !(held && slippery_pour)) detail::stiffen_phase(e1, "stiffen", params, progress);
  rep.simulated_time += e1.time();
  rep.steps += e1.step_count();

  std::vector<PackedClump> kept;
  for (std::size_t c = 0; c < e1.clump_count(); ++c) {
    const ClumpState st = e1.clump_state(static_cast<int>(c));
    kept.push_back({st.template_id, st.position, st.orientation});
  }
  if (held) {
    kept = trim_inside_sides(kept, pack.templates, region);
  } else if (params.trim) {
    kept = trim_to_profile(kept, region);
  }
  std::unique_ptr<Engine> final_engine;
  if (resettle) {
    // 4. Trim to the profile, then settle again: held shoulders against the side
    //    walls (only clumps wholly inside them kept), first at the pour's low
    //    friction so that stones fill the gaps the trim left along the walls;
    //    free ones without the x-walls (the shoulders find their own slope);
    //    untrimmed after a soft or slippery pour: in the box. The last phase
    //    runs at the stone's own stiffness and friction.
    auto phase = [&](const BallastPackParams& pp, const std::vector<PackedClump>& from, double dt) {
      auto en = std::make_unique<Engine>(
          make_engine(pack, region, ext, top, pp, floor, !params.trim, held));
      total_mass = 0.0;
      for (const auto& c : from) {
        ClumpInit init;
        init.position = c.position;
        init.orientation = c.orientation;
        en->add_clump(c.template_id, init);
        total_mass += pack.templates[c.template_id].mass;
      }
      en->set_time_step(dt > 0.0 ? dt : en->estimate_time_step());
      return en;
    };
    auto state_of = [](const Engine& en) {
      std::vector<PackedClump> out;
      for (std::size_t c = 0; c < en.clump_count(); ++c) {
        const ClumpState st = en.clump_state(static_cast<int>(c));
        out.push_back({st.template_id, st.position, st.orientation});
      }
      return out;
    };
    if (held && slippery_pour) {
      // The pour's materials (soft, if it was), so that this long phase has
      // the pour's step; then stiffened.
      auto en = phase(pour_params, kept, soft_pour ? 0.0 : e1.time_step());
      progress.begin("settle against the walls", *en, soft_limit);
      note(settle(*en, 10.0 * params.rest.interval, mean_diameter, params, last, progress,
                  soft_limit),
           "settle against the walls");
      progress.end(*en);
      if (soft_pour) detail::stiffen_phase(*en, "stiffen", params, progress);
      rep.simulated_time += en->time();
      rep.steps += en->step_count();
      kept = state_of(*en);
    }
    // Same step as the pour (the trimmed set's smallest sphere may be larger),
    // or the real stiffness' own estimate after a soft pour.
    auto e2 = phase(params, kept, soft_pour ? 0.0 : e1.time_step());
    rep.time_step = e2->time_step();
    progress.begin("final settle", *e2, params.max_settle_time);
    settled = note(settle(*e2, 10.0 * params.rest.interval, mean_diameter, params, last, progress),
                   "final settle");
    progress.end(*e2);
    rep.simulated_time += e2->time();
    rep.steps += e2->step_count();
    final_engine = std::move(e2);
  } else {
    final_engine = std::make_unique<Engine>(std::move(e1));
  }
  Engine& e = *final_engine;
  rep.settled = settled;
  rep.rest = measure_rest(e, mean_diameter);

  // 5. Report.
  pack.clumps.clear();
  std::vector<double> sizes, masses;
  for (std::size_t c = 0; c < e.clump_count(); ++c) {
    const ClumpState st = e.clump_state(static_cast<int>(c));
    pack.clumps.push_back({st.template_id, st.position, st.orientation});
    sizes.push_back(pack.template_sieve[static_cast<std::size_t>(st.template_id)]);
    masses.push_back(st.mass);
  }
  rep.clumps = static_cast<int>(e.clump_count());
  rep.spheres = static_cast<int>(e.sphere_count());
  rep.mass = total_mass;
  rep.weight = total_mass * g;
  rep.floor_reaction = e.boundary(0).force();
  rep.coordination_number = e.coordination_number();
  rep.sieve = target.sieve();
  rep.passing = passing_by_mass(rep.sieve, sizes, masses);
  rep.target_passing = target.passing();
  for (const auto& c : e.contacts()) {
    if (c.sphere_b < 0) continue;
    const double rmin = std::min(e.sphere_radii()[static_cast<std::size_t>(c.sphere_a)],
                                 e.sphere_radii()[static_cast<std::size_t>(c.sphere_b)]);
    rep.max_overlap_ratio = std::max(rep.max_overlap_ratio, c.overlap / rmin);
  }
  const auto xs = e.sphere_positions();
  const auto rs = e.sphere_radii();
  const double h = 0.1 * mean_diameter;
  rep.profile_porosity = 1.0 - solid_volume_in_region(xs, rs, region, h) / region.volume();
  rep.porosity = interior_porosity(e, region, ext, mean_diameter);
  spdlog::info(
      "pack_ballast: {} clumps ({} spheres, {:.2f} kg) of {} poured ({} places not found), "
      "porosity {:.3f} (profile {:.3f}), coordination {:.2f}, {} steps, settled {}",
      rep.clumps, rep.spheres, rep.mass, rep.poured_clumps, n_pour - rep.poured_clumps,
      rep.porosity, rep.profile_porosity, rep.coordination_number, rep.steps, rep.settled);
  return pack;
}

}  // namespace trackbed::granular
