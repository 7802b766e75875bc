#pragma once
/// \file
/// DEM materials and the one property-mixing rule used for every contact pair
/// (DESIGN.md §3.2, eq. (23)), plus the calibration of the viscous damping
/// time A of eq. (1) from a coefficient of restitution and its inverse.
///
/// The rule, coefficient by coefficient (each has its function below; the
/// contact model's parts, contact_model.hpp, take theirs from these):
///   E*, G*   the two materials' compliances in series (not a mean): a rigid
///            material (Material::rigid, E = +infinity) adds no term, so a sphere
///            against it has E* = E/(1 - v^2), G* = G/(2 - v);
///   mu, e    geometric means sqrt(mu_a mu_b), sqrt(e_a e_b): a wall's own values
///            enter, so a wall that does not repeat the sphere's changes the pair
///            (mu_wall = 0 makes every pair with it frictionless);
///   A        the arithmetic mean of the two damping times if both give one, else
///            calibrated from e at the pair's calibration speed;
///   v_ref    (calibration speed) the geometric mean of the speeds the materials
///            give, the one given if only one does, else the engine's
///            ContactModel::reference_impact_speed;
///   R*, m*   in series, a wall counting as infinite radius and mass.

#include <cmath>
#include <limits>

namespace trackbed::granular {

/// Elastic and frictional properties of a DEM material (a sphere's or a wall's).
struct Material {
  double density = 2545.0;  ///< mass density rho [kg/m^3], > 0
  /// Young's modulus E [Pa], > 0; +infinity: rigid (walls only, see rigid()).
  double youngs_modulus = 5e9;
  double poisson_ratio = 0.22;  ///< Poisson's ratio v [-], in (-1, 0.5)
  double friction = 0.5;        ///< Coulomb friction coefficient mu [-], >= 0
  double restitution = 0.5;     ///< normal coefficient of restitution e [-], in (0, 1]
  /// Damping time A of eq. (1) [s]. Negative (default): calibrated per contact from
  /// `restitution` at the pair's calibration speed. Zero or positive: used as is.
  double damping_time = -1.0;
  /// Normal impact speed [m/s] at which `restitution` holds, i.e. at which the
  /// Viscoelastic damping time A is calibrated from it (pair rule: see the file
  /// comment). 0 (default): the engine's ContactModel::reference_impact_speed.
  double reference_impact_speed = 0.0;

