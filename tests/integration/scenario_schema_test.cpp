// Scenario validation: every refusal case of issue 7 item 2 with its message
// (file:line:column, the key, what is allowed), defaults filled in, and the
// reference scenarios/README.md in sync with the schema.
#include "trackbed/app/scenario.hpp"
#include "trackbed/app/track_newton.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

using namespace trackbed::app;

namespace {

const char* kDem = R"(# a sphere on a plane
[scenario]
name = "drop"
kind = "dem"

[materials.steel]
density = 7800
young_modulus = 2.0e11
poisson_ratio = 0.3

[load]
type = "none"

[time]
duration = 0.01

[[dem.sphere]]
position = [0.0, 0.0, 0.1]
radius = 0.01
material = "steel"

[[dem.plane]]
point = [0, 0, 0]
normal = [0, 0, 1]
material = "steel"
)";

/// Parses `text`, expects a refusal, and returns the message.
std::string refusal(const std::string& text) {
  try {
    (void)parse_scenario(text, "case.toml");
  } catch (const ScenarioError& e) {
    return e.what();
  }
  ADD_FAILURE() << "accepted:\n" << text;
  return {};
}

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto p = s.find(from);
  EXPECT_NE(p, std::string::npos) << from;
  return s.replace(p, from.size(), to);
}

}  // namespace

TEST(ScenarioSchema, ValidFileGetsDocumentedDefaults) {
  const Scenario s = parse_scenario(kDem, "case.toml");
  EXPECT_EQ(s.kind, "dem");
  EXPECT_EQ(s.name, "drop");
  ASSERT_EQ(s.materials.size(), 1u);
  EXPECT_DOUBLE_EQ(s.material("steel").density, 7800.0);  // integer literal accepted for a float
  EXPECT_DOUBLE_EQ(s.material("steel").friction, 0.5);    // default
  EXPECT_DOUBLE_EQ(s.time.dem_dt_factor, 0.2);
  EXPECT_EQ(s.time.fe_dem_ratio, 0);  // 0: from the interface contact time
  EXPECT_DOUBLE_EQ(s.time.newton_tolerance, 1e-5);
  EXPECT_DOUBLE_EQ(s.time.duration, 0.01);
  EXPECT_DOUBLE_EQ(s.dem.gravity[2], -9.81);
  ASSERT_FALSE(s.dem.spheres.empty());
  EXPECT_DOUBLE_EQ(s.dem.spheres[0].velocity[0], 0.0);
  EXPECT_EQ(s.output.vtk_fields.size(), 4u);
}

