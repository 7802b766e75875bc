// End to end: the track section (issue 21, docs/DESIGN.md §9) on a tiny
// scenario: three DEM sleepers under a rail on pads, a train's wheels rolling
// along it. The rail carries the wheels and its weight into the sleepers (the
// time integral of the rail-seat forces against the wheels' closed-form
// impulse), the DEM side's momentum balances with the pads, the embankment
// and the shoulders, and a run stopped and resumed equals the uninterrupted
// one byte for byte (the rail's state is in the checkpoint).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>

#include "run_test_support.hpp"

namespace trackbed::app::testing {
namespace {

constexpr double kG = 9.81;

std::string tiny_section() {
  return read_file(std::filesystem::path(TRACKBED_SOURCE_DIR) / "tests" / "integration" /
                   "tiny_section.toml");
}

// The rail's vertical balance over the loaded stage: the pads' impulse on the
// DEM sleepers (booked every DEM step) and on the extension's seats is the
// wheels' and the rail weight's less the change of the rail's momentum (at
// rest when laid; the rail and the light sleepers still bounce on the ballast
// after the train). The rail runs on past both ends by m seats, L = (3 - 1 +
// 2 m) 0.12: each of the 4 wheels of P = 1.5 kN is on it for L / V (m = 22:
// 4 P L / V = 477 N s), the rail's weight 60.21 kg/m x L x g x duration
// (m = 22: 1,304 N s over the 0.4 s cycle). The rail steps its wheel loads by
// the trapezoidal rule: each of the 8 entries and exits books up to P dt / 2
// more or less than the exact impulse (4 P dt in all); a missing wheel is 7 %
// of the wheels' part.
void expect_rail_balance(const Csv& c, const RunSummary& sum, int end_seats) {
  const auto& first = c.rows.front();
  const auto& last = c.rows.back();
  auto delta = [&](const std::string& col) { return last[c.col(col)] - first[c.col(col)]; };
  const double duration = delta("time_s");
  const double P = 1.5e3, L = (2 + 2 * end_seats) * 0.12, V = 250.0 / 3.6;
  const double wheels = 4 * P * L / V;
  const double rail_weight = 60.21 * L * kG * duration;
  const double pads = -delta("load_impulse_z_n_s") + delta("end_seat_impulse_n_s");
  EXPECT_NEAR(pads, wheels + rail_weight - delta("rail_momentum_down_kg_m_s"),
              4 * P * sum.dem_dt_s + 1e-4 * (wheels + rail_weight));
}

TEST(SectionRun, SlowTinySectionCarriesTheWheelsBalancesAndResumes) {
  const auto dir = fresh_dir("tiny_section");
  const Scenario s = write_scenario(dir, tiny_section());
  ASSERT_EQ(s.section.sleepers, 3);
  RunOptions o = test_options(dir / "straight", 2);
  o.cache_dir = dir / "cache";  // the split run reuses the pour
  RunSummary sum;
  ASSERT_EQ(run_scenario(s, o, sum), kRunCompleted);
  auto value = [&](const std::string& k) { return summary_value(sum, k); };
  auto series = [&](const std::string& k) { return summary_series(sum, k); };
  EXPECT_EQ(value("stones_lost"), 0.0);

  const Csv c = read_csv(o.out_dir / "timeseries.csv");
  ASSERT_GT(c.rows.size(), 50u);
  for (const auto& r : c.rows)
    for (double v : r) ASSERT_TRUE(std::isfinite(v));
  const auto& first = c.rows.front();
  const auto& last = c.rows.back();
  auto delta = [&](const std::string& col) { return last[c.col(col)] - first[c.col(col)]; };
  const double duration = delta("time_s");
  // 3 / beta = 2.54 m at 0.12 m: 22 seats each side.
  ASSERT_EQ(s.section.end_seats, 22);
  EXPECT_EQ(value("extension_seats_per_end"), 22.0);
  expect_rail_balance(c, sum, 22);

  // The DEM side's (ballast + 3 sleepers) vertical momentum: gravity, the
  // pads, the embankment and the shoulders, as the slice's (track_run_test).
  const double sleeper_mass = 3 * 2400.0 * 0.2 * 0.08 * 0.1;
  const double gravity = -(sum.dem_mass_kg + sleeper_mass) * kG * duration;
  const double load = delta("load_impulse_z_n_s");
  const double support = -delta("interface_impulse_z_n_s");
  const double shoulders = -delta("shoulder_impulse_z_n_s");
  const double scale = std::abs(gravity) + std::abs(load);
  EXPECT_NEAR(delta("dem_momentum_z_kg_m_s"), gravity + load + support + shoulders, 1e-3 * scale);

  // Each sleeper's peak share of a wheel is the beam on elastic foundation's
  // DF = beta s / 2 = 0.0709 for the track modulus of the load rule; the
  // ballast under the sleepers has another stiffness k, but beta goes as
  // k^(1/4): a factor of 2 in the share would take 16 in k. (Free rail ends
  // over the end sleepers gave them 0.2-0.3.)
  const auto share = series("rail_seat_peak_share");
  ASSERT_EQ(share.size(), 3u);
  const double df = value("distribution_factor");
  EXPECT_NEAR(df, 1.1814 * 0.12 / 2, 1e-4);
  for (double f : share) {
    EXPECT_GT(f, 0.5 * df);
    EXPECT_LT(f, 2.0 * df);
  }
  EXPECT_DOUBLE_EQ(value("middle_rail_seat_peak_share"), share[1]);
  // Every sleeper settled under the train (positive, within the bed's
  // compaction reserve, as the slice test bounds it).
  const auto settled = series("sleeper_settlements_m");
  ASSERT_EQ(settled.size(), 3u);
  const double n0 = value("bed_core_porosity");
  for (double u : settled) {
    EXPECT_GT(u, 0.0);
    EXPECT_LT(u, 0.1 * (n0 - 0.30) / 0.70 + 0.01);
  }
  EXPECT_DOUBLE_EQ(sum.sleeper_settlement_m.back(), last[c.col("sleeper2_settlement_m")]);
  // The rail's deflection line at the frames.
  EXPECT_TRUE(std::filesystem::exists(o.out_dir / "rail_000000.csv"));

  // Restart equivalence with the rail's state in the checkpoint.
  run_interrupted_then_resumed(s, o, dir / "split", 0.1);
  expect_same_outputs(dir / "straight", dir / "split");
}

// The default extension, measured on the section's sleepers (DESIGN.md §9):
// the probe's first loading beds the fresh bed in (its secant softer than the
// second unloading's), the extension is that support in series with the pad
// (k_eq / s, the track modulus), the auto extension reaches 3 / beta of that
// track, and the probe's stiffness is in the checkpoint: a run stopped and
// resumed equals the straight one.
TEST(SectionRun, SlowProbeMeasuresTheExtensionAndResumes) {
  const auto dir = fresh_dir("tiny_section_probe");
  const Scenario s = write_scenario(
      dir, replace(tiny_section(), "end_stiffness = \"track_modulus\"", "end_seats = -1"));
  ASSERT_EQ(s.section.end_stiffness, "measured");
  ASSERT_TRUE(s.section.end_seats_auto);
  RunOptions o = test_options(dir / "straight", 2);
  o.cache_dir = dir / "cache";
  RunSummary sum;
  ASSERT_EQ(run_scenario(s, o, sum), kRunCompleted);
  auto value = [&](const std::string& k) { return summary_value(sum, k); };
  const double k_load = value("probe_support_stiffness_loading_n_m");
  const double k_s = value("probe_support_stiffness_unloading_n_m");
  EXPECT_GT(k_load, 0.0);
  EXPECT_GT(k_s, k_load);
  const double k_pad = s.section.pad_stiffness, sp = 0.12;
  const double k_track = k_pad * k_s / (k_pad + k_s) / sp;
  EXPECT_NEAR(value("extension_track_modulus_n_m2"), k_track, 1e-12 * k_track);
  const double beta =
      std::pow(k_track / (4.0 * s.load_parameters.train.rail_bending_stiffness), 0.25);
  EXPECT_NEAR(value("extension_distribution_factor"), 0.5 * beta * sp, 1e-12);
  const int m = std::max(22, static_cast<int>(std::ceil(3.0 / beta / sp - 1e-9)));
  EXPECT_EQ(value("extension_seats_per_end"), m);
  // Equivalent plastic strain only accumulates: the zone when the train
  // started (the probe's) lies within the final one.
  EXPECT_GE(value("plastic_zone_before_loading_m3"), 0.0);
  EXPECT_LE(value("plastic_zone_before_loading_m3"), sum.plastic_zone_volume_m3);
  // (The rail's balance is the first test's: with the rail this long, the
  // first wheel starts on it and the last is still on it at the cycle's end.)
  run_interrupted_then_resumed(s, o, dir / "split", 0.1);
  expect_same_outputs(dir / "straight", dir / "split");
}

TEST(SectionRun, RefusesASectionThatDoesNotHoldItsSleepers) {
  const std::string t = tiny_section();
  auto refusal = [](const std::string& text) {
    try {
      (void)parse_scenario(text, "section.toml");
    } catch (const ScenarioError& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  const std::string m1 = refusal(replace(t, "slice_width = 0.36", "slice_width = 0.4"));
  EXPECT_NE(m1.find("geometry.slice_width"), std::string::npos) << m1;
  EXPECT_NE(m1.find("give geometry.slice_width = 0.36"), std::string::npos) << m1;
  const std::string m2 = refusal(replace(t, "width = 0.08", "width = 0.12"));
  EXPECT_NE(m2.find("sleeper.width"), std::string::npos) << m2;
  EXPECT_NE(m2.find("no crib"), std::string::npos) << m2;
}

}  // namespace
}  // namespace trackbed::app::testing
