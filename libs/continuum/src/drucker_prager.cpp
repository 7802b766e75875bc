// Drucker–Prager elastic–perfectly-plastic law (drucker_prager.hpp): cone coefficients,
// return mapping and consistent tangent.
#include "trackbed/continuum/drucker_prager.hpp"

#include "elastic_parameters.hpp"

#include <fmt/format.h>
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace trackbed::continuum {
namespace {

// Cone coefficients for an angle a by the chosen Mohr–Coulomb match
// (de Souza Neto et al. §6.4.2 / eqs. (6.121)-(6.123)).
double cone_eta(double a, MohrCoulombMatch m) {
  const double s = std::sin(a);
  switch (m) {
    case MohrCoulombMatch::Compression:
      return 6.0 * s / (std::sqrt(3.0) * (3.0 - s));
    case MohrCoulombMatch::Extension:
      return 6.0 * s / (std::sqrt(3.0) * (3.0 + s));
    case MohrCoulombMatch::PlaneStrain: {
      const double t = std::tan(a);
      return 3.0 * t / std::sqrt(9.0 + 12.0 * t * t);
    }
  }
  return 0.0;
}

double cone_xi(double a, MohrCoulombMatch m) {
  const double s = std::sin(a), c = std::cos(a);
  switch (m) {
    case MohrCoulombMatch::Compression:
      return 6.0 * c / (std::sqrt(3.0) * (3.0 - s));
    case MohrCoulombMatch::Extension:
      return 6.0 * c / (std::sqrt(3.0) * (3.0 + s));
    case MohrCoulombMatch::PlaneStrain: {
      const double t = std::tan(a);
      return 3.0 / std::sqrt(9.0 + 12.0 * t * t);
    }
  }
  return 0.0;
}

}  // namespace

double sqrt_j2(const Voigt& s) {
  const double p = mean_stress(s);
  const double a = s[0] - p, b = s[1] - p, c = s[2] - p;
  const double j2 = 0.5 * (a * a + b * b + c * c) + s[3] * s[3] + s[4] * s[4] + s[5] * s[5];
  return std::sqrt(std::max(j2, 0.0));
}

void DruckerPrager::validate() const {
  material_detail::check_elastic("DruckerPrager", youngs_modulus, poisson_ratio);
  if (!(cohesion >= 0.0) || !std::isfinite(cohesion))
    throw std::invalid_argument(
        fmt::format("DruckerPrager: cohesion must be >= 0 and finite, got {} Pa", cohesion));
  if (!(friction_angle >= 0.0 && friction_angle < 0.5 * std::numbers::pi))
    throw std::invalid_argument(fmt::format(
        "DruckerPrager: friction angle must lie in [0, pi/2) rad, got {} rad (angles are in "
        "radians)",
        friction_angle));
  if (!(dilation_angle >= 0.0 && dilation_angle <= friction_angle))
    throw std::invalid_argument(fmt::format(
        "DruckerPrager: dilation angle must lie in [0, friction angle = {}] rad, got {} rad",
        friction_angle, dilation_angle));
  if (cohesion == 0.0 && friction_angle == 0.0)
    throw std::invalid_argument(
        "DruckerPrager: cohesion and friction angle are both zero (no strength); give c > 0 or "
        "phi > 0");
}

double DruckerPrager::eta() const { return cone_eta(friction_angle, match); }
double DruckerPrager::xi() const { return cone_xi(friction_angle, match); }
double DruckerPrager::eta_bar() const { return cone_eta(dilation_angle, match); }

double DruckerPrager::yield_function(const Voigt& stress) const {
  return sqrt_j2(stress) + eta() * mean_stress(stress) - xi() * cohesion;
}

DruckerPrager::Constants DruckerPrager::constants() const {
  const double e = youngs_modulus, nu = poisson_ratio;
  Constants c;
  c.elastic = elasticity();
  c.shear = e / (2.0 * (1.0 + nu));
  c.bulk = e / (3.0 * (1.0 - 2.0 * nu));
  c.eta = eta();
  c.xi = xi();
  c.eta_bar = eta_bar();
  return c;
}

void DruckerPrager::update(const Voigt& strain, const MaterialPoint& old, MaterialPoint& out,
                           Tangent& tangent) const {
  update(strain, old, out, tangent, constants());
}

void DruckerPrager::update(const Voigt& strain, const MaterialPoint& old, MaterialPoint& out,
                           Tangent& tangent, const Constants& cst) const {
  const double g = cst.shear;
  const double k = cst.bulk;
  const Tangent& de = cst.elastic;
  const Voigt d_strain = strain - old.strain;
  const Voigt trial = old.stress + de * d_strain;

  out = old;
  out.strain = strain;
  const double et = cst.eta, x = cst.xi, eb = cst.eta_bar;
  const double p_tr = mean_stress(trial);
  const double q_tr = sqrt_j2(trial);  // sqrt(J2) of the trial stress
  const double f_tr = q_tr + et * p_tr - x * cohesion;
  // Relative tolerance on the yield check: round-off of a state returned
  // exactly to the cone must not trigger a second return.
  const double scale = std::max({std::abs(x * cohesion), std::abs(et * p_tr), q_tr, 1e-300});
  if (f_tr <= 1e-12 * scale) {
    out.stress = trial;
    out.mode = YieldMode::Elastic;
    tangent = de;
    return;
  }

  // Return to the smooth cone (perfect plasticity: closed form).
  //   sqrt(J2) = q_tr - G dgamma,  p = p_tr - K eta_bar dgamma,  f = 0
  const double a_denom = g + k * et * eb;
  const double dgamma = f_tr / a_denom;
  Voigt s_tr = trial;  // deviatoric trial stress (tensor components)
  for (int i = 0; i < 3; ++i) s_tr[i] -= p_tr;

  if (q_tr - g * dgamma >= 0.0 && q_tr > 0.0) {
    const double factor = 1.0 - g * dgamma / q_tr;
    const double p = p_tr - k * eb * dgamma;
    out.stress = factor * s_tr;
    for (int i = 0; i < 3; ++i) out.stress[i] += p;
    // Plastic strain increment dgamma * dg/dsigma: dg/dsigma = s/(2 sqrt(J2)) + eta_bar/3 I;
    // engineering shear components are doubled.
    Voigt n_flow = s_tr / (2.0 * q_tr);
    for (int i = 3; i < 6; ++i) n_flow[i] *= 2.0;
    for (int i = 0; i < 3; ++i) n_flow[i] += eb / 3.0;
    out.plastic_strain = old.plastic_strain + dgamma * n_flow;
    out.eq_plastic_strain = old.eq_plastic_strain + x * dgamma;
    out.mode = YieldMode::Cone;

    // Consistent tangent (derived from the closed-form update above):
    //   D = 2G(1-a) I_dev + 2G(a - G/A) n(x)n - sqrt2 G K/A (eta n(x)I + eta_bar I(x)n)
    //       + K(1 - K eta eta_bar/A) I(x)I,
    // with a = G dgamma / q_tr, A = G + K eta eta_bar, n = s_tr/||s_tr|| (tensor, unit).
    const double a = g * dgamma / q_tr;
    const double norm_s = std::sqrt(2.0) * q_tr;
    Voigt n = s_tr / norm_s;  // unit deviatoric tensor (tensor shear components)
    // Acting on engineering strain: n : eps = n_v . gamma with n_v's shear components
    // equal to n's (since eps_xy = gamma_xy/2 appears twice in the double contraction).
    Tangent d = Tangent::Zero();
    // 2G I_dev on engineering strain -> stress: normal block 2G(delta - 1/3), shear G.
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j)
        d(i, j) = 2.0 * g * (1.0 - a) * ((i == j ? 1.0 : 0.0) - 1.0 / 3.0);
      d(i + 3, i + 3) = g * (1.0 - a);
    }
    Voigt one = Voigt::Zero();
    one.head<3>().setOnes();
    // row vector acting on engineering strain for n : eps
    Voigt n_row = n;
    d += 2.0 * g * (a - g / a_denom) * n * n_row.transpose();
    d -= std::sqrt(2.0) * g * k / a_denom *
         (et * n * one.transpose() + eb * one * n_row.transpose());
    d += k * (1.0 - k * et * eb / a_denom) * one * one.transpose();
    tangent = d;
    return;
  }

  // Return to the apex: sqrt(J2) = 0, p = xi c / eta (perfect plasticity). The
  // volumetric plastic strain increment takes the trial pressure to the apex.
  const double p_apex = x * cohesion / et;
  const double dev_p = (p_tr - p_apex) / k;  // plastic volumetric strain increment
  out.stress = Voigt::Zero();
  out.stress.head<3>().setConstant(p_apex);
  // Plastic strain: everything not elastic. eps_p = eps_p,old + (d_strain - De^-1 (sigma -
  // sigma_old)).
  const Voigt elastic_increment = de.ldlt().solve(out.stress - old.stress);
  out.plastic_strain = old.plastic_strain + (d_strain - elastic_increment);
  (void)dev_p;
  // Equivalent plastic strain by the same measure xi * dgamma, with the flow
  // multiplier of the volumetric return dgamma = dev_p / eta_bar (eta_bar > 0),
  // or the norm of the deviatoric plastic increment when eta_bar = 0.
  out.eq_plastic_strain = old.eq_plastic_strain + (eb > 0.0 ? x * dev_p / eb : 0.0);
  out.mode = YieldMode::Apex;
  // Perfect plasticity: the apex stress does not depend on strain.
  tangent = Tangent::Zero();
}

void DruckerPrager::update_points(std::span<const Voigt> strain, std::span<const MaterialPoint> old,
                                  std::span<MaterialPoint> out, std::span<Tangent> tangent) const {
  // The parameter-only constants once per element, not per point.
  const Constants c = constants();
  Tangent scratch;
  for (std::size_t q = 0; q < strain.size(); ++q)
    update(strain[q], old[q], out[q], tangent.empty() ? scratch : tangent[q], c);
}

}  // namespace trackbed::continuum
