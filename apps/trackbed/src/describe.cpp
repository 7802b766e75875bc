#include "trackbed/app/load_rule.hpp"
#include "trackbed/app/runner.hpp"
#include "trackbed/app/track_mesh.hpp"

#include <fmt/format.h>

#include <cmath>
#include <numbers>

namespace trackbed::app {

namespace {
/// Eq. (7): t_max = pi R_min / (0.163 v + 0.8766) sqrt(rho / G).
double rayleigh_step(const Material& m, double r_min) {
  const double g = m.young_modulus / (2.0 * (1.0 + m.poisson_ratio));
  return std::numbers::pi * r_min / (0.163 * m.poisson_ratio + 0.8766) * std::sqrt(m.density / g);
}
// Sphere-steps per second and thread assumed for the run-time estimate
// (the order measured by bench_granular on this class of machine).
constexpr double kAssumedSphereStepsPerThread = 4.0e6;
}  // namespace

std::string describe_scenario(const Scenario& s) {
  std::string t =
      fmt::format("scenario '{}' ({}) from {}: valid\n", s.name, s.kind, s.file.string());
  t += "materials:\n";
  for (const auto& m : s.materials) {
    t += fmt::format(
        "  {:<12} rho {:.0f} kg/m^3, E {:.3g} Pa, v {:.3g}, mu {:.2f}, e {:.2f}, {}{}\n", m.name,
        m.density, m.young_modulus, m.poisson_ratio, m.friction, m.restitution, m.model,
        m.model == "drucker_prager" ? fmt::format(" (c {:.3g} Pa, phi {:.1f} deg)", m.cohesion,
                                                  m.friction_angle * 180 / std::numbers::pi)
                                    : std::string());
  }
  t += fmt::format("load: {}\n", s.load ? s.load->describe() : std::string("none"));
  t +=
      fmt::format("time: {} cycle(s), {:.4g} s simulated, DEM alpha {}, {} DEM steps per FE step\n",
                  s.time.cycles, s.time.duration, s.time.dem_dt_factor, s.time.fe_dem_ratio);
  double spheres = 0.0, r_min = INFINITY;
  const Material* dem_mat = nullptr;
  if (s.kind == "track") {
    const auto mesh = build_track_mesh(s);
    t += fmt::format("FE mesh: {} hex20 elements, {} nodes ({})\n", mesh.elements.size(),
                     mesh.nodes.size(), s.string("mesh.source"));
    const double bb = s.number("geometry.ballast_bottom_width");
    const double bt = s.number("geometry.ballast_top_width");
    const double h = s.number("geometry.ballast_height");
    const double w = s.number("geometry.slice_width");
    const double n = static_cast<double>(s.integer("ballast.spheres_per_clump"));
    // Median sieve size d50 of the grading: stones of b = d50 with the mean
    // shape ratios, at the packer's porosity guess of 0.42.
    const auto* grad = s.table.at_path("ballast.gradation").as_array();
    double d50 = 0.04, prev_s = 0, prev_p = 0;
    for (auto&& row : *grad) {
      const double sz = row.as_array()->get(0)->value<double>().value() * 1e-3;
      const double ps = row.as_array()->get(1)->value<double>().value();
      if (ps >= 50.0 && prev_p < 50.0) {
        d50 = prev_s + (sz - prev_s) * (50.0 - prev_p) / std::max(1e-12, ps - prev_p);
      }
      prev_s = sz;
      prev_p = ps;
    }
    const double b = d50 * s.number("ballast.size_factor");
    const double a = b / s.number("ballast.elongation"), c = b * s.number("ballast.flatness");
    // Solid volume of a grown clump: about 0.2 a b c (24-point hull ~0.41 abc,
    // filled to ~0.64 by the grown spheres, smaller stones drawn more often).
    const double stone = 0.2 * a * b * c;
    const double layer = 0.5 * (bb + bt) * h * w;
    const double clumps = std::round(layer * 0.58 / stone);
    spheres = clumps * n;
    // Sphere radius of the growth lattice, D = (1/4) cbrt(abc/N), grown about 2x.
    r_min = 0.25 * std::cbrt(a * b * c / n);
    dem_mat = &s.material(s.string("ballast.material"));
    t += fmt::format(
        "ballast: {:.4g} m^3 layer, d50 {:.1f} mm, about {:.0f} clumps x {:.0f} spheres\n", layer,
        d50 * 1e3, clumps, n);
    t += fmt::format("observation points: {}\n", s.observation_points.size());
    if (s.slice_load) t += s.slice_load->describe();
    t += track_bearing_check(s).describe();
  } else if (s.kind == "dem") {
    if (const auto* a = s.table.at_path("dem.sphere").as_array()) {
      for (std::size_t i = 0; i < a->size(); ++i) {
        const double r = s.number(fmt::format("dem.sphere[{}].radius", i));
        r_min = std::min(r_min, r);
        dem_mat = &s.material(s.string(fmt::format("dem.sphere[{}].material", i)));
        spheres += 1;
      }
    }
    if (const auto* a = s.table.at_path("dem.pack").as_array()) {
      for (std::size_t i = 0; i < a->size(); ++i) {
        const std::string p = fmt::format("dem.pack[{}]", i);
        const double r = s.number(p + ".radius");
        const double pitch = 2 * r * s.number(p + ".spacing");
        double n = 1;
        for (int k = 0; k < 3; ++k) {
          const double span =
              s.number(fmt::format("{}.max[{}]", p, k)) - s.number(fmt::format("{}.min[{}]", p, k));
          n *= std::max(0.0, std::floor((span - 2 * r) / pitch) + 1);
        }
        const auto c = s.integer(p + ".count");
        spheres += c > 0 ? std::min<double>(static_cast<double>(c), n) : n;
        r_min = std::min(r_min, r);
        dem_mat = &s.material(s.string(p + ".material"));
      }
    }
    t += fmt::format("DEM: about {:.0f} spheres\n", spheres);
  } else {
    t += fmt::format("FE block: {} x {} x {} m, {} x {} x {} hex20, dt {} s\n",
                     s.number("fem.block.size[0]"), s.number("fem.block.size[1]"),
                     s.number("fem.block.size[2]"), s.number("fem.block.elements[0]"),
                     s.number("fem.block.elements[1]"), s.number("fem.block.elements[2]"),
                     s.number("time.dt"));
  }
  if (dem_mat != nullptr && spheres > 0) {
    const double dt = s.number("time.dt") > 0
                          ? s.number("time.dt")
                          : s.time.dem_dt_factor * rayleigh_step(*dem_mat, r_min);
    const double steps = s.time.duration / dt;
    t += fmt::format("DEM step: {:.4g} s (eq. 7-8 with R_min {:.4g} m), {:.4g} steps\n", dt, r_min,
                     steps);
    t += fmt::format(
        "estimated run time of the loaded stage: {:.0f} s per thread-equivalent "
        "(at {:.0e} sphere-steps/s per thread)\n",
        spheres * steps / kAssumedSphereStepsPerThread, kAssumedSphereStepsPerThread);
  }
  return t;
}

}  // namespace trackbed::app