  /// A rigid counterface for walls: E = +infinity, so that a sphere's pair with it
  /// has the sphere's own elastic properties against a rigid body (Hertz:
  /// 1/E* = (1 - v^2)/E of the sphere alone), while `friction` and `restitution`
  /// [-] still mix with the sphere's by geometric means. No sphere may use it.
  [[nodiscard]] static Material rigid(double friction, double restitution) {
    Material m;
    m.youngs_modulus = std::numeric_limits<double>::infinity();
    m.friction = friction;
    m.restitution = restitution;
    return m;
  }
  /// True for a rigid material (E = +infinity).
  [[nodiscard]] bool is_rigid() const { return std::isinf(youngs_modulus); }
  /// Shear modulus G = E / (2 (1 + v)) [Pa] (+infinity if rigid).
  [[nodiscard]] double shear_modulus() const {
    return youngs_modulus / (2.0 * (1.0 + poisson_ratio));
  }
  /// Throws std::invalid_argument naming the offending field, its value and the fix
  /// if any value is out of range.
  void validate() const;
};

/// E* = 1 / ((1-v_a^2)/E_a + (1-v_b^2)/E_b) [Pa], eq. (23): compliances in series; a
/// rigid material's term is exactly 0 ((1-v^2)/inf).
[[nodiscard]] inline double effective_modulus(const Material& a, const Material& b) {
  return 1.0 / ((1.0 - a.poisson_ratio * a.poisson_ratio) / a.youngs_modulus +
                (1.0 - b.poisson_ratio * b.poisson_ratio) / b.youngs_modulus);
}
/// G* = 1 / ((2-v_a)/G_a + (2-v_b)/G_b) [Pa], eq. (23) (Mindlin); a rigid material's
/// term is exactly 0.
[[nodiscard]] inline double effective_shear_modulus(const Material& a, const Material& b) {
  return 1.0 / ((2.0 - a.poisson_ratio) / a.shear_modulus() +
                (2.0 - b.poisson_ratio) / b.shear_modulus());
}
/// Pair friction mu = sqrt(mu_a mu_b) [-] (geometric mean).
[[nodiscard]] inline double pair_friction(const Material& a, const Material& b) {
  return std::sqrt(a.friction * b.friction);
}
/// Pair restitution e = sqrt(e_a e_b) [-] (geometric mean).
[[nodiscard]] inline double pair_restitution(const Material& a, const Material& b) {
  return std::sqrt(a.restitution * b.restitution);
}
/// Pair damping time A [s]: the arithmetic mean if both materials give one (>= 0),
/// else -1 (calibrate per contact from the pair's restitution).
[[nodiscard]] inline double pair_damping_time(const Material& a, const Material& b) {
  return (a.damping_time >= 0.0 && b.damping_time >= 0.0) ? 0.5 * (a.damping_time + b.damping_time)
                                                          : -1.0;
}
/// Pair calibration speed v_ref [m/s]: the geometric mean of the materials'
/// reference_impact_speed where both give one (> 0; equal ones are kept exactly),
/// the one given where only one does, else `fallback` (the engine's).
[[nodiscard]] inline double pair_reference_impact_speed(const Material& a, const Material& b,
                                                        double fallback) {
  const double va = a.reference_impact_speed, vb = b.reference_impact_speed;
  if (va > 0.0 && vb > 0.0) return va == vb ? va : std::sqrt(va * vb);
  if (va > 0.0) return va;
  if (vb > 0.0) return vb;
  return fallback;
}

/// Properties of one material pair after mixing (the same rule for sphere-sphere and
/// sphere-wall pairs: a wall is a sphere of infinite radius and mass).
struct PairMaterial {
  double effective_modulus = 0.0;  ///< E* = 1 / ((1-v1^2)/E1 + (1-v2^2)/E2) [Pa]
  double effective_shear = 0.0;    ///< G* = 1 / ((2-v1)/G1 + (2-v2)/G2) [Pa]
  double friction = 0.0;           ///< mu of the pair: geometric mean of the two [-]
  double restitution = 1.0;        ///< e of the pair: geometric mean of the two [-]
  /// Damping time A [s] if both materials give one (>= 0: mean of the two), else -1
  /// (calibrate per contact from `restitution`).
  double damping_time = -1.0;
  /// Calibration speed [m/s] the materials give (pair_reference_impact_speed), or 0
  /// where neither does (the engine's ContactModel::reference_impact_speed then).
  double reference_impact_speed = 0.0;
};

/// Mixes two materials into pair properties by the rule of this file. For identical
/// materials this gives E* = E / (2 (1 - v^2)) and G* = G / (2 (2 - v)) as in DESIGN.md
/// §3.2; against a rigid material E* = E / (1 - v^2), G* = G / (2 - v).
[[nodiscard]] PairMaterial mix(const Material& a, const Material& b);

/// Effective radius R* = Ra Rb / (Ra + Rb) [m]; pass +infinity for a wall.
[[nodiscard]] inline double effective_radius(double ra, double rb) {
  if (rb == std::numeric_limits<double>::infinity()) return ra;
  if (ra == std::numeric_limits<double>::infinity()) return rb;
  return ra * rb / (ra + rb);
}
/// Effective mass m* = ma mb / (ma + mb) [kg]; pass +infinity for a wall or a fixed body.
[[nodiscard]] inline double effective_mass(double ma, double mb) {
  return effective_radius(ma, mb);
}

/// Hertz normal stiffness Kn = (4/3) E* sqrt(R*) [N/m^1.5], eq. (5).
[[nodiscard]] double hertz_normal_stiffness(double effective_modulus, double effective_radius);

/// Coefficient of restitution of the dimensionless Hertz impact with eq. (1)'s damping
///   X'' = -max(0, X^(3/2) + (3/2) c X^(1/2) X'),  X(0) = 0, X'(0) = 1,
/// i.e. e = -X' when X is back to 0 (the normal force is never attractive). Any real
/// impact with eq. (1) reduces to it with c = A v0 / x0, x0 = (m* v0^2 / Kn)^(2/5)
/// (Ramirez et al. 1999), so e depends on the impact speed v0 through c.
[[nodiscard]] double hertz_restitution_from_damping_number(double c);
/// Inverse of hertz_restitution_from_damping_number, e in (0, 1] -> c >= 0.
[[nodiscard]] double hertz_damping_number(double restitution);

/// Damping time A [s] of eq. (1) that gives restitution e for a Hertz impact at
/// normal speed `impact_speed` [m/s] of a pair of effective mass m* [kg] and
/// stiffness Kn [N/m^1.5] (eq. (5)).
[[nodiscard]] double hertz_damping_time(double restitution, double impact_speed,
                                        double effective_mass, double normal_stiffness);
/// Inverse of hertz_damping_time: the restitution that damping time A [s] gives.
[[nodiscard]] double hertz_restitution(double damping_time, double impact_speed,
                                       double effective_mass, double normal_stiffness);

/// Damping ratio zeta of a linear spring-dashpot (Fd = 2 zeta sqrt(kn m*) dxn/dt, force
/// never attractive) that gives restitution e; speed-independent.
[[nodiscard]] double linear_damping_ratio(double restitution);
/// Inverse of linear_damping_ratio: restitution of damping ratio zeta >= 0.
[[nodiscard]] double linear_restitution(double damping_ratio);

/// Damping ratio zeta of Hertz contact with mass-velocity damping
/// Fd = 2 zeta sqrt(k m*) dxn/dt, k = (3/2) Kn xn^(1/2) (the LIGGGHTS form), that gives
/// restitution e; speed-independent.
[[nodiscard]] double hertz_mass_velocity_damping_ratio(double restitution);
/// Inverse of hertz_mass_velocity_damping_ratio.
[[nodiscard]] double hertz_mass_velocity_restitution(double damping_ratio);

/// Critical time step of eq. (7) [s]:
///   t_max = pi R_min / (0.163 v + 0.8766) * sqrt(rho / G).
[[nodiscard]] double rayleigh_time_step(const Material& m, double min_radius);

}  // namespace trackbed::granular
