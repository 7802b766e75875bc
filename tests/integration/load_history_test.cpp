// Load histories against closed forms: peak value, period, peak count and spacing, integral.
#include "trackbed/app/load_history.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

using namespace trackbed::app;

namespace {

// Trapezoidal integral of f over [a, b] with n intervals.
template <class F>
double integrate(F f, double a, double b, int n) {
  const double h = (b - a) / n;
  double s = 0.5 * (f(a) + f(b));
  for (int i = 1; i < n; ++i) s += f(a + i * h);
  return s * h;
}

}  // namespace

TEST(Hetenyi, InfluenceLineClosedForms) {
  const double beta = 1.2;
  EXPECT_DOUBLE_EQ(hetenyi_influence(beta, 0.0), 1.0);
  // Symmetric, first zero at beta x = 3 pi / 4.
  EXPECT_DOUBLE_EQ(hetenyi_influence(beta, 0.7), hetenyi_influence(beta, -0.7));
  EXPECT_NEAR(hetenyi_influence(beta, 0.75 * std::numbers::pi / beta), 0.0, 1e-15);
  // Integral over the whole line = 2 / beta.
  const double I =
      integrate([&](double x) { return hetenyi_influence(beta, x); }, -40.0, 40.0, 400000);
  EXPECT_NEAR(I, 2.0 / beta, 1e-8);
  // beta = (k / 4EI)^(1/4).
  EXPECT_NEAR(beam_wavenumber(6.416e6, 5.0e7), std::pow(5.0e7 / (4 * 6.416e6), 0.25), 1e-15);
}

TEST(TrainPassage, AxleLayoutOfCrhSet) {
  TrainPassageLoad load{TrainSpec{}};
  const auto& ax = load.axle_positions();
  ASSERT_EQ(ax.size(), 28u);
  // Car of 25 m, bogie centres 17.5 m, wheelbase 2.5 m: axles at 2.5, 5, 20, 22.5 m.
  EXPECT_DOUBLE_EQ(ax[0], 2.5);
  EXPECT_DOUBLE_EQ(ax[1], 5.0);
  EXPECT_DOUBLE_EQ(ax[2], 20.0);
  EXPECT_DOUBLE_EQ(ax[3], 22.5);
  EXPECT_DOUBLE_EQ(ax[27], 6 * 25.0 + 22.5);
}

TEST(TrainPassage, PeakIsExactlyTheRequestedForce) {
  TrainSpec spec;
  TrainPassageLoad load(spec);
  const double T = load.period();
  EXPECT_NEAR(T, 1.0 / 0.36, 1e-15);
  // A steady-state cycle (cycle 3: all earlier passages present), sampled 10x
  // finer than the constructor did: nothing exceeds the peak, and the peak is hit.
  double mx = 0.0;
  const int n = 400000;
  for (int i = 0; i <= n; ++i) mx = std::max(mx, load.force(3 * T + T * i / n));
  EXPECT_LE(mx, spec.peak_force * (1 + 1e-9));
  EXPECT_GE(mx, spec.peak_force * (1 - 1e-6));
  EXPECT_NEAR(load.force(3 * T + load.peak_time()), spec.peak_force, 1e-6 * spec.peak_force);
  // Periodic in steady state.
  for (double t : {0.1, 0.77, 1.9, 2.5}) {
    EXPECT_NEAR(load.force(3 * T + t), load.force(5 * T + t), 1e-9 * spec.peak_force);
  }
  // Nothing before the first train, and the first axle arrives after lead_distance / v.
  EXPECT_EQ(load.force(-1.0), 0.0);
  EXPECT_LT(load.force(0.0), 0.01 * spec.peak_force);
}

TEST(TrainPassage, OnePeakPerAxleAtAxleSpacingOverSpeed) {
  TrainSpec spec;
  spec.frequency = 0.2;  // a period longer than the passage: isolated trains
  TrainPassageLoad load(spec);
  // Count local maxima above 30 % of the peak in the first cycle.
  const int n = 200000;
  const double T = load.period();
  std::vector<double> peaks;
  double f0 = load.force(0), f1 = load.force(T / n);
  for (int i = 2; i <= n; ++i) {
    const double f2 = load.force(T * i / n);
    if (f1 > f0 && f1 >= f2 && f1 > 0.3 * spec.peak_force) peaks.push_back(T * (i - 1) / n);
    f0 = f1;
    f1 = f2;
  }
  ASSERT_EQ(peaks.size(), 28u);
  // First peak near lead_distance / v, axle pairs of a bogie 2.5 m / v apart
  // (the neighbour shifts each peak by well under a sample of 1.4e-5 s... within 2 %).
  const double v = spec.speed;
  EXPECT_NEAR(peaks[0], spec.lead_distance / v, 0.02 * spec.axle_spacing / v);
  EXPECT_NEAR(peaks[1] - peaks[0], spec.axle_spacing / v, 0.05 * spec.axle_spacing / v);
  // Last peak: 170 m behind the first.
  EXPECT_NEAR(peaks[27] - peaks[0], 170.0 / v, 0.02 * spec.axle_spacing / v);
}

TEST(TrainPassage, IntegralOverACycleIsAxlesTimesTwoOverBetaV) {
  TrainSpec spec;
  spec.uplift = true;  // the full influence line, negative lobes included
  TrainPassageLoad load(spec);
  const double T = load.period();
  // Steady state: the cycle integral equals the integral of one whole passage,
  // 28 axles x 2/(beta v), times the scale.
  const double I = integrate([&](double t) { return load.force(t); }, 4 * T, 5 * T, 400000);
  const double expect = load.scale() * 28 * 2.0 / (spec.beta * spec.speed);
  EXPECT_NEAR(I, expect, 1e-7 * expect);
}

