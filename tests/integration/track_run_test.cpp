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

  // The bed was at rest before the first load, and no stone left it.
  auto value = [&](const std::string& k) { return summary_value(sum, k); };
  auto text = [&](const std::string& k) {
    for (const auto& [name, v] : sum.texts)
      if (name == k) return v;
    return std::string("(missing)");
  };
  EXPECT_EQ(text("bed_at_rest_before_loading"), "yes");
  EXPECT_EQ(value("stones_lost"), 0.0);
  EXPECT_LT(std::abs(value("seat_reaction_error")), 0.005);
  // The sleeper's settlement is bounded by the bed's compaction reserve: the
  // ballast layer (0.1 m) compacted from its core porosity n0 to the densest
  // random packing of such stones (n = 0.30, below any reported ballast
  // porosity), H (n0 - 0.30) / (1 - 0.30), plus the embankment's settlement.
  const double n0 = value("bed_core_porosity");
  EXPECT_GT(n0, 0.30);
  EXPECT_LT(n0, 0.50);
  EXPECT_LT(sum.sleeper_settlement_m[1], 0.1 * (n0 - 0.30) / 0.70 + sum.embankment_settlement_m[1]);
  // The plastic zone lies inside the embankment: its Gauss volumes sum to the
  // trapezoid's 0.5 (0.8 + 0.6) 0.1 x 0.12 m^3 exactly, and bound both the
  // plastic zone and every yielded point's volume.
  const double embankment = 0.5 * (0.8 + 0.6) * 0.1 * 0.12;
  EXPECT_NEAR(value("embankment_volume_m3"), embankment, 1e-12 * embankment);
  EXPECT_LE(sum.plastic_zone_volume_m3, value("yielded_volume_m3"));
  EXPECT_LE(value("yielded_volume_m3"), embankment * (1 + 1e-12));
  // Per-cycle settlement of each observation point: 12 series of 2 values,
  // whose means are the embankment and foundation figures.
  int series = 0;
  double emb_mean = 0.0;
  for (const auto& [name, v] : sum.series) {
    if (name.find("_settlement_m") == std::string::npos) continue;
    ASSERT_EQ(v.size(), 2u) << name;
    ++series;
    if (name.rfind("embankment", 0) == 0) emb_mean += v[1] / 6.0;
  }
  EXPECT_EQ(series, 12);
  EXPECT_NEAR(emb_mean, sum.embankment_settlement_m[1], 1e-12);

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
  // The held shoulders' walls overhang the bed: the horizontal pressure on
  // them pushes it down, so the embankment carries more than the weights.
  const double shoulders = -delta("shoulder_impulse_z_n_s");
  const double scale = std::abs(gravity) + std::abs(load);
  EXPECT_NEAR(delta("dem_momentum_z_kg_m_s"), gravity + load + support + shoulders, 1e-3 * scale);
  // The mean load is the haversine's (0.6 kN), and the embankment and the
  // shoulders carry the ballast, sleeper and load (to the small momentum change).
  EXPECT_NEAR(-load / duration, 0.6e3, 0.02 * 0.6e3);
  EXPECT_NEAR((support + shoulders) / duration, -(gravity + load) / duration,
              0.005 * scale / duration);
  EXPECT_LT(shoulders, 0.0);
  // The FE support reaction (sampled every 2 ms) carries the FE weight and
  // what the interface hands it (the weights and the load less the
  // shoulders' share): on average over the two cycles their sum, to the
  // momentum the substructure holds at the ends (damped: a fraction of a
  // percent) and the sampling (50 samples per cycle).
  double reaction = 0.0;
  for (const auto& r : c.rows) reaction += r[c.col("fe_reaction_z_n")];
  reaction /= static_cast<double>(c.rows.size());
  const double fe_weight = (1.0 * 0.2 * 27e3 + 0.5 * (0.8 + 0.6) * 0.1 * 20e3) * 0.12;
  const double carried = fe_weight + support / duration;  // what the interface hands it
  EXPECT_NEAR(reaction, carried, 0.01 * carried);
  // The largest mean traffic stress on the embankment top is the largest
  // sample's: |interface force| / top area less its seated (first-row) value.
  double top = 0.0;
  const double area = 0.6 * 0.12;
  const double seated = std::abs(c.rows.front()[c.col("interface_force_z_n")]) / area;
  for (const auto& r : c.rows)
    top = std::max(top, std::abs(r[c.col("interface_force_z_n")]) / area - seated);
  double reported = NAN;
  for (const auto& [name, v] : sum.max_stress_pa)
    if (name.rfind("embankment top", 0) == 0) reported = v;
  EXPECT_GE(reported, top * (1 - 1e-12));
  EXPECT_LT(reported, top + 0.1 * (top + 1.0));  // frames lie between samples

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

  // Restart equivalence: stopped in the first cycle (after two of the five
  // frames), resumed, equal to the uninterrupted run in every file it writes
  // (time series, frames, collections with all their frames, the per-cycle
  // and per-frame CSVs, the checkpoint, the summaries), byte for byte but for
  // the wall times.
  run_interrupted_then_resumed(s, o, dir / "split", 0.06);
  const std::string a = read_file(dir / "straight" / "timeseries.csv");
  EXPECT_GT(a.size(), 1000u);
  EXPECT_EQ(pvd_files(dir / "split" / "substructure.pvd").size(), 5u);
  expect_same_outputs(dir / "straight", dir / "split");
  // The resume takes the seating's results from the checkpoint instead of
  // seating again (the seating is a preparation stage the output does not
  // show): run.log, appended by both segments, holds the seating's rest checks
  // of the first segment only, as many as the uninterrupted run's.
  auto count = [](const std::string& text, const std::string& what) {
    std::size_t n = 0;
    for (auto p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
    return n;
  };
  const std::string straight_log = read_file(dir / "straight" / "run.log");
  const std::string split_log = read_file(dir / "split" / "run.log");
  EXPECT_GT(count(straight_log, "seating t = "), 3u);
  EXPECT_EQ(count(split_log, "seating t = "), count(straight_log, "seating t = "));
  EXPECT_EQ(count(split_log, "a resume does not seat again"), 1u);
}

}  // namespace
}  // namespace trackbed::app::testing

