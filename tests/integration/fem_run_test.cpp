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
}
