// End-to-end runs of DEM-only scenarios: closed forms through the whole program
// (restitution, weight on the floor), outputs present and NaN-free, restart
// equivalence, blow-up detection.
#include "run_test_support.hpp"

#include <cstring>

using namespace trackbed::app;
using namespace trackbed::app::testing;

TEST(DemRun, SphereImpactReboundsAtRestitutionTimesImpactSpeed) {
  const auto dir = fresh_dir("impact");
  const Scenario s = write_scenario(dir, example("sphere_impact"));
  RunOptions o = test_options(dir / "out", 1);
  RunSummary sum;
  ASSERT_EQ(run_scenario(s, o, sum), kRunCompleted);
  const Csv c = read_csv(o.out_dir / "timeseries.csv");
  // e = 0.5 calibrated at 1 m/s: leaves at 0.5 m/s (2 %), no lateral motion.
  EXPECT_NEAR(c.last("ball_vz_m_s"), 0.5, 0.01);
  EXPECT_NEAR(c.last("ball_vx_m_s"), 0.0, 1e-12);
  EXPECT_EQ(c.last("contacts"), 0.0);
  // The wall saw a push downwards during the contact only.
  double fmin = 0.0;
  for (const auto& r : c.rows) fmin = std::min(fmin, r[c.col("wall_fz_n")]);
  EXPECT_LT(fmin, -10.0);
  for (const char* f : {"summary.json", "summary.txt", "run.log", "particles.pvd",
                        "force_chains.pvd", "checkpoint.bin"}) {
    EXPECT_TRUE(std::filesystem::exists(o.out_dir / f)) << f;
  }
  expect_valid_vtk(o.out_dir / "particles_000000.vtp");
  expect_valid_vtk(o.out_dir / "chains_000001.vtp");
  const std::string json = read_file(o.out_dir / "summary.json");
  for (const char* k :
       {"\"cycles\"", "\"sleeper_settlement_m\"", "\"max_stress_pa\"", "\"wall_time_s\"",
        "\"sphere_steps_per_s\"", "\"threads\": 1", "\"version\": \"" TRACKBED_VERSION "\""}) {
    EXPECT_NE(json.find(k), std::string::npos) << k;
  }
  EXPECT_EQ(json.find("null"), std::string::npos) << json;
}

TEST(DemRun, SettledBoxCarriesItsWeightOnTheFloor) {
  const auto dir = fresh_dir("box");
  const Scenario s = write_scenario(dir, example("box_settle"));
  RunOptions o = test_options(dir / "out");
  RunSummary sum;
  ASSERT_EQ(run_scenario(s, o, sum), kRunCompleted);
  const Csv c = read_csv(o.out_dir / "timeseries.csv");
  const double weight = 112 * 4.0 / 3.0 * M_PI * std::pow(0.02, 3) * 2545.0 * 9.81;
  EXPECT_NEAR(-c.last("floor_fz_n"), weight, 0.005 * weight);
  EXPECT_EQ(sum.spheres, 112u);
  for (const auto& r : c.rows) {
    for (double v : r) ASSERT_TRUE(std::isfinite(v));
  }
}

TEST(DemRun, ResumedRunEqualsUninterruptedRunBitForBit) {
  const std::string text = replace(example("box_settle"), "duration = 3.0", "duration = 0.3");
  const auto dir = fresh_dir("restart");
  const Scenario s = write_scenario(dir, text);
  const RunOptions o = test_options(dir / "straight", 2);
  RunSummary sum;
  ASSERT_EQ(run_scenario(s, o, sum), kRunCompleted);
  run_interrupted_then_resumed(s, o, dir / "split", 0.13);
  EXPECT_GT(read_file(dir / "straight" / "timeseries.csv").size(), 1000u);
  expect_same_outputs(dir / "straight", dir / "split");
}

TEST(DemRun, ResumeRefusesAnotherScenario) {
  const auto dir = fresh_dir("resume_other");
  const Scenario s =
      write_scenario(dir, replace(example("box_settle"), "duration = 3.0", "duration = 0.05"));
  RunOptions o = test_options(dir / "out");
  RunSummary sum;
  ASSERT_EQ(run_scenario(s, o, sum), kRunCompleted);
  const Scenario other =
      write_scenario(dir, replace(example("box_settle"), "duration = 3.0", "duration = 0.06"));
  o.resume = true;
  try {
    (void)run_scenario(other, o, sum);
    FAIL() << "resumed a checkpoint of another scenario";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("another scenario"), std::string::npos) << e.what();
  }
}

TEST(DemRun, TooLargeTimeStepIsStoppedAsBlowUpWithCauseAndFix) {
  const auto dir = fresh_dir("blowup");
  // 40x the stable step of eq. (7)-(8).
  const Scenario s =
      write_scenario(dir, replace(example("sphere_impact"), "dem_dt_factor = 0.2", "dt = 5.0e-4"));
  RunOptions o = test_options(dir / "out");
  RunSummary sum;
  EXPECT_EQ(run_scenario(s, o, sum), kRunBlowup);
  EXPECT_EQ(sum.status, "blow-up");
  EXPECT_NE(sum.notes.find("time step"), std::string::npos) << sum.notes;
  // The advice names the key that set the step (issue 18: it named time.dem_dt_factor).
  EXPECT_NE(sum.notes.find("(lower time.dt)"), std::string::npos) << sum.notes;
  EXPECT_EQ(sum.notes.find("dem_dt_factor"), std::string::npos) << sum.notes;
  EXPECT_TRUE(std::filesystem::exists(o.out_dir / "summary.json"));
  EXPECT_TRUE(std::filesystem::exists(o.out_dir / "timeseries.csv"));
}
