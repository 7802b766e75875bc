#include "trackbed/app/check.hpp"

#include "dem_common.hpp"
#include "fe_material.hpp"
#include "trackbed/app/track_mesh.hpp"

#include <fmt/format.h>
#include <trackbed/continuum/model.hpp>
#include <trackbed/granular/material.hpp>

#include <cmath>
#include <map>
#include <memory>

namespace trackbed::app {

namespace {

/// A key (or table) that does nothing for a kind, and what to use instead.
struct IgnoredKey {
  const char* key;
  const char* instead;
};

const std::vector<IgnoredKey>& ignored_keys(const std::string& kind) {
  static const std::map<std::string, std::vector<IgnoredKey>> table = {
      {"track",
       {{"time.dt",
         "its DEM step is time.dem_dt_factor x t_max of eq. (7)-(8) and its FE step "
         "time.fe_dem_ratio DEM steps"},
        {"dem", "[dem] builds the DEM-only model of kind \"dem\""},
        {"fem", "[fem] builds the FEM-only model of kind \"fem\""}}},
      {"dem",
       {{"geometry", "the DEM model is its [[dem.sphere]], [[dem.pack]] and [[dem.plane]]"},
        {"ballast", "the DEM model is its [[dem.sphere]], [[dem.pack]] and [[dem.plane]]"},
        {"mesh", "it has no FE mesh"},
        {"boundary", "it has no FE mesh; walls are [[dem.plane]]"},
        {"sleeper", "it has no sleeper"},
        {"rest", "it has no pour or seating"},
        {"damping", "it has no FE substructure; use dem.local_damping"},
        {"observation", "probes are [[dem.probe]]"},
        {"fem", "[fem] builds the FEM-only model of kind \"fem\""},
        {"time.fe_dem_ratio", "it has no FE steps"},
        {"time.face_motion", "it has no FE surface"},
        {"time.seat_duration", "it has no sleeper"},
        {"time.newton_tolerance", "it has no FE substructure"},
        {"output.plastic_strain_threshold", "it has no FE substructure"}}},
      {"fem",
       {{"geometry", "the FE model is its [fem.block]"},
        {"ballast", "it has no DEM"},
        {"mesh", "the FE model is its [fem.block]"},
        {"sleeper", "it has no sleeper"},
        {"rest", "it has no DEM"},
        {"damping", "use fem.rayleigh_alpha and fem.rayleigh_beta"},
        {"observation", "probes are [[fem.probe]]"},
        {"dem", "[dem] builds the DEM-only model of kind \"dem\""},
        {"time.dem_dt_factor", "its step is time.dt"},
        {"time.fe_dem_ratio", "it has no DEM"},
        {"time.face_motion", "it has no DEM"},
        {"time.seat_duration", "it has no sleeper"},
        {"time.newton_tolerance", "its Newton iteration takes the library's tolerances"},
        {"output.vtk_fields", "it writes no particles"},
        {"output.force_threshold", "it writes no force chains"},
        {"output.force_chains", "it writes no force chains"}}},
  };
  static const std::vector<IgnoredKey> none;
  const auto it = table.find(kind);
  return it == table.end() ? none : it->second;
}

/// Whether the user wrote `node` (defaults filled in by the schema have no source line).
bool written(const toml::node* node) { return node != nullptr && node->source().begin.line != 0; }

const toml::node* at(const Scenario& s, const std::string& dotted) {
  return s.table.at_path(dotted).node();
}

void add(std::vector<SchemaIssue>& list, const Scenario& s, const std::string& dotted,
         const std::string& message) {
  list.push_back(issue_at(at(s, dotted), s.file.string(), dotted, message));
}

void check_ignored_keys(const Scenario& s, CheckReport& r) {
  for (const auto& k : ignored_keys(s.kind)) {
    if (!written(at(s, k.key))) continue;
    add(r.warnings, s, k.key,
        fmt::format("does nothing for scenario.kind = \"{}\" ({}); remove it", s.kind, k.instead));
  }
}

/// A CSV history must cover every time the run asks for when beyond = "error".
void check_csv_coverage(const Scenario& s, CheckReport& r) {
  const auto* csv = dynamic_cast<const CsvLoad*>(s.load.get());
  if (csv == nullptr || csv->beyond() != CsvBeyond::kError || s.kind == "dem") return;
  // The track model also samples one period for its peak force.
  const double end = s.kind == "track" ? std::max(s.time.duration, csv->period()) : s.time.duration;
  const double t0 = csv->first_time(), t1 = csv->last_time();
  if (t0 <= 0.0 && t1 >= end) return;
  const std::string need = s.time.given_duration > 0.0
                               ? fmt::format("0 .. {:g} s (time.duration)", end)
                               : fmt::format("0 .. {:g} s ({} cycle(s) x the period {:g} s)", end,
                                             s.time.cycles, csv->period());
  add(r.errors, s, "load.csv.file",
      fmt::format("'{}' covers {:g} .. {:g} s but the run needs {}; with load.csv.beyond = "
                  "\"error\" it would stop at t = {:g} s. Extend the table, set load.csv.beyond = "
                  "\"hold\" or \"repeat\", or run fewer cycles (time.cycles)",
                  csv->source(), t0, t1, need, t0 > 0.0 ? 0.0 : t1));
}

/// The DEM-only model's explicit time.dt against eq. (7)'s bound t_max of its
/// smallest sphere of each material.
void check_dem_time_step(const Scenario& s, CheckReport& r) {
  if (s.kind != "dem") return;
  const double dt = s.time.dt;
  if (!(dt > 0.0)) return;
  std::map<std::string, double> r_min;  // per material [m]
  auto note = [&r_min](const std::string& m, double radius) {
    auto [it, fresh] = r_min.emplace(m, radius);
    if (!fresh) it->second = std::min(it->second, radius);
  };
  for (const DemSphere& sp : s.dem.spheres) note(sp.material, sp.radius);
  for (const DemPack& pk : s.dem.packs) note(pk.material, pk.radius);
  double t_max = INFINITY, radius = 0.0;
  std::string material;
  for (const auto& [m, rad] : r_min) {
    const double t = granular::rayleigh_time_step(detail::dem_material(s.material(m)), rad);
    if (t < t_max) {
      t_max = t;
      radius = rad;
      material = m;
    }
  }
  if (!std::isfinite(t_max)) return;
  const double alpha = s.time.dem_dt_factor;
  const std::string bound = fmt::format(
      "the stable bound t_max = {:.4g} s of eq. (7) (material '{}', smallest radius {:g} m)", t_max,
      material, radius);
  if (dt > t_max) {
    add(r.errors, s, "time.dt",
        fmt::format("{:g} s is {:.3g}x {}: the explicit DEM would blow up. Give time.dt <= {:.4g} "
                    "s (time.dem_dt_factor {:g} x t_max), or 0 for eq. (7)-(8)",
                    dt, dt / t_max, bound, alpha * t_max, alpha));
  } else if (dt > alpha * t_max) {
    add(r.warnings, s, "time.dt",
        fmt::format("{:g} s is {:.3g} of {}, above time.dem_dt_factor = {:g}: dense packs need "
                    "0.2; give time.dt <= {:.4g} s, or 0 for eq. (7)-(8)",
                    dt, dt / t_max, bound, alpha, alpha * t_max));
  }
}

/// The track model's FE side: the mesh (read and validated), a material for
/// each block, the face set under the ballast, every element's geometry and
/// the observation points' elements.
void check_track_fe(const Scenario& s, CheckReport& r) {
  if (s.kind != "track") return;
  const bool imported = s.mesh.source != "generated";
  const std::string mesh_key = imported ? "mesh.file" : "mesh";
  const std::string where = imported ? s.mesh.file.string() : std::string("generated");
  continuum::Mesh mesh;
  try {
    mesh = build_track_mesh(s);
  } catch (const ScenarioError& e) {
    r.errors.insert(r.errors.end(), e.issues().begin(), e.issues().end());
    return;
  } catch (const std::exception& e) {
    add(r.errors, s, mesh_key, e.what());
    return;
  }
  const std::string support = s.ballast.shoulders == "held" ? "embankment_top" : "ballast_support";
  if (!mesh.face_sets.contains(support)) {
    std::string have;
    for (const auto& [name, set] : mesh.face_sets) have += (have.empty() ? "" : ", ") + name;
    add(r.errors, s, mesh_key,
        fmt::format(
            "mesh '{}' has no face set '{}' (it has: {}), which ballast.shoulders = "
            "\"{}\" needs as the DEM boundary under the ballast; add it ({} of the "
            "embankment's top faces{}) or use mesh.source = \"generated\"",
            where, support, have.empty() ? "none" : have, s.ballast.shoulders,
            s.mesh.source == "gmsh" ? "a physical surface" : "a *SURFACE",
            support == "embankment_top" ? "" : ", the embankment slopes and the foundation top"));
  }
  std::vector<continuum::Region> regions;
  bool materials_ok = true;
  for (const auto& b : mesh.block_names) {
    try {
      const Material& m = s.material(b);
      regions.push_back(continuum::Region{fe_material(m), m.density});
    } catch (const ScenarioError& e) {
      for (auto i : e.issues()) {
        i.message = fmt::format("mesh '{}' has the element block '{}': {}", where, b, i.message);
        r.errors.push_back(std::move(i));
      }
      materials_ok = false;
    }
  }
  if (!materials_ok) return;
  std::unique_ptr<continuum::Model> model;
  try {
    model = std::make_unique<continuum::Model>(std::move(mesh), regions);
  } catch (const std::exception& e) {
    add(r.errors, s, mesh_key, fmt::format("mesh '{}': {}", where, e.what()));
    return;
  }
  const double w = s.geometry.slice_width;
  const double y = s.observation_points.empty() ? 0.5 * w : s.observation_points.front().y();
  if (y < 0.0 || y > w) {
    add(r.errors, s, "observation.y",
        fmt::format("y = {:g} m is outside the slice 0 <= y <= geometry.slice_width = {:g} m: "
                    "all {} observation points would lie outside the FE mesh; give 0 < y < {:g} "
                    "(0: mid-slice)",
                    y, w, s.observation_points.size(), w));
    return;
  }
  const std::size_t per_layer = s.observation_points.size() / 2;
  for (std::size_t i = 0; i < s.observation_points.size(); ++i) {
    const Eigen::Vector3d& p = s.observation_points[i];
    if (model->locate(p)) continue;
    const std::size_t k = per_layer > 0 ? i % per_layer : i;
    add(r.errors, s, fmt::format("observation.x[{}]", k),
        fmt::format("observation point {} ({:g}, {:g}, {:g}) m on the {} top lies outside the FE "
                    "mesh ({}); move observation.x[{}] onto the mesh, or make the mesh and "
                    "[geometry] agree",
                    i + 1, p.x(), p.y(), p.z(), i < per_layer ? "embankment" : "foundation", where,
                    k));
  }
}

}  // namespace

CheckReport check_scenario(const Scenario& s) {
  CheckReport r;
  check_ignored_keys(s, r);
  check_csv_coverage(s, r);
  check_dem_time_step(s, r);
  check_track_fe(s, r);
  return r;
}

std::string format_warnings(const CheckReport& report) {
  std::string t;
  for (const auto& w : report.warnings) t += "warning: " + w.format() + "\n";
  return t;
}

}  // namespace trackbed::app
