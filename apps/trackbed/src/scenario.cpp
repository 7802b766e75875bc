// Scenario files: parse_scenario and load_scenario (validated against scenario_schema(),
// scenario_schema.cpp), read once into the typed sections (scenario_*.hpp).
#include "trackbed/app/scenario.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>

namespace trackbed::app {

namespace {

constexpr double kGravity = 9.81;  // [m/s^2], for unit_weight -> density

const toml::node* find_node(const toml::table& t, const std::string& dotted) {
  return t.at_path(dotted).node();
}

// Typed reads of the validated, default-filled table: validation guarantees
// each key's presence and type, so a failed read is a schema bug.
double number(const toml::table& t, const std::string& dotted) {
  return t.at_path(dotted).value<double>().value();
}
std::int64_t integer(const toml::table& t, const std::string& dotted) {
  return t.at_path(dotted).value<std::int64_t>().value();
}
std::string string(const toml::table& t, const std::string& dotted) {
  return t.at_path(dotted).value<std::string>().value();
}
bool boolean(const toml::table& t, const std::string& dotted) {
  return t.at_path(dotted).value<bool>().value();
}
/// A path key, resolved relative to the scenario file's folder.
std::filesystem::path path(const toml::table& t, const std::filesystem::path& file,
                           const std::string& dotted) {
  std::filesystem::path p = string(t, dotted);
  if (p.is_relative()) p = file.parent_path() / p;
  return p;
}
Eigen::Vector3d vec3(const toml::table& t, const std::string& dotted) {
  return {number(t, dotted + "[0]"), number(t, dotted + "[1]"), number(t, dotted + "[2]")};
}
std::size_t list_size(const toml::table& t, const std::string& dotted) {
  const auto* a = t.at_path(dotted).as_array();
  return a ? a->size() : 0;
}

Geometry read_geometry(const toml::table& t) {
  Geometry g;
  g.slice_width = number(t, "geometry.slice_width");
  g.ballast_bottom_width = number(t, "geometry.ballast_bottom_width");
  g.ballast_top_width = number(t, "geometry.ballast_top_width");
  g.ballast_height = number(t, "geometry.ballast_height");
  g.embankment_bottom_width = number(t, "geometry.embankment_bottom_width");
  g.embankment_top_width = number(t, "geometry.embankment_top_width");
  g.embankment_height = number(t, "geometry.embankment_height");
  g.foundation_length = number(t, "geometry.foundation_length");
  g.foundation_height = number(t, "geometry.foundation_height");
  return g;
}

Ballast read_ballast(const toml::table& t) {
  Ballast b;
  b.template_count = static_cast<int>(integer(t, "ballast.template_count"));
  b.spheres_per_clump = static_cast<int>(integer(t, "ballast.spheres_per_clump"));
  for (auto&& row : *t.at_path("ballast.gradation").as_array()) {
    const auto* r = row.as_array();
    b.sieve_sizes.push_back(r->get(0)->value<double>().value() * 1e-3);  // mm -> m
    b.passing.push_back(r->get(1)->value<double>().value() / 100.0);     // % -> fraction
  }
  b.elongation = number(t, "ballast.elongation");
  b.flatness = number(t, "ballast.flatness");
  b.size_factor = number(t, "ballast.size_factor");
  b.settle_duration = number(t, "ballast.settle_duration");
  b.pour_friction = number(t, "ballast.pour_friction");
  b.pour_young_modulus = number(t, "ballast.pour_young_modulus");
  b.pour_stiffening_time = number(t, "ballast.pour_stiffening_time");
  b.shoulders = string(t, "ballast.shoulders");
  b.local_damping = number(t, "ballast.local_damping");
  b.vibration_duration = number(t, "ballast.vibration_duration");
  b.cache = boolean(t, "ballast.cache");
  b.material = string(t, "ballast.material");
  return b;
}

TrackMesh read_mesh(const toml::table& t, const std::filesystem::path& file) {
  TrackMesh m;
  m.source = string(t, "mesh.source");
  m.file = path(t, file, "mesh.file");
  m.elements_x_side = static_cast<int>(integer(t, "mesh.elements_x_side"));
  m.elements_x_embankment = static_cast<int>(integer(t, "mesh.elements_x_embankment"));
  m.elements_y = static_cast<int>(integer(t, "mesh.elements_y"));
  m.elements_z_foundation = static_cast<int>(integer(t, "mesh.elements_z_foundation"));
  m.elements_z_embankment = static_cast<int>(integer(t, "mesh.elements_z_embankment"));
  m.integration = string(t, "mesh.integration");
  return m;
}

SectionSpec read_section(const toml::table& t) {
  SectionSpec s;
  s.sleepers = static_cast<int>(integer(t, "section.sleepers"));
  s.elements_per_span = static_cast<int>(integer(t, "section.elements_per_span"));
  s.end_seats = static_cast<int>(integer(t, "section.end_seats"));
  s.cribs = boolean(t, "section.cribs");
  s.half = boolean(t, "section.half");
  s.end_ground = string(t, "section.end_ground");
  s.pad_stiffness = number(t, "section.pad_stiffness");
  s.pad_damping = number(t, "section.pad_damping");
  s.ballast_damping = number(t, "section.ballast_damping");
  s.end_stiffness = string(t, "section.end_stiffness");
  s.end_seats_auto = s.end_seats < 0;
  return s;
}

Sleeper read_sleeper(const toml::table& t) {
  Sleeper s;
  s.length = number(t, "sleeper.length");
  s.width = number(t, "sleeper.width");
  s.height = number(t, "sleeper.height");
  s.material = string(t, "sleeper.material");
  s.preload_fraction = number(t, "sleeper.preload_fraction");
  s.vertical_only = boolean(t, "sleeper.vertical_only");
  return s;
}

RestTest read_rest(const toml::table& t) {
  RestTest r;
  r.kinetic_energy = number(t, "rest.kinetic_energy");
  r.unbalanced_force = number(t, "rest.unbalanced_force");
  r.max_speed = number(t, "rest.max_speed");
  r.reaction_tolerance = number(t, "rest.reaction_tolerance");
  r.interval = number(t, "rest.interval");
  r.require = boolean(t, "rest.require");
  return r;
}

Damping read_damping(const toml::table& t) {
  Damping d;
  d.ratio = number(t, "damping.ratio");
  d.frequencies = {number(t, "damping.frequencies[0]"), number(t, "damping.frequencies[1]")};
  if (const auto a = t.at_path("damping.rayleigh_alpha").value<double>()) d.rayleigh_alpha = *a;
  if (const auto b = t.at_path("damping.rayleigh_beta").value<double>()) d.rayleigh_beta = *b;
  return d;
}

Observation read_observation(const toml::table& t) {
  Observation o;
  for (auto&& x : *t.at_path("observation.x").as_array()) o.x.push_back(x.value<double>().value());
  o.y = number(t, "observation.y");
  return o;
}

BoundaryConditions read_boundary(const toml::table& t) {
  return {string(t, "boundary.x_faces"), string(t, "boundary.y_faces"),
          string(t, "boundary.bottom")};
}

LoadParameters read_load(const toml::table& t, const std::filesystem::path& file) {
  LoadParameters l;
  l.type = string(t, "load.type");
  TrainParameters& tr = l.train;
  tr.speed = number(t, "load.train.speed_kmh") / 3.6;  // km/h -> m/s
  tr.cars = static_cast<int>(integer(t, "load.train.cars"));
  tr.car_length = number(t, "load.train.car_length");
  tr.bogie_spacing = number(t, "load.train.bogie_spacing");
  tr.axle_spacing = number(t, "load.train.axle_spacing");
  tr.rail_bending_stiffness = number(t, "load.train.rail_bending_stiffness");
  tr.track_modulus = number(t, "load.train.track_modulus");
  tr.wheel_load = number(t, "load.train.wheel_load");
  tr.distribution_factor = number(t, "load.train.distribution_factor");
  tr.sleeper_spacing = number(t, "load.train.sleeper_spacing");
  tr.rail_seats = static_cast<int>(integer(t, "load.train.rail_seats"));
  tr.peak_force = t.at_path("load.train.peak_force").value<double>();
  tr.frequency = number(t, "load.train.frequency");
  tr.lead_distance = number(t, "load.train.lead_distance");
  tr.uplift = boolean(t, "load.train.uplift");
  if (find_node(t, "load.haversine")) {
    l.haversine =
        HaversineParameters{number(t, "load.haversine.amplitude"), number(t, "load.haversine.mean"),
                            number(t, "load.haversine.frequency")};
  }
  if (find_node(t, "load.csv")) {
    CsvParameters c;
    c.file = path(t, file, "load.csv.file");
    c.time_column = string(t, "load.csv.time_column");
    c.force_column = string(t, "load.csv.force_column");
    c.beyond = string(t, "load.csv.beyond");
    c.period = number(t, "load.csv.period");
    c.scale = number(t, "load.csv.scale");
    l.csv = std::move(c);
  }
  return l;
}

DemPrimitives read_dem(const toml::table& t) {
  DemPrimitives d;
  d.gravity = vec3(t, "dem.gravity");
  d.local_damping = number(t, "dem.local_damping");
  for (std::size_t i = 0; i < list_size(t, "dem.sphere"); ++i) {
    const std::string p = fmt::format("dem.sphere[{}]", i);
    d.spheres.push_back({vec3(t, p + ".position"), vec3(t, p + ".velocity"), vec3(t, p + ".spin"),
                         number(t, p + ".radius"), string(t, p + ".material"),
                         boolean(t, p + ".fixed")});
  }
  for (std::size_t i = 0; i < list_size(t, "dem.plane"); ++i) {
    const std::string p = fmt::format("dem.plane[{}]", i);
    d.planes.push_back({vec3(t, p + ".point"), vec3(t, p + ".normal"), string(t, p + ".material")});
  }
  for (std::size_t i = 0; i < list_size(t, "dem.pack"); ++i) {
    const std::string p = fmt::format("dem.pack[{}]", i);
    d.packs.push_back({vec3(t, p + ".min"), vec3(t, p + ".max"), number(t, p + ".radius"),
                       number(t, p + ".spacing"), number(t, p + ".jitter"),
                       integer(t, p + ".count"), string(t, p + ".material")});
  }
  for (std::size_t i = 0; i < list_size(t, "dem.probe"); ++i) {
    const std::string p = fmt::format("dem.probe[{}]", i);
    d.probes.push_back({string(t, p + ".name"), string(t, p + ".what"), integer(t, p + ".index")});
  }
  return d;
}

FemPrimitives read_fem(const toml::table& t) {
  FemPrimitives f;
  f.block.size = vec3(t, "fem.block.size");
  f.block.elements = {number(t, "fem.block.elements[0]"), number(t, "fem.block.elements[1]"),
                      number(t, "fem.block.elements[2]")};
  f.block.material = string(t, "fem.block.material");
  for (int k = 0; k < 4; ++k)
    f.load_patch[static_cast<std::size_t>(k)] = number(t, fmt::format("fem.load_patch[{}]", k));
  f.gravity = boolean(t, "fem.gravity");
  f.rayleigh_alpha = number(t, "fem.rayleigh_alpha");
  f.rayleigh_beta = number(t, "fem.rayleigh_beta");
  for (std::size_t i = 0; i < list_size(t, "fem.probe"); ++i) {
    const std::string p = fmt::format("fem.probe[{}]", i);
    f.probes.push_back({string(t, p + ".name"), vec3(t, p + ".point")});
  }
  return f;
}

// The schema's key `name` of [materials.<name>] (for its own missing-key message).
const KeySpec& material_key(const std::string& name) {
  for (const auto& k : scenario_schema().keys) {
    if (k.name != "materials") continue;
    for (const auto& m : k.table->map_of->keys)
      if (m.name == name) return m;
  }
  throw std::logic_error("scenario schema: no key materials.<name>." + name);
}

}  // namespace

const Material& Scenario::material(const std::string& n) const {
  for (const auto& m : materials) {
    if (m.name == n) return m;
  }
  std::string have;
  for (const auto& m : materials) have += (have.empty() ? "" : ", ") + m.name;
  throw ScenarioError({issue_at(find_node(table, "materials"), file.string(), "materials." + n,
                                fmt::format("material '{}' is used but not defined; defined: {}. "
                                            "Add a [materials.{}] table",
                                            n, have.empty() ? "none" : have, n))});
}

Scenario parse_scenario(std::string_view text, const std::filesystem::path& file) {
  Scenario s;
  s.file = file;
  const std::string fname = file.string();
  try {
    s.table = toml::parse(text, fname);
  } catch (const toml::parse_error& e) {
    SchemaIssue i;
    i.file = fname;
    i.line = e.source().begin.line;
    i.column = e.source().begin.column;
    i.key = "(syntax)";
    i.message = std::string(e.description()) + "; fix the TOML syntax";
    throw ScenarioError({i});
  }
  std::vector<SchemaIssue> issues;
  validate_table(s.table, scenario_schema(), "", fname, issues);
  if (!issues.empty()) throw ScenarioError(std::move(issues));

  // The typed sections, read once from the validated, default-filled table,
  // then the rules that involve several keys.
  const toml::table& t = s.table;
  s.name = string(t, "scenario.name");
  s.kind = string(t, "scenario.kind");
  s.seed = static_cast<std::uint64_t>(integer(t, "scenario.seed"));
  s.geometry = read_geometry(t);
  s.ballast = read_ballast(t);
  s.mesh = read_mesh(t, file);
  s.boundary = read_boundary(t);
  s.sleeper = read_sleeper(t);
  s.section = read_section(t);
  s.rest = read_rest(t);
  s.damping = read_damping(t);
  s.observation = read_observation(t);
  s.load_parameters = read_load(t, file);
  s.dem = read_dem(t);
  if (find_node(t, "fem")) s.fem = read_fem(t);
  auto at = [&](const std::string& dotted) { return find_node(s.table, dotted); };
  auto fail = [&](const std::string& dotted, const std::string& msg) {
    issues.push_back(issue_at(at(dotted), fname, dotted, msg));
  };
  if (const auto* mats = s.table["materials"].as_table()) {
    for (auto&& [k, v] : *mats) {
      const auto& m = *v.as_table();
      Material mat;
      mat.name = std::string(k.str());
      const std::string p = "materials." + mat.name;
      const auto dens = m["density"].value<double>();
      const auto gam = m["unit_weight"].value<double>();
      if (dens.has_value() == gam.has_value()) {
        fail(p, dens ? "give either density or unit_weight, not both"
                     : "missing density [kg/m^3] or unit_weight [N/m^3]: give exactly one");
      }
      mat.density = dens ? *dens : gam.value_or(0.0) / kGravity;
      mat.young_modulus = m["young_modulus"].value<double>().value_or(0);
      mat.poisson_ratio = m["poisson_ratio"].value<double>().value_or(0);
      mat.rigid = m["rigid"].value<bool>().value_or(false);
      // E and v: required of an elastic material, refused for a rigid one (E = +infinity).
      for (const char* k : {"young_modulus", "poisson_ratio"}) {
        if (!mat.rigid && !m.contains(k)) {
          issues.push_back(missing_key_issue(at(p), fname, p + "." + k, material_key(k)));
        } else if (mat.rigid && m.contains(k)) {
          fail(p + "." + k,
               fmt::format("a rigid material (rigid = true) has E = +infinity and takes no {}: "
                           "remove {}, or set rigid = false for an elastic material",
                           k, k));
        }
      }
      mat.friction = m["friction"].value<double>().value_or(0);
      mat.restitution = m["restitution"].value<double>().value_or(0);
      mat.reference_impact_speed = m["reference_impact_speed"].value<double>().value_or(0);
      mat.contact_law = m["contact_law"].value<std::string>().value_or("");
      mat.normal_stiffness = m["normal_stiffness"].value<double>().value_or(0);
      mat.shear_stiffness = m["shear_stiffness"].value<double>().value_or(0);
      mat.model = m["model"].value<std::string>().value_or("");
      mat.cohesion = m["cohesion"].value<double>().value_or(0);
      mat.friction_angle = m["friction_angle"].value<double>().value_or(0) * std::numbers::pi / 180;
      mat.dilation_angle = m["dilation_angle"].value<double>().value_or(0) * std::numbers::pi / 180;
      if (mat.dilation_angle > mat.friction_angle) {
        fail(p + ".dilation_angle", "dilation angle must not exceed the friction angle");
      }
      if (mat.model == "drucker_prager" && mat.cohesion <= 0.0 && mat.friction_angle <= 0.0) {
        fail(p + ".model", "drucker_prager needs cohesion > 0 or friction_angle > 0");
      }
      s.materials.push_back(std::move(mat));
    }
  }
  auto need_material = [&](const std::string& key) {
    const std::string n = string(t, key);
    for (const auto& m : s.materials) {
      if (m.name == n) return;
    }
    fail(key, fmt::format("material '{}' is not defined; add a [materials.{}] table", n, n));
  };
  // A rigid material is a wall's only: refuse it where the material `key` names must
  // deform (`what`: stones, spheres, an FE block).
  auto need_elastic = [&](const std::string& key, const std::string& n, const std::string& what) {
    for (const auto& m : s.materials) {
      if (m.name != n || !m.rigid) continue;
      fail(key, fmt::format("material '{}' is rigid (materials.{}.rigid = true), but {} must "
                            "deform: a rigid material is for walls only (dem.plane, "
                            "sleeper.material). Give {} young_modulus and poisson_ratio instead "
                            "of rigid = true, or name an elastic material",
                            n, n, what, n));
    }
  };

  s.time.cycles = static_cast<int>(integer(t, "time.cycles"));
  s.time.dem_dt_factor = number(t, "time.dem_dt_factor");
  s.time.fe_dem_ratio = static_cast<int>(integer(t, "time.fe_dem_ratio"));
  s.time.face_motion = string(t, "time.face_motion");
  s.time.dt = number(t, "time.dt");
  s.time.seat_duration = number(t, "time.seat_duration");
  s.time.newton_tolerance = number(t, "time.newton_tolerance");

  s.output.csv_interval = number(t, "output.csv_interval");
  s.output.vtk_interval = number(t, "output.vtk_interval");
  for (auto&& f : *t.at_path("output.vtk_fields").as_array()) {
    s.output.vtk_fields.push_back(f.value<std::string>().value());
  }
  s.output.force_threshold = number(t, "output.force_threshold");
  s.output.plastic_strain_threshold = number(t, "output.plastic_strain_threshold");
  s.output.force_chains = boolean(t, "output.force_chains");
  s.output.checkpoint_interval = number(t, "output.checkpoint_interval");
  s.output.figures = boolean(t, "output.figures");

  // Load history.
  const LoadParameters& lp = s.load_parameters;
  try {
    if (lp.type == "train") {
      const TrainParameters& tp = lp.train;
      TrainSpec train;
      train.speed = tp.speed;
      train.cars = tp.cars;
      train.car_length = tp.car_length;
      train.bogie_spacing = tp.bogie_spacing;
      train.axle_spacing = tp.axle_spacing;
      train.beta = beam_wavenumber(tp.rail_bending_stiffness, tp.track_modulus);
      s.slice_load =
          slice_load(tp.wheel_load, tp.distribution_factor, train.beta, tp.sleeper_spacing,
                     tp.rail_seats, s.geometry.slice_width, tp.peak_force.value_or(0.0));
      train.peak_force = s.slice_load->slice_force;
      train.frequency = tp.frequency;
      train.lead_distance = tp.lead_distance;
      train.uplift = tp.uplift;
      s.load = std::make_shared<TrainPassageLoad>(train);
    } else if (lp.type == "haversine") {
      if (!lp.haversine) {
        fail("load",
             "load.type = \"haversine\" needs a [load.haversine] table (amplitude, mean, "
             "frequency)");
      } else {
        s.load = std::make_shared<HaversineLoad>(lp.haversine->amplitude, lp.haversine->mean,
                                                 lp.haversine->frequency);
      }
    } else if (lp.type == "csv") {
      if (!lp.csv) {
        fail("load", "load.type = \"csv\" needs a [load.csv] table with at least `file`");
      } else {
        const CsvParameters& c = *lp.csv;
        s.load = std::make_shared<CsvLoad>(c.file.string(), c.time_column, c.force_column,
                                           c.beyond == "hold"     ? CsvBeyond::kHold
                                           : c.beyond == "repeat" ? CsvBeyond::kRepeat
                                                                  : CsvBeyond::kError,
                                           c.period, c.scale);
      }
    }
  } catch (const std::exception& e) {
    fail("load", e.what());
  }
  const double period = s.load ? s.load->period() : 0.0;
  s.time.given_duration = number(t, "time.duration");
  s.time.duration = s.time.given_duration;
  if (s.time.duration == 0.0) s.time.duration = s.time.cycles * period;

  if (s.kind == "track") {
    for (const char* m : {"ballast", "sleeper", "embankment", "foundation"}) {
      if (!t.at_path(std::string("materials.") + m).is_table()) {
        fail("materials", fmt::format("the track model needs [materials.{}]", m));
      }
    }
    need_material("ballast.material");
    need_material("sleeper.material");
    need_elastic("ballast.material", s.ballast.material, "the ballast stones");
    for (const char* b : {"embankment", "foundation"})
      need_elastic(fmt::format("materials.{}.rigid", b), b, fmt::format("the FE {} block", b));
    const Geometry& g = s.geometry;
    const double eb = g.embankment_bottom_width;
    const double et = g.embankment_top_width;
    const double bb = g.ballast_bottom_width;
    const double bt = g.ballast_top_width;
    const double fl = g.foundation_length;
    if (et > eb) fail("geometry.embankment_top_width", "must be <= embankment_bottom_width");
    if (bt > bb) fail("geometry.ballast_top_width", "must be <= ballast_bottom_width");
    if (bb > et)
      fail("geometry.ballast_bottom_width",
           "must be <= embankment_top_width (ballast sits on the embankment top)");
    if (eb > fl) fail("geometry.embankment_bottom_width", "must be <= foundation_length");
    if (s.sleeper.width > g.slice_width + 1e-12) {
      fail("sleeper.width", "must be <= geometry.slice_width");
    }
    if (s.sleeper.length > bt + 1e-12) {
      fail("sleeper.length", "must be <= geometry.ballast_top_width");
    }
    if (const int n = s.section.sleepers; n > 1) {
      const double sp = s.load_parameters.train.sleeper_spacing;
      if (s.load_parameters.type != "train")
        fail("load.type", fmt::format("a section of {} sleepers (section.sleepers) is loaded by "
                                      "the train's wheels on its rail: give load.type = \"train\"",
                                      n));
      if (std::abs(g.slice_width - n * sp) > 1e-9 * n * sp)
        fail("geometry.slice_width",
             fmt::format("{} m does not hold section.sleepers = {} sleepers at "
                         "load.train.sleeper_spacing = {} m: give geometry.slice_width = {:g}",
                         g.slice_width, n, sp, n * sp));
      if (s.section.cribs && !(s.sleeper.height < g.ballast_height))
        fail("sleeper.height",
             fmt::format("{} m leaves no layer under the sleepers in a bed of "
                         "geometry.ballast_height = {} m with section.cribs (the bed's whole "
                         "height, the sleepers' top at its top): give a higher bed",
                         s.sleeper.height, g.ballast_height));
      if (s.section.half && !s.sleeper.vertical_only)
        fail("sleeper.vertical_only",
             "section.half cuts the sleepers at their symmetry plane, which they cannot leave "
             "or tilt about: give sleeper.vertical_only = true");
      if (s.section.end_seats < 0) {
        // 3 / beta past each end: the free end's effect has decayed to e^-3.
        const double beta = beam_wavenumber(s.load_parameters.train.rail_bending_stiffness,
                                            s.load_parameters.train.track_modulus);
        s.section.end_seats = static_cast<int>(std::ceil(3.0 / beta / sp - 1e-9));
      }
      if (!(s.sleeper.width < sp))
        fail("sleeper.width", fmt::format("{} m leaves no crib between sleepers {} m apart "
                                          "(load.train.sleeper_spacing): it must be smaller",
                                          s.sleeper.width, sp));
    }
    if (!s.load) fail("load.type", "the track model needs a load: train, haversine or csv");
    if (!(s.damping.frequencies[0] < s.damping.frequencies[1])) {
      fail("damping.frequencies", "give two frequencies f1 < f2 [Hz]");
    }
    const double seat_min = 0.05 + 3.0 * s.rest.interval;
    if (s.time.seat_duration < seat_min) {
      fail("time.seat_duration",
           fmt::format("{} s is too short to seat the sleeper: the preload ramps in over 0.05 s "
                       "and the rest test needs two checks rest.interval apart; give at least "
                       "{:.3g} s",
                       s.time.seat_duration, seat_min));
    }
    if (s.mesh.source != "generated" && string(t, "mesh.file").empty()) {
      fail("mesh.file", "mesh.source = \"" + s.mesh.source + "\" needs mesh.file");
    }
    const auto* grad = t.at_path("ballast.gradation").as_array();
    double prev_size = 0, prev_pass = -1;
    for (std::size_t i = 0; grad && i < grad->size(); ++i) {
      const auto* row = grad->get(i)->as_array();
      const double sz = row->get(0)->value<double>().value();
      const double ps = row->get(1)->value<double>().value();
      if (sz <= prev_size || ps < prev_pass || ps < 0 || ps > 100) {
        issues.push_back(issue_at(grad->get(i), fname, fmt::format("ballast.gradation[{}]", i),
                                  "sieve sizes must increase and percent passing must be "
                                  "non-decreasing within 0..100"));
      }
      prev_size = sz;
      prev_pass = ps;
    }
    // Observation points: 6 on the embankment top, then the same 6 on the foundation top.
    const double fh = g.foundation_height;
    const double eh = g.embankment_height;
    double y = s.observation.y;
    if (y == 0.0) y = 0.5 * g.slice_width;
    const auto* xs = t.at_path("observation.x").as_array();
    const double x0 = 0.5 * (fl - et), x1 = 0.5 * (fl + et);
    for (int layer = 0; layer < 2; ++layer) {
      for (std::size_t i = 0; i < xs->size(); ++i) {
        const double x = xs->get(i)->value<double>().value();
        if (layer == 0 && (x < x0 - 1e-12 || x > x1 + 1e-12)) {
          issues.push_back(
              issue_at(xs->get(i), fname, fmt::format("observation.x[{}]", i),
                       fmt::format("x = {} m is off the embankment top [{}, {}] m", x, x0, x1)));
        }
        s.observation_points.emplace_back(x, y, layer == 0 ? fh + eh : fh);
      }
    }
  } else if (s.kind == "dem") {
    if (s.dem.spheres.empty() && s.dem.packs.empty()) {
      fail("dem", "a DEM model needs at least one [[dem.sphere]] or [[dem.pack]]");
    }
    for (const char* lst : {"dem.sphere", "dem.plane", "dem.pack"}) {
      if (const auto* a = t.at_path(lst).as_array()) {
        for (std::size_t i = 0; i < a->size(); ++i) {
          const std::string key = fmt::format("{}[{}].material", lst, i);
          need_material(key);
          if (std::string(lst) != "dem.plane")
            need_elastic(
                key, string(t, key),
                fmt::format("the {} of {}[{}]",
                            std::string(lst) == "dem.sphere" ? "sphere" : "spheres", lst, i));
        }
      }
    }
    if (s.time.duration <= 0.0)
      fail("time.duration", "a DEM model needs time.duration > 0 (or a load with cycles)");
  } else if (s.kind == "fem") {
    if (!at("fem.block")) {
      fail("fem", "an FEM model needs a [fem.block] table (size, elements, material)");
    } else {
      need_material("fem.block.material");
      need_elastic("fem.block.material", string(t, "fem.block.material"), "the FE block");
    }
    if (s.time.duration <= 0.0)
      fail("time.duration", "an FEM model needs time.duration > 0 (or a load with cycles)");
    if (s.time.dt <= 0.0) fail("time.dt", "an FEM model needs the FE step time.dt > 0");
  }
  if (!issues.empty()) throw ScenarioError(std::move(issues));
  return s;
}

Scenario load_scenario(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) {
    throw ScenarioError({SchemaIssue{file.string(), 1, 1, "(file)",
                                     "cannot open the scenario file; check the path"}});
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_scenario(ss.str(), file);
}

}  // namespace trackbed::app