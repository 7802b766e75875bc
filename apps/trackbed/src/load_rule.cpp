#include "trackbed/app/load_rule.hpp"

#include "trackbed/app/scenario.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace trackbed::app {

SliceLoad slice_load(double wheel_load, double distribution_factor, double beta,
                     double sleeper_spacing, int rail_seats, double slice_width,
                     double override_force) {
  auto positive = [](double v, const char* what) {
    if (!(v > 0.0))
      throw std::invalid_argument(fmt::format("load rule: {} = {} must be positive", what, v));
  };
  positive(wheel_load, "wheel_load P [N]");
  positive(sleeper_spacing, "sleeper_spacing s [m]");
  positive(slice_width, "slice width w [m]");
  if (!(distribution_factor >= 0.0 && distribution_factor <= 1.0))
    throw std::invalid_argument(
        fmt::format("load rule: distribution_factor = {} must lie in [0, 1] (0: from the beam)",
                    distribution_factor));
  SliceLoad l;
  l.wheel_load = wheel_load;
  l.beta = beta;
  l.sleeper_spacing = sleeper_spacing;
  l.rail_seats = rail_seats;
  l.slice_width = slice_width;
  l.factor_from_beam = distribution_factor == 0.0;
  if (l.factor_from_beam) {
    positive(beta, "beam wavenumber beta [1/m]");
    // Zimmermann: the rail-seat force under a wheel is the continuous support
    // pressure at the wheel, P beta / 2 per metre, over one spacing.
    l.distribution_factor = beta * sleeper_spacing / 2.0;
  } else {
    l.distribution_factor = distribution_factor;
  }
  l.rail_seat_load = l.distribution_factor * wheel_load;
  l.rule_force = rail_seats * l.rail_seat_load * slice_width / sleeper_spacing;
  l.overridden = override_force > 0.0;
  l.slice_force = l.overridden ? override_force : l.rule_force;
  return l;
}

std::string SliceLoad::describe() const {
  std::string t = fmt::format(
      "load rule: wheel load P {:.4g} kN x distribution factor {:.4f} ({}) = rail-seat load "
      "{:.4g} kN\n",
      wheel_load / 1e3, distribution_factor,
      factor_from_beam
          ? fmt::format("beam: beta s / 2, beta {:.4f} 1/m, s {:.3g} m", beta, sleeper_spacing)
          : std::string("given"),
      rail_seat_load / 1e3);
  t += fmt::format(
      "  x {} rail seat(s) x slice width / sleeper spacing {:.3g} m / {:.3g} m = slice load {:.4g} "
      "kN\n",
      rail_seats, slice_width, sleeper_spacing, rule_force / 1e3);
  if (overridden) {
    t += fmt::format(
        "  overridden by load.train.peak_force: {:.4g} kN on the slice ({:.2f} x the rule)\n",
        slice_force / 1e3, slice_force / rule_force);
  }
  return t;
}

double squeezed_layer_limit_pressure(double cohesion, double width, double thickness) {
  if (!(thickness > 0.0) || !(width > 0.0))
    throw std::invalid_argument("squeezed_layer_limit_pressure: width and thickness must be > 0");
  return 2.0 * cohesion * (1.0 + width / (4.0 * thickness));
}

std::string BearingCheck::describe() const {
  std::string t = fmt::format(
      "embankment top: mean traffic pressure {:.3g} kPa + dead load {:.3g} kPa (ballast, sleeper) "
      "against the limit pressure {:.3g} kPa (squeezed layer 2c (1 + B/4H)): ratio {:.2f}\n",
      traffic_pressure / 1e3, dead_pressure / 1e3, limit_pressure / 1e3, ratio());
  if (ratio() > 1.0) {
    t += fmt::format(
        "warning: the load exceeds the embankment's bearing capacity by {:.0f} %: expect the "
        "embankment to squeeze out (a bearing failure); lower the slice load (the load rule "
        "keys of [load.train]) or strengthen the embankment (materials.embankment.cohesion)\n",
        100.0 * (ratio() - 1.0));
  }
  return t;
}

BearingCheck track_bearing_check(const Scenario& s, double ballast_mass) {
  constexpr double g = 9.81;
  BearingCheck b;
  const Geometry& geo = s.geometry;
  const double w = geo.slice_width;
  const double area = geo.embankment_top_width * w;
  double peak = 0.0;
  if (s.slice_load) {
    peak = s.slice_load->slice_force;
  } else if (s.load) {
    for (int i = 0; i <= 2000; ++i)
      peak = std::max(peak, std::abs(s.load->force(s.load->period() * i / 2000.0)));
  }
  b.traffic_pressure = peak / area;
  if (!(ballast_mass > 0.0)) {
    const double layer =
        0.5 * (geo.ballast_bottom_width + geo.ballast_top_width) * geo.ballast_height * w;
    ballast_mass = layer * (1.0 - 0.4) * s.material(s.ballast.material).density;
  }
  const double sleeper = s.material(s.sleeper.material).density * s.sleeper.length *
                         s.sleeper.width * s.sleeper.height;
  b.dead_pressure = (ballast_mass + sleeper) * g / area;
  const Material& e = s.material("embankment");
  if (e.model == "drucker_prager") {
    b.limit_pressure =
        squeezed_layer_limit_pressure(e.cohesion, geo.embankment_top_width, geo.embankment_height);
  }
  return b;
}

}  // namespace trackbed::app
