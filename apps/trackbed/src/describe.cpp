#include "dem_common.hpp"
#include "trackbed/app/load_rule.hpp"
#include "trackbed/app/runner.hpp"
#include "trackbed/app/track_mesh.hpp"

#include <fmt/format.h>
#include <trackbed/granular/material.hpp>

#include <cmath>
#include <numbers>

namespace trackbed::app {

namespace {
// Sphere-steps per second and thread assumed for the run-time estimates: the
// coupled loaded stage (the paper preset on this class of machine, 2 threads:
// 9.8e6 /s) and the DEM-only pour (the quick preset's pour: 1.04e9 sphere-steps
// in 42 s on 2 threads).
constexpr double kAssumedSphereStepsPerThread = 4.0e6;
constexpr double kAssumedPourSphereStepsPerThread = 1.2e7;
// Solid fraction of the trimmed bed over the trapezoid's volume: the core's
// (porosity 0.35-0.36 in the quick and the paper preset) less the stones the
// trim loses along the slice's walls, which grows as (d / slice width)^2 with
// the mean volume-equivalent stone diameter d. Fitted to the two presets'
// beds (334 and 1,786 clumps; this estimate: 341 and 1,764).
constexpr double kCoreSolidFraction = 0.645;
constexpr double kWallLoss = 1.6;
}  // namespace

std::string describe_scenario(const Scenario& s) {
  std::string t =
      fmt::format("scenario '{}' ({}) from {}: valid\n", s.name, s.kind, s.file.string());
  t += "materials:\n";
  for (const auto& m : s.materials) {
    const std::string elastic =
        m.rigid ? std::string("rigid (E = inf)")
                : fmt::format("E {:.3g} Pa, v {:.3g}", m.young_modulus, m.poisson_ratio);
    const std::string v_ref = m.reference_impact_speed > 0.0
                                  ? fmt::format(" at {:.3g} m/s", m.reference_impact_speed)
                                  : std::string();
    t += fmt::format("  {:<12} rho {:.0f} kg/m^3, {}, mu {:.2f}, e {:.2f}{}, {}{}\n", m.name,
                     m.density, elastic, m.friction, m.restitution, v_ref, m.model,
                     m.model == "drucker_prager"
                         ? fmt::format(" (c {:.3g} Pa, phi {:.1f} deg)", m.cohesion,
                                       m.friction_angle * 180 / std::numbers::pi)
                         : std::string());
  }
  t += fmt::format("load: {}\n", s.load ? s.load->describe() : std::string("none"));
  if (s.kind == "track" && s.section.sleepers > 1) {
    const TrainParameters& tp = s.load_parameters.train;
    t += fmt::format(
        "section: {} sleepers {} m apart under a UIC60 rail (E I {:.4g} N m^2, {} elements per "
        "span) on pads of {:.3g} N/m and {:.3g} N s/m; the train's wheels of {:.4g} N roll along "
        "it at {:.4g} m/s, so each sleeper's load is a result (the slice's load rule would give "
        "it DF P = {:.4g} N)\n",
        s.section.sleepers, tp.sleeper_spacing, tp.rail_bending_stiffness,
        s.section.elements_per_span, s.section.pad_stiffness, s.section.pad_damping, tp.wheel_load,
        tp.speed, s.slice_load ? s.slice_load->rail_seat_load : 0.0);
  }
  t +=
      fmt::format("time: {} cycle(s), {:.4g} s simulated, DEM alpha {}, {} DEM steps per FE step\n",
                  s.time.cycles, s.time.duration, s.time.dem_dt_factor, s.time.fe_dem_ratio);
  double spheres = 0.0, r_min = INFINITY, pour_sphere_steps = 0.0;
  std::string pour_note;
  const Material* dem_mat = nullptr;
  if (s.kind == "track") {
    const auto mesh = build_track_mesh(s);
    t += fmt::format("FE mesh: {} hex20 elements, {} nodes ({})\n", mesh.elements.size(),
                     mesh.nodes.size(), s.mesh.source);
    const double bb = s.geometry.ballast_bottom_width;
    const double bt = s.geometry.ballast_top_width;
    const double h = s.geometry.ballast_height;
    const double w = s.geometry.slice_width;
    // The templates the run uses (generated as its templates stage does, a
    // fraction of a second): their mean solid volume sizes the bed, their
    // smallest sphere the DEM step.
    const granular::TemplateLibrary lib = generate_track_templates(s);
    double mean_volume = 0.0;
    for (const auto& sh : lib.shapes) {
      mean_volume += sh.volume / static_cast<double>(lib.shapes.size());
      for (double r : sh.radius) r_min = std::min(r_min, r);
    }
    // A section's half and its sleepers in the cribs take their share off.
    const bool section = s.section.sleepers > 1;
    const double part = section && s.section.half ? 0.5 : 1.0;
    const double layer =
        part * (0.5 * (bb + bt) * h * w -
                (section && s.section.cribs
                     ? s.section.sleepers * s.sleeper.length * s.sleeper.width * s.sleeper.height
                     : 0.0));
    const double d_stone = std::cbrt(6.0 * mean_volume / std::numbers::pi);
    const double fill = kCoreSolidFraction * (1.0 - kWallLoss * (d_stone / w) * (d_stone / w));
    if (fill < 0.1) {
      t += fmt::format(
          "warning: stones of {:.3g} m (volume-equivalent) in a {:.3g} m slice: the trim against "
          "the walls leaves few of them; the clump estimate below is unreliable\n",
          d_stone, w);
    }
    const double clumps = std::round(layer * std::max(fill, 0.0) / mean_volume);
    spheres = clumps * lib.mean_spheres();
    dem_mat = &s.material(s.ballast.material);
    t += fmt::format(
        "ballast: {:.4g} m^3 layer; {} clump templates of {:.2f} spheres on average (mean stone "
        "{:.4g} m^3, smallest sphere radius {:.4g} m): about {:.0f} clumps / {:.0f} spheres at "
        "a solid fraction of {:.2f}\n",
        layer, lib.shapes.size(), lib.mean_spheres(), mean_volume, r_min, clumps, spheres, fill);
    // The pour (granular::pack_ballast): the x-extent box filled to 1.2 x the
    // profile height at its porosity guess 0.42, settled in at most two or
    // three phases of ballast.settle_duration plus the vibration.
    const double poured =
        std::ceil(bb * w * h * 1.2 * (1.0 - 0.42) / mean_volume) * lib.mean_spheres();
    const double settle = s.ballast.settle_duration;  // >= 0.05 s (the schema)
    const bool slippery = s.ballast.pour_friction != dem_mat->friction;
    const double pour_time =
        settle * (2.0 + (s.ballast.shoulders == "held" && slippery ? 1.0 : 0.0)) +
        s.ballast.vibration_duration;
    pour_sphere_steps = poured * pour_time /
                        (s.time.dem_dt_factor *
                         granular::rayleigh_time_step(detail::dem_material(*dem_mat), r_min));
    pour_note = fmt::format(
        "the pour and settle (unless cached): at most {:.0f} s ({:.0f} spheres poured, at most "
        "{:.3g} s simulated), ",
        pour_sphere_steps / kAssumedPourSphereStepsPerThread, poured, pour_time);
    t += fmt::format("observation points: {}\n", s.observation_points.size());
    if (s.slice_load) t += s.slice_load->describe();
    t += track_bearing_check(s).describe();
  } else if (s.kind == "dem") {
    for (const DemSphere& sp : s.dem.spheres) {
      r_min = std::min(r_min, sp.radius);
      dem_mat = &s.material(sp.material);
      spheres += 1;
    }
    for (const DemPack& pk : s.dem.packs) {
      const double r = pk.radius;
      const double pitch = 2 * r * pk.spacing;
      double n = 1;
      for (int k = 0; k < 3; ++k) {
        const double span = pk.max[k] - pk.min[k];
        n *= std::max(0.0, std::floor((span - 2 * r) / pitch) + 1);
      }
      const auto c = pk.count;
      spheres += c > 0 ? std::min<double>(static_cast<double>(c), n) : n;
      r_min = std::min(r_min, r);
      dem_mat = &s.material(pk.material);
    }
    t += fmt::format("DEM: about {:.0f} spheres\n", spheres);
  } else {
    const FemBlock& b = s.fem.value().block;  // the loader requires [fem] for kind "fem"
    t += fmt::format("FE block: {} x {} x {} m, {} x {} x {} hex20, dt {} s\n", b.size[0],
                     b.size[1], b.size[2], b.elements[0], b.elements[1], b.elements[2], s.time.dt);
  }
  if (dem_mat != nullptr && spheres > 0) {
    const double dt = s.kind != "track" && s.time.dt > 0
                          ? s.time.dt
                          : s.time.dem_dt_factor *
                                granular::rayleigh_time_step(detail::dem_material(*dem_mat), r_min);
    const double steps = s.time.duration / dt;
    t += fmt::format("DEM step: {:.4g} s (eq. 7-8 with R_min {:.4g} m), {:.4g} steps\n", dt, r_min,
                     steps);
    const double cycle_time = s.load && s.kind == "track" ? s.load->period() : 0.0;
    t += fmt::format(
        "estimated wall time per thread-equivalent: {}{}the loaded stage {:.0f} s (at {:.0e} "
        "sphere-steps/s per thread{})\n",
        pour_note,
        cycle_time > 0.0 ? fmt::format("each load cycle {:.0f} s, ",
                                       spheres * cycle_time / dt / kAssumedSphereStepsPerThread)
                         : std::string(),
        spheres * steps / kAssumedSphereStepsPerThread, kAssumedSphereStepsPerThread,
        pour_note.empty()
            ? std::string()
            : fmt::format(", the DEM-only pour at {:.1e}", kAssumedPourSphereStepsPerThread));
  }
  return t;
}

}  // namespace trackbed::app
