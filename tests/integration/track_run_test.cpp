// End to end: the coupled track model on a tiny scenario (issue 7): the
// sleeper settles and keeps settling over the cycles, the support carries the
// weights plus the load, every output is there, readable and finite, and a
// run stopped and resumed equals the uninterrupted one byte for byte.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <regex>
#include <string>

#include "run_test_support.hpp"

namespace trackbed::app::testing {
namespace {

constexpr double kG = 9.81;

std::string tiny_track() {
  return read_file(std::filesystem::path(TRACKBED_SOURCE_DIR) / "tests" / "integration" /
                   "tiny_track.toml");
}

/// Files a .pvd collection names, relative to its folder.
std::vector<std::string> pvd_files(const std::filesystem::path& pvd) {
  std::vector<std::string> out;
  const std::string text = read_file(pvd);
  const std::regex file_re("file=\"([^\"]+)\"");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), file_re);
       it != std::sregex_iterator(); ++it) {
    out.push_back((*it)[1].str());
  }
  return out;
}

TEST(TrackRun, SlowTinyTrackSettlesBalancesAndResumes) {
  const auto dir = fresh_dir("tiny_track");
  const Scenario s = write_scenario(dir, tiny_track());
  RunOptions o = test_options(dir / "straight", 2);
  o.cache_dir = dir / "cache";  // the split run reuses the pour
  RunSummary sum;
  ASSERT_EQ(run_scenario(s, o, sum), kRunCompleted);

  // Settlement: positive and growing over the cycles; the substructure settles
  // far less than the sleeper on the ballast.
  ASSERT_EQ(sum.cycles, 2);
  ASSERT_EQ(sum.sleeper_settlement_m.size(), 2u);
  EXPECT_GT(sum.sleeper_settlement_m[0], 0.0);
  EXPECT_GE(sum.sleeper_settlement_m[1], sum.sleeper_settlement_m[0]);
  EXPECT_GT(sum.embankment_settlement_m[1], 0.0);
  EXPECT_LT(sum.embankment_settlement_m[1], sum.sleeper_settlement_m[1]);
  EXPECT_LT(std::abs(sum.foundation_settlement_m[1]), sum.embankment_settlement_m[1]);
  EXPECT_GT(sum.dem_mass_kg, 0.5);

  // Every row finite. Momentum balance of the DEM side (ballast + sleeper)
  // between the first and the last row of the loaded stage: the change of
  // its vertical momentum equals the impulses of gravity, of the sleeper load
  // and of the embankment's reaction (frictionless y-walls), to the
  // O(dt) difference of the step-end bookkeeping.
  const Csv c = read_csv(o.out_dir / "timeseries.csv");
  ASSERT_GT(c.rows.size(), 50u);
  for (const auto& r : c.rows) {
    for (double v : r) ASSERT_TRUE(std::isfinite(v));
  }
  const auto& first = c.rows.front();
  const auto& last = c.rows.back();
  auto delta = [&](const char* col) { return last[c.col(col)] - first[c.col(col)]; };
  const double duration = delta("time_s");
  const double sleeper_mass = 2400.0 * 0.2 * 0.12 * 0.1;  // tiny_track.toml
  const double gravity = -(sum.dem_mass_kg + sleeper_mass) * kG * duration;
  const double load = delta("load_impulse_z_n_s");
  const double support = -delta("interface_impulse_z_n_s");
  const double scale = std::abs(gravity) + std::abs(load);
  EXPECT_NEAR(delta("dem_momentum_z_kg_m_s"), gravity + load + support, 1e-3 * scale);
  // The mean load is the haversine's (0.6 kN), and the embankment carries the
  // ballast, sleeper and load (to the small momentum change).
  EXPECT_NEAR(-load / duration, 0.6e3, 0.02 * 0.6e3);
  EXPECT_NEAR(support / duration, -(gravity + load) / duration, 0.05 * scale / duration);
  // The FE support reaction (sampled) carries the FE weight on top, on average.
  double reaction = 0.0;
  for (const auto& r : c.rows) reaction += r[c.col("fe_reaction_z_n")];
  reaction /= static_cast<double>(c.rows.size());
  const double fe_weight = (1.0 * 0.2 * 27e3 + 0.5 * (0.8 + 0.6) * 0.1 * 20e3) * 0.12;
  EXPECT_GT(reaction, fe_weight);

  // Outputs present and readable: the summary without NaN, each ParaView
  // collection naming existing VTK XML files.
  for (const char* f : {"timeseries.csv", "summary.json", "summary.txt", "run.log", "particles.pvd",
                        "force_chains.pvd", "substructure.pvd"}) {
    EXPECT_TRUE(std::filesystem::exists(o.out_dir / f)) << f;
  }
  const std::string json = read_file(o.out_dir / "summary.json");
  EXPECT_EQ(json.find("nan"), std::string::npos) << json;
  EXPECT_EQ(json.find("null"), std::string::npos) << json;
  for (const char* pvd : {"particles.pvd", "force_chains.pvd", "substructure.pvd"}) {
    const auto files = pvd_files(o.out_dir / pvd);
    EXPECT_GE(files.size(), 4u) << pvd;  // frames at the load extremes of each cycle
    for (const auto& f : files) {
      const std::string text = read_file(o.out_dir / f);
      EXPECT_EQ(text.rfind("<?xml", 0), 0u) << f;
      EXPECT_NE(text.find("<VTKFile"), std::string::npos) << f;
    }
  }

  // Restart equivalence: stopped in the first cycle, resumed, equal to the
  // uninterrupted run byte for byte.
  run_interrupted_then_resumed(s, o, dir / "split", 0.06);
  const std::string a = read_file(dir / "straight" / "timeseries.csv");
  const std::string b = read_file(dir / "split" / "timeseries.csv");
  EXPECT_GT(a.size(), 1000u);
  EXPECT_EQ(a, b);
}

}  // namespace
}  // namespace trackbed::app::testing
