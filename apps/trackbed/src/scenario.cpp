// Scenario files: parse_scenario and load_scenario (validated against scenario_schema(),
// scenario_schema.cpp) and the Scenario's typed look-ups.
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

double Scenario::number(const std::string& dotted) const {
  return table.at_path(dotted).value<double>().value();
}
std::int64_t Scenario::integer(const std::string& dotted) const {
  return table.at_path(dotted).value<std::int64_t>().value();
}
std::string Scenario::string(const std::string& dotted) const {
  return table.at_path(dotted).value<std::string>().value();
}
bool Scenario::boolean(const std::string& dotted) const {
  return table.at_path(dotted).value<bool>().value();
}
std::filesystem::path Scenario::path(const std::string& dotted) const {
  std::filesystem::path p = string(dotted);
  if (p.is_relative()) p = file.parent_path() / p;
  return p;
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

  // Typed views and the rules that involve several keys.
  s.name = s.string("scenario.name");
  s.kind = s.string("scenario.kind");
  s.seed = static_cast<std::uint64_t>(s.integer("scenario.seed"));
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
      mat.friction = m["friction"].value<double>().value_or(0);
      mat.restitution = m["restitution"].value<double>().value_or(0);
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
    const std::string n = s.string(key);
    for (const auto& m : s.materials) {
      if (m.name == n) return;
    }
    fail(key, fmt::format("material '{}' is not defined; add a [materials.{}] table", n, n));
  };

  s.time.cycles = static_cast<int>(s.integer("time.cycles"));
  s.time.dem_dt_factor = s.number("time.dem_dt_factor");
  s.time.fe_dem_ratio = static_cast<int>(s.integer("time.fe_dem_ratio"));
  s.time.seat_duration = s.number("time.seat_duration");

  s.output.csv_interval = s.number("output.csv_interval");
  s.output.vtk_interval = s.number("output.vtk_interval");
  for (auto&& f : *s.table.at_path("output.vtk_fields").as_array()) {
    s.output.vtk_fields.push_back(f.value<std::string>().value());
  }
  s.output.force_threshold = s.number("output.force_threshold");
  s.output.force_chains = s.boolean("output.force_chains");
  s.output.checkpoint_interval = s.number("output.checkpoint_interval");
  s.output.figures = s.boolean("output.figures");

  // Load history.
  s.load_type = s.string("load.type");
  try {
    if (s.load_type == "train") {
      TrainSpec t;
      t.speed = s.number("load.train.speed_kmh") / 3.6;
      t.cars = static_cast<int>(s.integer("load.train.cars"));
      t.car_length = s.number("load.train.car_length");
      t.bogie_spacing = s.number("load.train.bogie_spacing");
      t.axle_spacing = s.number("load.train.axle_spacing");
      t.beta = beam_wavenumber(s.number("load.train.rail_bending_stiffness"),
                               s.number("load.train.track_modulus"));
      const auto given = s.table.at_path("load.train.peak_force").value<double>();
      s.slice_load =
          slice_load(s.number("load.train.wheel_load"), s.number("load.train.distribution_factor"),
                     t.beta, s.number("load.train.sleeper_spacing"),
                     static_cast<int>(s.integer("load.train.rail_seats")),
                     s.number("geometry.slice_width"), given.value_or(0.0));
      t.peak_force = s.slice_load->slice_force;
      t.frequency = s.number("load.train.frequency");
      t.lead_distance = s.number("load.train.lead_distance");
      t.uplift = s.boolean("load.train.uplift");
      s.load = std::make_shared<TrainPassageLoad>(t);
    } else if (s.load_type == "haversine") {
      if (!at("load.haversine")) {
        fail("load",
             "load.type = \"haversine\" needs a [load.haversine] table (amplitude, mean, "
             "frequency)");
      } else {
        s.load = std::make_shared<HaversineLoad>(s.number("load.haversine.amplitude"),
                                                 s.number("load.haversine.mean"),
                                                 s.number("load.haversine.frequency"));
      }
    } else if (s.load_type == "csv") {
      if (!at("load.csv")) {
        fail("load", "load.type = \"csv\" needs a [load.csv] table with at least `file`");
      } else {
        const std::string b = s.string("load.csv.beyond");
        s.load = std::make_shared<CsvLoad>(s.path("load.csv.file").string(),
                                           s.string("load.csv.time_column"),
                                           s.string("load.csv.force_column"),
                                           b == "hold"     ? CsvBeyond::kHold
                                           : b == "repeat" ? CsvBeyond::kRepeat
                                                           : CsvBeyond::kError,
                                           s.number("load.csv.period"), s.number("load.csv.scale"));
      }
    }
  } catch (const std::exception& e) {
    fail("load", e.what());
  }
  const double period = s.load ? s.load->period() : 0.0;
  s.time.duration = s.number("time.duration");
  if (s.time.duration == 0.0) s.time.duration = s.time.cycles * period;

  if (s.kind == "track") {
    for (const char* m : {"ballast", "sleeper", "embankment", "foundation"}) {
      if (!s.table.at_path(std::string("materials.") + m).is_table()) {
        fail("materials", fmt::format("the track model needs [materials.{}]", m));
      }
    }
    need_material("ballast.material");
    need_material("sleeper.material");
    const double eb = s.number("geometry.embankment_bottom_width");
    const double et = s.number("geometry.embankment_top_width");
    const double bb = s.number("geometry.ballast_bottom_width");
    const double bt = s.number("geometry.ballast_top_width");
    const double fl = s.number("geometry.foundation_length");
    if (et > eb) fail("geometry.embankment_top_width", "must be <= embankment_bottom_width");
    if (bt > bb) fail("geometry.ballast_top_width", "must be <= ballast_bottom_width");
    if (bb > et)
      fail("geometry.ballast_bottom_width",
           "must be <= embankment_top_width (ballast sits on the embankment top)");
    if (eb > fl) fail("geometry.embankment_bottom_width", "must be <= foundation_length");
    if (s.number("sleeper.width") > s.number("geometry.slice_width") + 1e-12) {
      fail("sleeper.width", "must be <= geometry.slice_width");
    }
    if (s.number("sleeper.length") > bt + 1e-12) {
      fail("sleeper.length", "must be <= geometry.ballast_top_width");
    }
    if (!s.load) fail("load.type", "the track model needs a load: train, haversine or csv");
    if (!(s.number("damping.frequencies[0]") < s.number("damping.frequencies[1]"))) {
      fail("damping.frequencies", "give two frequencies f1 < f2 [Hz]");
    }
    const double seat_min = 0.05 + 3.0 * s.number("rest.interval");
    if (s.time.seat_duration < seat_min) {
      fail("time.seat_duration",
           fmt::format("{} s is too short to seat the sleeper: the preload ramps in over 0.05 s "
                       "and the rest test needs two checks rest.interval apart; give at least "
                       "{:.3g} s",
                       s.time.seat_duration, seat_min));
    }
    if (s.string("mesh.source") != "generated" && s.string("mesh.file").empty()) {
      fail("mesh.file", "mesh.source = \"" + s.string("mesh.source") + "\" needs mesh.file");
    }
    const auto* grad = s.table.at_path("ballast.gradation").as_array();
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
    const double fh = s.number("geometry.foundation_height");
    const double eh = s.number("geometry.embankment_height");
    double y = s.number("observation.y");
    if (y == 0.0) y = 0.5 * s.number("geometry.slice_width");
    const auto* xs = s.table.at_path("observation.x").as_array();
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
    const auto* spheres = s.table.at_path("dem.sphere").as_array();
    const auto* packs = s.table.at_path("dem.pack").as_array();
    if ((!spheres || spheres->empty()) && (!packs || packs->empty())) {
      fail("dem", "a DEM model needs at least one [[dem.sphere]] or [[dem.pack]]");
    }
    for (const char* lst : {"dem.sphere", "dem.plane", "dem.pack"}) {
      if (const auto* a = s.table.at_path(lst).as_array()) {
        for (std::size_t i = 0; i < a->size(); ++i)
          need_material(fmt::format("{}[{}].material", lst, i));
      }
    }
    if (s.time.duration <= 0.0)
      fail("time.duration", "a DEM model needs time.duration > 0 (or a load with cycles)");
  } else if (s.kind == "fem") {
    if (!at("fem.block")) {
      fail("fem", "an FEM model needs a [fem.block] table (size, elements, material)");
    } else {
      need_material("fem.block.material");
    }
    if (s.time.duration <= 0.0)
      fail("time.duration", "an FEM model needs time.duration > 0 (or a load with cycles)");
    if (s.number("time.dt") <= 0.0) fail("time.dt", "an FEM model needs the FE step time.dt > 0");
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