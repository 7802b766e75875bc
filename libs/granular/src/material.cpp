#include "trackbed/granular/material.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

namespace trackbed::granular {

void Material::validate() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("Material: " + what); };
  if (!(density > 0.0)) fail(fmt::format("density = {} kg/m^3 must be > 0", density));
  if (!(youngs_modulus > 0.0))
    fail(fmt::format("youngs_modulus = {} Pa must be > 0", youngs_modulus));
  if (!(poisson_ratio > -1.0 && poisson_ratio < 0.5))
    fail(fmt::format("poisson_ratio = {} must lie in (-1, 0.5)", poisson_ratio));
  if (!(friction >= 0.0)) fail(fmt::format("friction = {} must be >= 0", friction));
  if (!(restitution > 0.0 && restitution <= 1.0))
    fail(fmt::format("restitution = {} must lie in (0, 1]", restitution));
  if (std::isnan(damping_time)) fail("damping_time is NaN; use < 0 to calibrate from restitution");
}

PairMaterial mix(const Material& a, const Material& b) {
  PairMaterial p;
  const double ga = a.shear_modulus(), gb = b.shear_modulus();
  p.effective_modulus = 1.0 / ((1.0 - a.poisson_ratio * a.poisson_ratio) / a.youngs_modulus +
                               (1.0 - b.poisson_ratio * b.poisson_ratio) / b.youngs_modulus);
  p.effective_shear = 1.0 / ((2.0 - a.poisson_ratio) / ga + (2.0 - b.poisson_ratio) / gb);
  p.friction = std::sqrt(a.friction * b.friction);
  p.restitution = std::sqrt(a.restitution * b.restitution);
  p.damping_time = (a.damping_time >= 0.0 && b.damping_time >= 0.0)
                       ? 0.5 * (a.damping_time + b.damping_time)
                       : -1.0;
  p.hertz_damping_number = hertz_damping_number(p.restitution);
  p.damping_ratio = linear_damping_ratio(p.restitution);
  return p;
}

double hertz_normal_stiffness(double effective_modulus, double effective_radius) {
  return (4.0 / 3.0) * effective_modulus * std::sqrt(effective_radius);
}

double hertz_restitution_from_damping_number(double c) {
  if (c < 0.0)
    throw std::invalid_argument(fmt::format("hertz damping number c = {} must be >= 0", c));
  // RK4 on the dimensionless impact; contact lasts about 3 time units undamped.
  constexpr double h = 2e-4;
  auto acc = [c](double x, double v) {
    const double s = std::sqrt(std::max(x, 0.0));
    return -x * s - 1.5 * c * s * v;
  };
  double x = 0.0, v = 1.0;
  for (int n = 0; n < 200000; ++n) {
    const double k1x = v, k1v = acc(x, v);
    const double k2x = v + 0.5 * h * k1v, k2v = acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v);
    const double k3x = v + 0.5 * h * k2v, k3v = acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v);
    const double k4x = v + h * k3v, k4v = acc(x + h * k3x, v + h * k3v);
    const double xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
    const double vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    if (xn <= 0.0 && n > 0) {
      // Separation inside this step: interpolate the velocity at x = 0.
      const double f = x / (x - xn);
      return -(v + f * (vn - v));
    }
    if (vn >= 0.0 && v < 0.0) return 0.0;  // stuck (over-damped): no rebound
    x = xn;
    v = vn;
  }
  return 0.0;
}

double hertz_damping_number(double restitution) {
  if (!(restitution > 0.0 && restitution <= 1.0))
    throw std::invalid_argument(fmt::format(
        "restitution e = {} must lie in (0, 1] for the Hertz damping calibration", restitution));
  if (restitution == 1.0) return 0.0;
  double lo = 0.0, hi = 0.5;
  while (hertz_restitution_from_damping_number(hi) > restitution) hi *= 2.0;
  for (int it = 0; it < 60 && hi - lo > 1e-12 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (hertz_restitution_from_damping_number(mid) > restitution ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

double hertz_damping_time(double restitution, double impact_speed, double effective_mass,
                          double normal_stiffness) {
  if (!(impact_speed > 0.0 && effective_mass > 0.0 && normal_stiffness > 0.0))
    throw std::invalid_argument(fmt::format(
        "hertz_damping_time: impact_speed = {} m/s, effective_mass = {} kg and normal_stiffness = "
        "{} N/m^1.5 must all be > 0",
        impact_speed, effective_mass, normal_stiffness));
  const double x0 = std::pow(effective_mass * impact_speed * impact_speed / normal_stiffness, 0.4);
  return hertz_damping_number(restitution) * x0 / impact_speed;
}

double hertz_restitution(double damping_time, double impact_speed, double effective_mass,
                         double normal_stiffness) {
  if (!(impact_speed > 0.0 && effective_mass > 0.0 && normal_stiffness > 0.0 &&
        damping_time >= 0.0))
    throw std::invalid_argument(fmt::format(
        "hertz_restitution: damping_time = {} s must be >= 0 and impact_speed = {} m/s, "
        "effective_mass = {} kg, normal_stiffness = {} N/m^1.5 > 0",
        damping_time, impact_speed, effective_mass, normal_stiffness));
  const double x0 = std::pow(effective_mass * impact_speed * impact_speed / normal_stiffness, 0.4);
  return hertz_restitution_from_damping_number(damping_time * impact_speed / x0);
}

double linear_damping_ratio(double restitution) {
  if (!(restitution > 0.0 && restitution <= 1.0))
    throw std::invalid_argument(fmt::format("restitution e = {} must lie in (0, 1]", restitution));
  const double l = std::log(restitution);
  return -l / std::sqrt(std::numbers::pi * std::numbers::pi + l * l);
}

double linear_restitution(double damping_ratio) {
  if (damping_ratio < 0.0)
    throw std::invalid_argument(fmt::format("damping ratio {} must be >= 0", damping_ratio));
  if (damping_ratio >= 1.0) return 0.0;
  return std::exp(-damping_ratio * std::numbers::pi /
                  std::sqrt(1.0 - damping_ratio * damping_ratio));
}

double rayleigh_time_step(const Material& m, double min_radius) {
  if (!(min_radius > 0.0))
    throw std::invalid_argument(
        fmt::format("rayleigh_time_step: min_radius = {} m must be > 0", min_radius));
  return std::numbers::pi * min_radius / (0.163 * m.poisson_ratio + 0.8766) *
         std::sqrt(m.density / m.shear_modulus());
}

}  // namespace trackbed::granular
