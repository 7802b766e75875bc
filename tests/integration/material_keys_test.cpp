// The material keys `rigid` and `reference_impact_speed` of [materials.<name>]
// through the whole program: a sphere dropped on a rigid plane against Hertz's
// closed form (DESIGN.md §3.2, eqs. (1), (5), (23)) and the restitution at the
// material's calibration speed, and the refusals with their messages.
#include "run_test_support.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <numbers>

using namespace trackbed::app;
using namespace trackbed::app::testing;

namespace {

constexpr double kR = 0.0175;    // sphere radius [m]
constexpr double kE = 5.0e9;     // the granite's Young's modulus [Pa]
constexpr double kNu = 0.22;     // its Poisson's ratio [-]
constexpr double kRho = 2545.0;  // its density [kg/m^3]
constexpr double kGap = 1.0e-4;  // initial gap above the plane [m]

// A granite sphere (restitution e_stone, `stone_extra` lines in its table) hits the
// plane z = 0 of material [materials.wall] (its table body `wall`) at normal speed
// v [m/s], no gravity, DEM step dt [s], a CSV row every `row` [s].
std::string drop_scenario(double v, double e_stone, const std::string& stone_extra,
                          const std::string& wall, double dt, double row) {
  const double duration = kGap / v + 1.0e-3;
  return fmt::format(R"([scenario]
name = "rigid_drop"
kind = "dem"

[materials.granite]
density = {}
young_modulus = {}
poisson_ratio = {}
friction = 0.0
restitution = {}
{}
[materials.wall]
{}
[load]
type = "none"

[time]
duration = {}
dt = {}

[output]
csv_interval = {}
vtk_interval = {}

[dem]
gravity = [0.0, 0.0, 0.0]

[[dem.sphere]]
position = [0.0, 0.0, {}]
velocity = [0.0, 0.0, {}]
radius = {}
material = "granite"

[[dem.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "wall"

[[dem.probe]]
name = "ball"
what = "sphere"

[[dem.probe]]
name = "wall"
what = "plane"
)",
                     kRho, kE, kNu, e_stone, stone_extra, wall, duration, dt, row, duration,
                     kR + kGap, -v, kR);
}

struct Drop {
  double peak_overlap = 0.0;  // max over the rows of R - z [m]
  double peak_force = 0.0;    // max over the rows of |wall force z| [N]
  double rebound = 0.0;       // final vertical speed [m/s]
};

Drop run_drop(const std::string& name, const std::string& text) {
  const auto dir = fresh_dir(name);
  const Scenario s = write_scenario(dir, text);
  const RunOptions o = test_options(dir / "out", 1);
  RunSummary sum;
  EXPECT_EQ(run_scenario(s, o, sum), kRunCompleted) << sum.notes;
  const Csv c = read_csv(o.out_dir / "timeseries.csv");
  Drop d;
  for (const auto& r : c.rows) {
    d.peak_overlap = std::max(d.peak_overlap, kR - r[c.col("ball_z_m")]);
    d.peak_force = std::max(d.peak_force, std::abs(r[c.col("wall_fz_n")]));
  }
  d.rebound = c.last("ball_vz_m_s");
  EXPECT_EQ(c.last("contacts"), 0.0) << "still in contact at the end";
  return d;
}

double sphere_mass() { return 4.0 / 3.0 * std::numbers::pi * kR * kR * kR * kRho; }

// Parses `text`, expects a refusal, and returns the message.
std::string refusal(const std::string& text) {
  try {
    (void)parse_scenario(text, "case.toml");
  } catch (const ScenarioError& e) {
    return e.what();
  }
  ADD_FAILURE() << "accepted:\n" << text;
  return {};
}

const std::string kRigidWall = "density = 7800.0\nrigid = true\nfriction = 0.0\n";
const std::string kGraniteWall = fmt::format(
    "density = {}\nyoung_modulus = {}\npoisson_ratio = {}\nfriction = 0.0\n", kRho, kE, kNu);

}  // namespace

// Undamped (e = 1 for both): the peak overlap is Hertz's
//   delta = (15 m v^2 / (16 E* sqrt(R)))^(2/5)
// and the peak force Kn delta^(3/2), Kn = (4/3) E* sqrt(R) (eq. (5)), with E* = E/(1-v^2)
// against the rigid plane and E/(2(1-v^2)) against a plane of the granite itself
// (eq. (23)): Kn halves, delta grows by 2^(2/5) = 1.32. 2650 steps per contact and a row
// every 10 steps resolve both peaks to ~1e-5 (the library's rigid-wall test: 1e-7 at
// 2000 steps); asserted to 1e-3, against a 32 % (delta) or 100 % (Kn) wrong pair.
TEST(MaterialKeys, SphereOnRigidPlaneFollowsHertzAndAFiniteOneHalvesTheStiffness) {
  const double v = 1.0, m = sphere_mass();
  for (const bool rigid : {true, false}) {
    const std::string wall = (rigid ? kRigidWall : kGraniteWall) + "restitution = 1.0\n";
    const Drop d = run_drop(rigid ? "rigid_hertz" : "finite_hertz",
                            drop_scenario(v, 1.0, "", wall, 1e-7, 1e-6));
    const double estar = kE / (1.0 - kNu * kNu) / (rigid ? 1.0 : 2.0);
    const double kn = 4.0 / 3.0 * estar * std::sqrt(kR);
    const double delta = std::pow(15.0 * m * v * v / (16.0 * estar * std::sqrt(kR)), 0.4);
    std::printf(
        "%s plane: peak overlap %.7e m (Hertz %.7e), Kn %.7e N/m^1.5 (Hertz %.7e), "
        "rebound %.7f m/s\n",
        rigid ? "rigid" : "granite", d.peak_overlap, delta,
        d.peak_force / std::pow(d.peak_overlap, 1.5), kn, d.rebound);
    EXPECT_NEAR(d.peak_overlap, delta, 1e-3 * delta) << (rigid ? "rigid" : "granite");
    EXPECT_NEAR(d.peak_force / std::pow(d.peak_overlap, 1.5), kn, 1e-3 * kn)
        << (rigid ? "rigid" : "granite");
    EXPECT_NEAR(d.rebound, v, 1e-3 * v);  // elastic
  }
}

// Calibrated damping (eq. (1)): the pair's e = sqrt(e_stone e_wall) = sqrt(0.6 x 0.9)
// holds at the calibration speed, here the wall's reference_impact_speed = 4 m/s, the
// impact speed: rebound = e x 4 m/s within 2 % of e, the tolerance of the restitution
// tests (tests/granular/impact_test.cpp, tests/integration/dem_run_test.cpp). Without
// the key the engine's 1 m/s is the calibration speed and the 4 m/s impact rebounds
// with an e lower by about 0.06 (c grows as v^(1/5)), outside that tolerance. The key
// on the stone instead gives the pair the same speed (only one material gives one):
// the same numbers, bit for bit.
TEST(MaterialKeys, RigidPlaneReboundsWithRestitutionAtTheMaterialsCalibrationSpeed) {
  const double v = 4.0, e = std::sqrt(0.6 * 0.9);
  const std::string wall = kRigidWall + "restitution = 0.9\n";
  const Drop at_wall_speed =
      run_drop("rigid_e_wall",
               drop_scenario(v, 0.6, "", wall + "reference_impact_speed = 4.0\n", 1e-6, 1e-5));
  const Drop at_engine_speed =
      run_drop("rigid_e_engine", drop_scenario(v, 0.6, "", wall, 1e-6, 1e-5));
  const Drop at_stone_speed = run_drop(
      "rigid_e_stone", drop_scenario(v, 0.6, "reference_impact_speed = 4.0\n", wall, 1e-6, 1e-5));
  std::printf("e = %.6f; rebound / v calibrated at 4 m/s %.6f, at the engine's 1 m/s %.6f\n", e,
              at_wall_speed.rebound / v, at_engine_speed.rebound / v);
  EXPECT_NEAR(at_wall_speed.rebound / v, e, 0.02 * e);
  EXPECT_LT(at_engine_speed.rebound / v, e - 0.02 * e);
  EXPECT_EQ(at_stone_speed.rebound, at_wall_speed.rebound);
  EXPECT_EQ(at_stone_speed.peak_overlap, at_wall_speed.peak_overlap);
}

TEST(MaterialKeys, DefaultsAndTheResolvedModel) {
  const std::string text =
      drop_scenario(1.0, 0.5, "", kRigidWall + "reference_impact_speed = 2.5\n", 1e-6, 1e-5);
  const Scenario s = parse_scenario(text, "case.toml");
  EXPECT_FALSE(s.material("granite").rigid);
  EXPECT_EQ(s.material("granite").reference_impact_speed, 0.0);  // absent: the engine's
  EXPECT_TRUE(s.material("wall").rigid);
  EXPECT_EQ(s.material("wall").reference_impact_speed, 2.5);
  const std::string d = describe_scenario(s);
  EXPECT_NE(d.find("wall         rho 7800 kg/m^3, rigid (E = inf), mu 0.00, e 0.50 at 2.5 m/s"),
            std::string::npos)
      << d;
  EXPECT_NE(d.find("granite      rho 2545 kg/m^3, E 5e+09 Pa, v 0.22, mu 0.00, e 0.50, elastic"),
            std::string::npos)
      << d;
}

TEST(MaterialKeys, RigidMaterialRefusesElasticConstants) {
  const std::string base = drop_scenario(1.0, 0.5, "", kRigidWall, 1e-6, 1e-5);
  const std::string m =
      refusal(replace(base, "rigid = true\n", "rigid = true\nyoung_modulus = 2e11\n"));
  EXPECT_NE(m.find("key 'materials.wall.young_modulus': a rigid material (rigid = true) has E = "
                   "+infinity and takes no young_modulus: remove young_modulus, or set rigid = "
                   "false for an elastic material"),
            std::string::npos)
      << m;
  const std::string m2 =
      refusal(replace(base, "rigid = true\n", "rigid = true\npoisson_ratio = 0.3\n"));
  EXPECT_NE(m2.find("key 'materials.wall.poisson_ratio': a rigid material (rigid = true) has E = "
                    "+infinity and takes no poisson_ratio: remove poisson_ratio"),
            std::string::npos)
      << m2;
  // Not rigid: E and v are required, with the schema's missing-key message.
  const std::string m3 = refusal(replace(base, "rigid = true\n", "rigid = false\n"));
  EXPECT_NE(m3.find("key 'materials.wall.young_modulus': missing required key (number, 0 < x <= "
                    "1e+13 [Pa]): Young's modulus E (required unless `rigid`)"),
            std::string::npos)
      << m3;
  EXPECT_NE(m3.find("key 'materials.wall.poisson_ratio': missing required key (number, 0 <= x <= "
                    "0.499 [-]): Poisson's ratio v"),
            std::string::npos)
      << m3;
}

TEST(MaterialKeys, RigidMaterialIsForWallsOnly) {
  const std::string base = drop_scenario(1.0, 0.5, "", kRigidWall, 1e-6, 1e-5);
  const std::string m = refusal(replace(base, "radius = 0.0175\nmaterial = \"granite\"",
                                        "radius = 0.0175\nmaterial = \"wall\""));
  EXPECT_NE(m.find("key 'dem.sphere[0].material': material 'wall' is rigid (materials.wall.rigid "
                   "= true), but the sphere of dem.sphere[0] must deform: a rigid material is for "
                   "walls only (dem.plane, sleeper.material). Give wall young_modulus and "
                   "poisson_ratio instead of rigid = true, or name an elastic material"),
            std::string::npos)
      << m;
  const std::string m2 =
      refusal(base +
              "\n[[dem.pack]]\nmin = [0, 0, 0.1]\nmax = [0.1, 0.1, 0.2]\nradius = 0.01\n"
              "material = \"wall\"\n");
  EXPECT_NE(m2.find("key 'dem.pack[0].material': material 'wall' is rigid"), std::string::npos)
      << m2;
  EXPECT_NE(m2.find("the spheres of dem.pack[0] must deform"), std::string::npos) << m2;

  // An FE block.
  const std::string fem = replace(
      example("fem_column"), "young_modulus = 25.0e6\npoisson_ratio = 0.3\n", "rigid = true\n");
  const std::string m3 = refusal(fem);
  EXPECT_NE(m3.find("key 'fem.block.material': material 'soil' is rigid (materials.soil.rigid = "
                    "true), but the FE block must deform"),
            std::string::npos)
      << m3;

  // The track model: its stones and its FE blocks refuse a rigid material; its sleeper,
  // a wall of the DEM, takes one.
  const std::string track =
      read_file(std::filesystem::path(TRACKBED_SOURCE_DIR) / "tests/integration/tiny_track.toml");
  const std::string m4 = refusal(replace(track, "[ballast]\n",
                                         "[materials.steel]\ndensity = 7800\nrigid = true\n\n"
                                         "[ballast]\nmaterial = \"steel\"\n"));
  EXPECT_NE(m4.find("key 'ballast.material': material 'steel' is rigid (materials.steel.rigid = "
                    "true), but the ballast stones must deform"),
            std::string::npos)
      << m4;
  const std::string m5 =
      refusal(replace(track, "unit_weight = 27.0e3\nyoung_modulus = 300.0e6\npoisson_ratio = 0.3\n",
                      "unit_weight = 27.0e3\nrigid = true\n"));
  EXPECT_NE(m5.find("key 'materials.foundation.rigid': material 'foundation' is rigid "
                    "(materials.foundation.rigid = true), but the FE foundation block must deform"),
            std::string::npos)
      << m5;
  const Scenario rigid_sleeper = parse_scenario(
      replace(track, "density = 2400.0\nyoung_modulus = 3.0e10\npoisson_ratio = 0.2\n",
              "density = 2400.0\nrigid = true\n"),
      "case.toml");
  EXPECT_TRUE(rigid_sleeper.material("sleeper").rigid);
}

TEST(MaterialKeys, CalibrationSpeedMustBePositive) {
  const std::string m = refusal(
      drop_scenario(1.0, 0.5, "", kRigidWall + "reference_impact_speed = 0.0\n", 1e-6, 1e-5));
  EXPECT_NE(m.find("key 'materials.wall.reference_impact_speed': value 0 is out of range; "
                   "allowed: 0 < x <= 1000 [m/s]"),
            std::string::npos)
      << m;
}
