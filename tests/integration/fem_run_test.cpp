// End-to-end run of an FEM-only scenario against the closed form of a
// laterally confined column: top settlement p H / M.
#include "run_test_support.hpp"

using namespace trackbed::app;
using namespace trackbed::app::testing;

TEST(FemRun, ConfinedColumnSettlesByPressureTimesHeightOverConstrainedModulus) {
  const auto dir = fresh_dir("fem_column");
  const Scenario s = write_scenario(dir, example("fem_column"));
  RunOptions o = test_options(dir / "out");
  RunSummary sum;
  ASSERT_EQ(run_scenario(s, o, sum), kRunCompleted);
  const Csv c = read_csv(o.out_dir / "timeseries.csv");
  const double E = 25e6, v = 0.3, H = 1.0;
  const double M = E * (1 - v) / ((1 + v) * (1 - 2 * v));
  // Peak load at t = 0.5 s: 2 kN on 0.04 m^2.
  std::size_t peak = 0;
  for (std::size_t i = 0; i < c.rows.size(); ++i) {
    if (c.rows[i][c.col("load_n")] > c.rows[peak][c.col("load_n")]) peak = i;
  }
  const double p = c.rows[peak][c.col("load_n")] / 0.04;
  EXPECT_NEAR(p, 50e3, 1.0);
  const double uz = c.rows[peak][c.col("top_uz_m")];
  EXPECT_NEAR(-uz, p * H / M, 0.01 * p * H / M);
  // Mid-height: half of it; the stress there is the applied pressure.
  EXPECT_NEAR(-c.rows[peak][c.col("middle_uz_m")], 0.5 * p * H / M, 0.01 * p * H / M);
  EXPECT_NEAR(c.rows[peak][c.col("middle_szz_pa")], -p, 0.02 * p);
  // The support carries the load.
  EXPECT_NEAR(c.rows[peak][c.col("reaction_z_n")], c.rows[peak][c.col("load_n")], 0.02 * 2e3);
  expect_valid_vtk(o.out_dir / "substructure_000002.vtu");
  // The summary's largest stress is the peak's (the pressure: the column is
  // uniform), not the stress left at the end of the cycle, where the load is 0.
  ASSERT_EQ(sum.max_stress_pa.size(), 1U);
  EXPECT_NEAR(sum.max_stress_pa.front().second, p, 0.02 * p);
  EXPECT_EQ(sum.plastic_zone_volume_m3, 0.0);  // linear elastic
}

// A Drucker–Prager column loaded far past yield (uniaxial strain under 1 MPa
// with c = 2 kPa and phi = 5 deg: the elastic path q/p = 3 (1 - 2 v)/(1 + v) =
// 0.92 leaves the cone at a few kPa) yields at every Gauss point, so the
// plastic zone is the whole block, 0.2 x 0.2 x 1 m, down to its lowest Gauss
// point: depth 1 - (1/6)(1 - sqrt(3/5))/2 m.
TEST(FemRun, DruckerPragerColumnReportsItsWholeVolumeAsPlasticZone) {
  const auto dir = fresh_dir("fem_dp_column");
  std::string text = replace(example("fem_column"), "poisson_ratio = 0.3\n",
                             "poisson_ratio = 0.3\nmodel = \"drucker_prager\"\ncohesion = 2.0e3\n"
                             "friction_angle = 5.0\n");
  text = replace(text, "amplitude = 1.0e3", "amplitude = 2.0e4");
  text = replace(text, "mean = 1.0e3", "mean = 2.0e4");
  const Scenario s = write_scenario(dir, text);
  RunOptions o = test_options(dir / "straight");
  RunSummary sum;
  ASSERT_EQ(run_scenario(s, o, sum), kRunCompleted);
  EXPECT_NEAR(sum.plastic_zone_volume_m3, 0.04, 1e-12);
  EXPECT_NEAR(sum.plastic_zone_depth_m, 1.0 - (1.0 - std::sqrt(0.6)) / 12.0, 1e-12);
  // The load is 40 kN at its peak, 1 MPa on the top; the summary's largest
  // stress is no smaller than the sampled peak pressure.
  EXPECT_GT(sum.max_stress_pa.front().second, 0.98e6);
  // Stopped before the peak and resumed, every output is the same: the
  // largest stress of the first segment travels in the checkpoint.
  run_interrupted_then_resumed(s, o, dir / "split", 0.37);
  expect_same_outputs(dir / "straight", dir / "split");
}

// The progress line of an FE-only run shows its pace in FE steps/s (it said
// "0 steps/s": the pace counted sphere-steps only).
TEST(FemRun, ProgressLineShowsTheFeStepsPace) {
  const auto dir = fresh_dir("fem_progress");
  const Scenario s = write_scenario(dir, example("fem_column"));
  RunOptions o = test_options(dir / "out");
  RunSummary sum;
  ::testing::internal::CaptureStderr();
  const RunStatus status = run_scenario(s, o, sum);
  const std::string err = ::testing::internal::GetCapturedStderr();
  ASSERT_EQ(status, kRunCompleted);
  const auto at = err.find("[fem] t = ");
  ASSERT_NE(at, std::string::npos) << err;
  const std::string line = err.substr(at, err.find('\n', at) - at);
  const auto unit = line.find(" steps/s");
  ASSERT_NE(unit, std::string::npos) << line;
  const auto begin = line.rfind(' ', unit - 1) + 1;
  EXPECT_GT(std::stod(line.substr(begin, unit - begin)), 0.0) << line;
}
