// The load a slice carries and the embankment's bearing check (issue 17,
// docs/DESIGN.md §6.4): the chain wheel load -> rail-seat load -> slice load
// from the defaults against the closed form, the override, the warning of
// `trackbed check`, and the squeezed-layer estimate against the FE limit load.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <numbers>

#include "run_test_support.hpp"
#include "trackbed/app/load_rule.hpp"
#include "trackbed/app/runner.hpp"
#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/static_solver.hpp"

namespace trackbed::app::testing {
namespace {

std::string quick_track() {
  return read_file(std::filesystem::path(TRACKBED_SOURCE_DIR) / "scenarios" / "quick_track.toml");
}

// The defaults: UIC60 EI = 6.416e6 N m^2 on k = 50 MN/m^2, s = 0.6 m, w = 0.23 m,
// P = 75 kN, one rail seat. beta = (k / 4EI)^(1/4), DF = beta s / 2.
TEST(LoadRule, ChainFromTheDefaultsIsTheClosedForm) {
  const Scenario s = parse_scenario(quick_track(), "quick_track.toml");
  ASSERT_TRUE(s.slice_load.has_value());
  const SliceLoad& l = *s.slice_load;
  const double beta = std::pow(5.0e7 / (4.0 * 6.416e6), 0.25);
  EXPECT_NEAR(l.beta, beta, 1e-12 * beta);
  EXPECT_NEAR(beta, 1.181, 5e-4);  // docs/DESIGN.md's rounded figure
  EXPECT_TRUE(l.factor_from_beam);
  EXPECT_NEAR(l.distribution_factor, beta * 0.6 / 2.0, 1e-15);
  EXPECT_NEAR(l.rail_seat_load, 75e3 * beta * 0.3, 1e-9);
  const double slice = 75e3 * beta * 0.3 * 0.23 / 0.6;
  EXPECT_NEAR(l.slice_force, slice, 1e-9);
  EXPECT_NEAR(slice, 10.19e3, 5.0);  // the 10.2 kN of the issue
  EXPECT_FALSE(l.overridden);
  // The train history peaks at exactly the slice load.
  double peak = 0.0;
  for (int i = 0; i <= 20000; ++i) peak = std::max(peak, s.load->force(s.load->period() * i / 2e4));
  EXPECT_NEAR(peak, slice, 1e-6 * slice);
  // Bearing check: 10.19 kN over the 2.0 m x 0.23 m top is 22.2 kPa; the
  // squeezed layer's limit 2c (1 + B / 4H) = 20 kPa x (1 + 2 / 1.2) = 53.3 kPa.
  const BearingCheck b = track_bearing_check(s);
  EXPECT_NEAR(b.traffic_pressure, slice / (2.0 * 0.23), 1e-9);
  EXPECT_NEAR(b.limit_pressure, 2.0 * 10e3 * (1.0 + 2.0 / 1.2), 1e-9);
  EXPECT_LT(b.ratio(), 1.0);
  EXPECT_EQ(describe_scenario(s).find("warning"), std::string::npos);
}

TEST(LoadRule, GivenFactorRailSeatsAndOverride) {
  std::string text =
      replace(quick_track(), "distribution_factor = 0.0", "distribution_factor = 0.5");
  text = replace(text, "sleeper_spacing = 0.6", "sleeper_spacing = 0.6\nrail_seats = 2");
  const Scenario s = parse_scenario(text, "given.toml");
  EXPECT_FALSE(s.slice_load->factor_from_beam);
  EXPECT_NEAR(s.slice_load->slice_force, 2 * 0.5 * 75e3 * 0.23 / 0.6, 1e-9);
  // The literal 75 kN on the slice: 163 kPa on the top, three times the limit.
  const Scenario o = parse_scenario(
      replace(quick_track(), "sleeper_spacing = 0.6", "sleeper_spacing = 0.6\npeak_force = 75e3"),
      "literal.toml");
  EXPECT_TRUE(o.slice_load->overridden);
  EXPECT_EQ(o.slice_load->slice_force, 75e3);
  const BearingCheck b = track_bearing_check(o);
  EXPECT_NEAR(b.traffic_pressure, 75e3 / 0.46, 1e-9);
  EXPECT_GT(b.ratio(), 3.0);
  const std::string text_check = describe_scenario(o);
  EXPECT_NE(text_check.find("warning: the load exceeds the embankment's bearing capacity"),
            std::string::npos)
      << text_check;
  EXPECT_NE(text_check.find("overridden by load.train.peak_force"), std::string::npos);
}

// The squeezed-layer estimate (Prandtl, phi left out) against the FE limit
// load of the reference embankment (Drucker–Prager c = 10 kPa, phi = 15 deg,
// on the elastic foundation, geostatic state first), raised in static steps
// of 2.5 kPa until Newton finds no equilibrium: within 10 %. ("Slow": about
// 30 s of static plastic solves; the sanitizer pass skips it.)
TEST(LoadRule, SlowSqueezedLayerEstimateMatchesTheFeLimitLoad) {
  namespace c = trackbed::continuum;
  c::TrackSubstructureSpec spec;  // the reference geometry
  spec.nx_embankment = 16;
  spec.nx_side = 4;
  spec.ny = 1;
  spec.nz_foundation = 2;
  spec.nz_embankment = 3;
  c::DruckerPrager dp;
  dp.youngs_modulus = 25e6;
  dp.poisson_ratio = 0.3;
  dp.cohesion = 10e3;
  dp.friction_angle = 15.0 * std::numbers::pi / 180.0;
  const double g = 9.81;
  c::Model model(c::make_track_substructure_mesh(spec),
                 {{c::LinearElastic{300e6, 0.3}, 27e3 / g}, {dp, 20e3 / g}});
  for (const char* f : {"x_min", "x_max"}) model.fix_node_set(f, {true, false, false});
  for (const char* f : {"y_min", "y_max"}) model.fix_node_set(f, {false, true, false});
  model.fix_node_set("bottom", {false, false, true});
  const Eigen::VectorXd gravity = c::geostatic_initialize(model, Eigen::Vector3d(0, 0, -g), 2);
  Eigen::VectorXd unit = Eigen::VectorXd::Zero(gravity.size());
  model.add_face_pressure(model.face_set("embankment_top"), 1.0, unit);
  c::NewtonOptions newton;
  newton.max_iterations = 40;
  newton.residual_tolerance = 1e-6;
  c::StaticSolver solver(model, newton);
  double carried = 0.0;
  for (int k = 1; k <= 40; ++k) {
    const double p = 2.5e3 * k;
    try {
      solver.solve(gravity + p * unit, 1);
    } catch (const std::exception&) {
      break;
    }
    carried = p;
  }
  const double estimate = squeezed_layer_limit_pressure(10e3, 2.0, 0.3);
  EXPECT_NEAR(estimate, 53.33e3, 10.0);
  EXPECT_GT(carried, 0.0);
  EXPECT_NEAR(carried / estimate, 1.0, 0.10) << "FE carried " << carried << " Pa";
  std::cout << "FE limit load: carried " << carried << " Pa, estimate " << estimate << " Pa\n";
}

}  // namespace
}  // namespace trackbed::app::testing