TEST(ScenarioSchema, RefusesUnknownKeyWithSuggestionAndLocation) {
  const std::string m = refusal(replace(kDem, "radius = 0.01", "radius = 0.01\nraduis = 0.02"));
  EXPECT_NE(m.find("case.toml:20:1: key 'dem.sphere[0].raduis': unknown key (did you mean "
                   "'radius'?)"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("allowed keys in [dem.sphere[0]]: position, velocity, spin, radius"),
            std::string::npos)
      << m;
}

TEST(ScenarioSchema, RefusesUnknownTable) {
  const std::string m = refusal(std::string(kDem) + "\n[outputs]\ncsv_interval = 0.1\n");
  EXPECT_NE(m.find("key 'outputs': unknown key (did you mean 'output'?)"), std::string::npos) << m;
}

TEST(ScenarioSchema, RefusesWrongType) {
  const std::string m = refusal(replace(kDem, "density = 7800", "density = \"7800\""));
  EXPECT_NE(m.find("case.toml:7:11: key 'materials.steel.density': wrong type: got string, "
                   "expected number"),
            std::string::npos)
      << m;
  const std::string m2 = refusal(replace(kDem, "duration = 0.01", "duration = 0.01\ncycles = 2.5"));
  EXPECT_NE(m2.find("key 'time.cycles': wrong type: got float, expected integer"),
            std::string::npos)
      << m2;
}

TEST(ScenarioSchema, RefusesMissingRequiredKey) {
  const std::string m = refusal(replace(kDem, "young_modulus = 2.0e11\n", ""));
  EXPECT_NE(m.find("key 'materials.steel.young_modulus': missing required key (number, 0 < x <= "
                   "1e+13 [Pa]): Young's modulus E"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("case.toml:6:1:"), std::string::npos) << m;  // at the table header
  const std::string m2 = refusal(replace(kDem, "[load]\ntype = \"none\"\n", ""));
  EXPECT_NE(m2.find("key 'load': missing required key (table"), std::string::npos) << m2;
}

TEST(ScenarioSchema, RefusesOutOfRangeValue) {
  const std::string m = refusal(replace(kDem, "poisson_ratio = 0.3", "poisson_ratio = 0.7"));
  EXPECT_NE(m.find("case.toml:9:17: key 'materials.steel.poisson_ratio': value 0.7 is out of "
                   "range; allowed: 0 <= x <= 0.499 [-]"),
            std::string::npos)
      << m;
  const std::string m2 = refusal(replace(kDem, "radius = 0.01", "radius = 0.0"));
  EXPECT_NE(m2.find("value 0 is out of range; allowed: 0 < x <= 100 [m]"), std::string::npos) << m2;
  const std::string m3 =
      refusal(replace(kDem, "duration = 0.01", "duration = 0.01\ndem_dt_factor = 1.5"));
  EXPECT_NE(m3.find("key 'time.dem_dt_factor': value 1.5 is out of range; allowed: 0 < x <= 1"),
            std::string::npos)
      << m3;
  const std::string m4 =
      refusal(replace(kDem, "duration = 0.01", "duration = 0.01\nnewton_tolerance = 0.0"));
  EXPECT_NE(
      m4.find("key 'time.newton_tolerance': value 0 is out of range; allowed: 0 < x <= 0.001"),
      std::string::npos)
      << m4;
  // A pour phase runs ten rest intervals (0.05 s) before its first test: a
  // shorter bound is refused, not raised without a word as it once was.
  const std::string m5 = refusal(
      replace(kDem, "duration = 0.01", "duration = 0.01\n[ballast]\nsettle_duration = 0.01"));
  EXPECT_NE(m5.find("key 'ballast.settle_duration': value 0.01 is out of range; allowed: 0.05 <= "
                    "x <= 100 [s]"),
            std::string::npos)
      << m5;
}

// The track's FE steps: modified Newton to time.newton_tolerance, the energy
// test at its square (the pair 1e-6 / 1e-12 was the fixed choice before it).
TEST(TrackNewtonOptions, FollowTheScenarioKey) {
  TimeControl t;
  t.newton_tolerance = 1e-5;
  const trackbed::continuum::NewtonOptions o = track_newton_options(t);
  EXPECT_TRUE(o.modified);
  EXPECT_DOUBLE_EQ(o.residual_tolerance, 1e-5);
  EXPECT_DOUBLE_EQ(o.energy_tolerance, 1e-10);
  EXPECT_EQ(o.max_iterations, 60);
  t.newton_tolerance = 1e-6;
  EXPECT_DOUBLE_EQ(track_newton_options(t).energy_tolerance, 1e-12);
  for (const double bad : {0.0, -1e-6, 2e-3, std::nan("")}) {
    t.newton_tolerance = bad;
    try {
      (void)track_newton_options(t);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("time.newton_tolerance"), std::string::npos);
    }
  }
}

TEST(ScenarioSchema, RefusesBadChoiceAndArrayLength) {
  const std::string m = refusal(replace(kDem, "type = \"none\"", "type = \"trian\""));
  EXPECT_NE(m.find("key 'load.type': 'trian' is not allowed; allowed: one of: train, haversine, "
                   "csv, none"),
            std::string::npos)
      << m;
  const std::string m2 =
      refusal(replace(kDem, "position = [0.0, 0.0, 0.1]", "position = [0.0, 0.1]"));
  EXPECT_NE(m2.find("key 'dem.sphere[0].position': array has 2 entries; expected exactly 3"),
            std::string::npos)
      << m2;
}

TEST(ScenarioSchema, RefusesUndefinedMaterialAndBothDensities) {
  const std::string m = refusal(replace(kDem, "material = \"steel\"\n\n[[dem.plane]]",
                                        "material = \"glass\"\n\n[[dem.plane]]"));
  EXPECT_NE(m.find("key 'dem.sphere[0].material': material 'glass' is not defined; add a "
                   "[materials.glass] table"),
            std::string::npos)
      << m;
  const std::string m2 =
      refusal(replace(kDem, "density = 7800", "density = 7800\nunit_weight = 7.6e4"));
  EXPECT_NE(m2.find("give either density or unit_weight, not both"), std::string::npos) << m2;
}

TEST(ScenarioSchema, ReportsEveryProblemAtOnce) {
  std::string t = replace(kDem, "poisson_ratio = 0.3", "poisson_ratio = 0.7");
  t = replace(t, "radius = 0.01", "radius = -1\ncolour = 2");
  const std::string m = refusal(t);
  EXPECT_NE(m.find("poisson_ratio"), std::string::npos);
  EXPECT_NE(m.find("colour"), std::string::npos);
  EXPECT_NE(m.find("radius': value -1"), std::string::npos);
}

TEST(ScenarioSchema, RefusesSyntaxErrorWithLocation) {
  const std::string m = refusal(replace(kDem, "radius = 0.01", "radius = = 0.01"));
  EXPECT_NE(m.find("case.toml:19:"), std::string::npos) << m;
  EXPECT_NE(m.find("fix the TOML syntax"), std::string::npos) << m;
}

TEST(ScenarioSchema, LoadSectionsAreChecked) {
  const std::string m = refusal(replace(kDem, "type = \"none\"", "type = \"haversine\""));
  EXPECT_NE(m.find("needs a [load.haversine] table"), std::string::npos) << m;
  const std::string m2 = refusal(
      replace(kDem, "type = \"none\"", "type = \"train\"\n[load.train]\nbogie_spacing = 30.0"));
  EXPECT_NE(m2.find("must fit in car_length"), std::string::npos) << m2;
  const Scenario s = parse_scenario(
      replace(
          kDem, "type = \"none\"",
          "type = \"haversine\"\n[load.haversine]\namplitude = 1e3\nmean = 2e3\nfrequency = 4.0"),
      "case.toml");
  ASSERT_TRUE(s.load);
  EXPECT_DOUBLE_EQ(s.load->force(0.125), 3e3);
}

TEST(ScenarioSchema, ReadmeIsTheGeneratedReference) {
  std::ifstream in(std::string(TRACKBED_SOURCE_DIR) + "/scenarios/README.md");
  ASSERT_TRUE(in) << "scenarios/README.md missing";
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_NE(ss.str().find(scenario_reference_markdown()), std::string::npos)
      << "scenarios/README.md is out of date: regenerate its reference part with `trackbed schema`";
}

namespace {
// The shipped presets are valid scenarios (the quickstart runs one).
TEST(ScenarioSchema, ShippedPresetsValidate) {
  for (const char* name : {"quick_track", "paper_track", "quick_section", "track_section"}) {
    const std::string path = std::string(TRACKBED_SOURCE_DIR) + "/scenarios/" + name + ".toml";
    EXPECT_NO_THROW((void)load_scenario(path)) << path;
  }
}
}  // namespace