namespace trackbed::app::testing {
namespace {

// Far above the embankment's bearing capacity (the tiny embankment's top,
// 0.6 m x 0.12 m, 0.1 m thick, c = 10 kPa, carries about 2c (1 + B/4H) =
// 50 kPa, 3.6 kN; the load peaks at 9 kN): the run ends as a diagnosed
// bearing failure, with status and message saying so, not as a blow-up.
TEST(TrackRun, SlowOverloadEndsInADiagnosedBearingFailure) {
  const auto dir = fresh_dir("tiny_overload");
  std::string text = replace(tiny_track(), "amplitude = 0.5e3", "amplitude = 4.5e3");
  text = replace(text, "mean = 0.6e3", "mean = 4.5e3");
  // What is tested is the diagnosis under load; the seating's rest test is
  // the other test's (a bed that creeps under this preload is loaded anyway).
  text += "\n[rest]\nrequire = false\n";
  const Scenario s = write_scenario(dir, text);
  EXPECT_NE(describe_scenario(s).find("warning: the load exceeds"), std::string::npos);
  RunOptions o = test_options(dir / "out", 2);
  RunSummary sum;
  EXPECT_EQ(run_scenario(s, o, sum), kRunFailed);
  EXPECT_EQ(sum.status, "bearing failure") << sum.notes;
  EXPECT_NE(sum.notes.find("the embankment squeezes out"), std::string::npos) << sum.notes;
  const std::string json = read_file(o.out_dir / "summary.json");
  EXPECT_NE(json.find("\"status\": \"bearing failure\""), std::string::npos);
}

}  // namespace
}  // namespace trackbed::app::testing