// The slice load is that of one wheel: the scale comes from one passage alone,
// so a train repeated at its closest allowed spacing peaks at the same force
// as the same train running alone. (8 cars at 0.36 Hz used to be accepted and
// scaled by the double peak where two trains met: its wheels carried half.)
TEST(TrainPassage, ScaledByOnePassageAndOverlappingTrainsRefused) {
  TrainSpec spec;
  spec.cars = 8;
  try {
    TrainPassageLoad bad(spec);
    ADD_FAILURE() << "8 cars at 0.36 Hz overlap and must be refused";
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("overlap"), std::string::npos) << m;
    EXPECT_NE(m.find("cars = 7 or fewer"), std::string::npos) << m;
  }
  // The closest allowed spacing: the next first axle one wheelbase behind the last.
  spec.cars = 2;
  const double span = 25.0 + 17.5 + 2.5;
  spec.frequency = spec.speed / (span + spec.axle_spacing);
  TrainPassageLoad close(spec);
  TrainSpec alone_spec = spec;
  alone_spec.frequency = 0.01;
  TrainPassageLoad alone(alone_spec);
  EXPECT_NEAR(close.scale(), alone.scale(), 1e-12 * alone.scale());
  double mx_close = 0.0, mx_alone = 0.0;
  const double T = close.period();
  const int n = 200000;
  for (int i = 0; i <= n; ++i) {
    mx_close = std::max(mx_close, close.force(3 * T + T * i / n));
    mx_alone = std::max(mx_alone, alone.force(T * i / n));
  }
  EXPECT_NEAR(mx_alone, spec.peak_force, 1e-6 * spec.peak_force);
  // The neighbours change a wheel's peak by at most exp(-beta a) of it.
  EXPECT_NEAR(mx_close, spec.peak_force,
              std::exp(-spec.beta * spec.axle_spacing) * spec.peak_force);
  EXPECT_GT(mx_close, 0.9 * spec.peak_force);
}

TEST(TrainPassage, RefusesBadGeometry) {
  TrainSpec s;
  s.bogie_spacing = 24.0;  // + 2.5 m wheelbase > 25 m car
  EXPECT_THROW(TrainPassageLoad{s}, std::invalid_argument);
  s = TrainSpec{};
  s.speed = 0.0;
  EXPECT_THROW(TrainPassageLoad{s}, std::invalid_argument);
}

TEST(Haversine, PeakPeriodAndIntegral) {
  HaversineLoad h(30e3, 40e3, 2.0);
  EXPECT_DOUBLE_EQ(h.period(), 0.5);
  EXPECT_NEAR(h.force(0.0), 10e3, 1e-9);
  EXPECT_NEAR(h.force(0.25), 70e3, 1e-9);
  EXPECT_NEAR(h.force(0.5), 10e3, 1e-9);
  const double I = integrate([&](double t) { return h.force(t); }, 0.0, 0.5, 10000);
  EXPECT_NEAR(I, 40e3 * 0.5, 1e-6);
  EXPECT_THROW(HaversineLoad(-1.0, 0.0, 1.0), std::invalid_argument);
  EXPECT_THROW(HaversineLoad(1.0, 0.0, 0.0), std::invalid_argument);
}

TEST(CsvLoad, InterpolatesAndRefusesBadFiles) {
  const auto dir = std::filesystem::temp_directory_path() / "trackbed_csv_load_test";
  std::filesystem::create_directories(dir);
  const auto good = dir / "good.csv";
  std::ofstream(good) << "# comment\ntime,force,other\n0,0,9\n1,100,9\n3,-100,9\n";
  CsvLoad c(good.string(), "time", "force", CsvBeyond::kError, 0.0, 2.0);
  EXPECT_DOUBLE_EQ(c.period(), 3.0);
  EXPECT_DOUBLE_EQ(c.force(0.5), 100.0);
  EXPECT_DOUBLE_EQ(c.force(2.0), 0.0);
  EXPECT_DOUBLE_EQ(c.force(3.0), -200.0);
  try {
    (void)c.force(3.5);
    FAIL() << "expected a throw past the table";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("beyond"), std::string::npos) << e.what();
  }
  CsvLoad rep(good.string(), "time", "force", CsvBeyond::kRepeat, 0.0, 1.0);
  EXPECT_DOUBLE_EQ(rep.force(3.5), rep.force(0.5));
  CsvLoad hold(good.string(), "time", "force", CsvBeyond::kHold, 0.0, 1.0);
  EXPECT_DOUBLE_EQ(hold.force(10.0), -100.0);

  auto refuse = [&](const std::string& text, const std::string& needle) {
    const auto p = dir / "bad.csv";
    std::ofstream(p) << text;
    try {
      CsvLoad bad(p.string(), "time", "force", CsvBeyond::kError, 0.0, 1.0);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  refuse("t,f\n0,1\n1,2\n", "header must name");
  refuse("time,force\n0,1\n0,2\n", "increase strictly");
  refuse("time,force\n0,1\n1,abc\n", "bad.csv:3: column 'force': 'abc' is not a finite number");
  refuse("time,force\n0,1\n", "at least 2 rows");
  refuse("time,force\n0,1\n1\n", "row has 1 columns");
  EXPECT_THROW(CsvLoad((dir / "missing.csv").string(), "time", "force", CsvBeyond::kError, 0, 1),
               std::runtime_error);
  std::filesystem::remove_all(dir);
}
