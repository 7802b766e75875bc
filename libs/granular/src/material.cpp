#include "trackbed/granular/material.hpp"

#include <cmath>
#include <mutex>
#include <numbers>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include <fmt/format.h>

namespace trackbed::granular {

void Material::validate() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("Material: " + what); };
  if (!(density > 0.0)) fail(fmt::format("density = {} kg/m^3 must be > 0", density));
  if (!(youngs_modulus > 0.0))
    fail(fmt::format(
        "youngs_modulus = {} Pa must be > 0 (+infinity, Material::rigid, for a rigid wall)",
        youngs_modulus));
  if (!(poisson_ratio > -1.0 && poisson_ratio < 0.5))
    fail(fmt::format("poisson_ratio = {} must lie in (-1, 0.5)", poisson_ratio));
  if (!(friction >= 0.0)) fail(fmt::format("friction = {} must be >= 0", friction));
  if (!(restitution > 0.0 && restitution <= 1.0))
    fail(fmt::format("restitution = {} must lie in (0, 1]", restitution));
  if (std::isnan(damping_time)) fail("damping_time is NaN; use < 0 to calibrate from restitution");
  if (!(reference_impact_speed >= 0.0 && std::isfinite(reference_impact_speed)))
    fail(fmt::format(
        "reference_impact_speed = {} m/s must be a finite speed > 0 (the normal impact speed at "
        "which `restitution` holds), or 0 to use the engine's "
        "ContactModel::reference_impact_speed",
        reference_impact_speed));
}

PairMaterial mix(const Material& a, const Material& b) {
  PairMaterial p;
  p.effective_modulus = effective_modulus(a, b);
  p.effective_shear = effective_shear_modulus(a, b);
  p.friction = pair_friction(a, b);
  p.restitution = pair_restitution(a, b);
  p.damping_time = pair_damping_time(a, b);
  p.reference_impact_speed = pair_reference_impact_speed(a, b, 0.0);
  return p;
}

double hertz_normal_stiffness(double effective_modulus, double effective_radius) {
  return (4.0 / 3.0) * effective_modulus * std::sqrt(effective_radius);
}

namespace {

enum class ImpactLaw { HertzViscoelastic, HertzMassVelocity, Linear };

// Restitution of the dimensionless impact X'' = -max(0, elastic + damping), X(0) = 0,
// X'(0) = 1, by RK4; the contact lasts about 3 time units undamped.
double impact_restitution(ImpactLaw law, double c) {
  constexpr double h = 2e-4;
  auto acc = [law, c](double x, double v) {
    const double xp = std::max(x, 0.0);
    double f = 0.0;
    switch (law) {
      case ImpactLaw::HertzViscoelastic:
        f = xp * std::sqrt(xp) + 1.5 * c * std::sqrt(xp) * v;
        break;
      case ImpactLaw::HertzMassVelocity:
        f = xp * std::sqrt(xp) + 2.0 * c * std::sqrt(1.5) * std::sqrt(std::sqrt(xp)) * v;
        break;
      case ImpactLaw::Linear:
        f = xp + 2.0 * c * v;
        break;
    }
    return -std::max(f, 0.0);
  };
  double x = 0.0, v = 1.0;
  for (int n = 0; n < 400000; ++n) {
    const double k1x = v, k1v = acc(x, v);
    const double k2x = v + 0.5 * h * k1v, k2v = acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v);
    const double k3x = v + 0.5 * h * k2v, k3v = acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v);
    const double k4x = v + h * k3v, k4v = acc(x + h * k3x, v + h * k3v);
    const double xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
    const double vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    if (xn <= 0.0 && n > 0) {
      const double f = x / (x - xn);  // separation inside this step
      return -(v + f * (vn - v));
    }
    x = xn;
    v = vn;
  }
  return 0.0;
}

double invert_restitution(ImpactLaw law, double restitution, const char* what) {
  if (!(restitution > 0.0 && restitution <= 1.0))
    throw std::invalid_argument(
        fmt::format("{}: restitution e = {} must lie in (0, 1]", what, restitution));
  if (restitution == 1.0) return 0.0;
  // Remembered per (law, e), process-wide: the inversion (60 impact integrals) is a
  // pure function of them, and a domain decomposition builds an engine, hence
  // calibrates, at every migration (issue 22: two thirds of its time without this).
  static std::mutex memo_mutex;
  static std::vector<std::tuple<ImpactLaw, double, double>> memo;
  {
    const std::lock_guard<std::mutex> lock(memo_mutex);
    for (const auto& [l, e, c] : memo)
      if (l == law && e == restitution) return c;
  }
  double lo = 0.0, hi = 0.25;
  while (impact_restitution(law, hi) > restitution) {
    hi *= 2.0;
    if (hi > 1e6)
      throw std::invalid_argument(
          fmt::format("{}: restitution e = {} is unreachable", what, restitution));
  }
  for (int it = 0; it < 60 && hi - lo > 1e-13 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (impact_restitution(law, mid) > restitution ? lo : hi) = mid;
  }
  const double c = 0.5 * (lo + hi);
  const std::lock_guard<std::mutex> lock(memo_mutex);
  memo.emplace_back(law, restitution, c);
  return c;
}

void check_damping(double d, const char* what) {
  if (!(d >= 0.0)) throw std::invalid_argument(fmt::format("{}: damping {} must be >= 0", what, d));
}

}  // namespace

double hertz_restitution_from_damping_number(double c) {
  check_damping(c, "hertz_restitution_from_damping_number");
  return impact_restitution(ImpactLaw::HertzViscoelastic, c);
}

double hertz_damping_number(double restitution) {
  return invert_restitution(ImpactLaw::HertzViscoelastic, restitution, "hertz_damping_number");
}

double linear_damping_ratio(double restitution) {
  return invert_restitution(ImpactLaw::Linear, restitution, "linear_damping_ratio");
}

double linear_restitution(double damping_ratio) {
  check_damping(damping_ratio, "linear_restitution");
  return impact_restitution(ImpactLaw::Linear, damping_ratio);
}

double hertz_mass_velocity_damping_ratio(double restitution) {
  return invert_restitution(ImpactLaw::HertzMassVelocity, restitution,
                            "hertz_mass_velocity_damping_ratio");
}

double hertz_mass_velocity_restitution(double damping_ratio) {
  check_damping(damping_ratio, "hertz_mass_velocity_restitution");
  return impact_restitution(ImpactLaw::HertzMassVelocity, damping_ratio);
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

double rayleigh_time_step(const Material& m, double min_radius) {
  if (!(min_radius > 0.0))
    throw std::invalid_argument(
        fmt::format("rayleigh_time_step: min_radius = {} m must be > 0", min_radius));
  return std::numbers::pi * min_radius / (0.163 * m.poisson_ratio + 0.8766) *
         std::sqrt(m.density / m.shear_modulus());
}

}  // namespace trackbed::granular
