#pragma once
/// \file
/// Contact-force kernels (DESIGN.md §3.2, eqs. (1)-(6)): small header-only
/// functions of plain data, no virtual call, no allocation, so that a GPU
/// backend can share them. A contact model is composed, at run time, of a
/// normal part (Hertz or Hooke), a damping part and a tangential part (the
/// LAMMPS 2023 granular design of sub-models); the engine turns the run-time
/// choice into one template instantiation of its force loop (see
/// dispatch_contact_model).
///
/// Each part owns its coefficients (NormalCoefficients, DampingCoefficients,
/// TangentialCoefficients: the members of a pair's PairConstants), the rule that
/// mixes them from the pair's two materials (their `mix`, built on material.hpp's
/// one rule per coefficient) and its fields of the contact's history
/// (ContactHistory). The parts are stateless types: their functions are static and
/// resolved at compile time, so the force loop has no virtual call.
///
/// The mixing rule, as the code does it (DESIGN.md eq. (23)); only friction and
/// restitution are geometric means:
///   normal      E* = 1/((1-v_a^2)/E_a + (1-v_b^2)/E_b) (in series; a rigid wall,
///               Material::rigid, adds no term), R* = R_a R_b/(R_a + R_b) per contact
///               (a wall: R* = R); Hooke: kn of the model, the same for every pair;
///   damping     e = sqrt(e_a e_b) -> c(e) (or zeta) for the model's law, calibrated
///               at v_ref (the materials' reference_impact_speed, else the model's);
///               A = (A_a + A_b)/2 where both materials give one;
///               m* = m_a m_b/(m_a + m_b) per contact, m the clump's mass (a wall: m);
///   tangential  G* = 1/((2-v_a)/G_a + (2-v_b)/G_b) (in series), mu = sqrt(mu_a mu_b);
///               Hooke: ks of the model.

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <utility>

#include "trackbed/granular/material.hpp"

namespace trackbed::granular {

/// Elastic normal law.
enum class NormalModel : std::uint8_t {
  Hertz,  ///< Fn = Kn xn^(3/2), Kn = (4/3) E* sqrt(R*), eqs. (1), (5)
  Hooke,  ///< Fn = kn xn, kn given (linear spring)
};
/// Normal damping law, written with the contact's normal tangent stiffness k = dFn/dxn.
enum class DampingModel : std::uint8_t {
  None,          ///< no normal damping
  Viscoelastic,  ///< Fd = A k dxn/dt: for Hertz exactly eq. (1)'s (3/2) A Kn xn^(1/2) dxn/dt
  MassVelocity,  ///< Fd = 2 zeta sqrt(k m*) dxn/dt (linear spring-dashpot; zeta from e)
};
/// Tangential law.
enum class TangentialModel : std::uint8_t {
  None,            ///< frictionless
  CoulombHistory,  ///< incremental spring (Mindlin Ks xn^(1/2) for Hertz, ks for Hooke), eq. (2),
                   ///< capped at mu Fn, eq. (3)
};

/// Run-time choice of the contact model and its model-specific constants.
struct ContactModel {
  NormalModel normal = NormalModel::Hertz;                       ///< elastic normal part
  DampingModel damping = DampingModel::Viscoelastic;             ///< normal damping part
  TangentialModel tangential = TangentialModel::CoulombHistory;  ///< tangential part
  double normal_stiffness = 3e7;        ///< Hooke kn [N/m] (DESIGN.md Table 1 value)
  double tangential_stiffness = 2.6e6;  ///< Hooke ks [N/m]
  /// Default impact speed [m/s], > 0, at which the Viscoelastic damping time A is
  /// calibrated from the pair's restitution (when the materials give no damping_time):
  /// used for a pair whose materials give no Material::reference_impact_speed.
  double reference_impact_speed = 1.0;
};

/// The normal part's coefficients of one material pair.
struct NormalCoefficients {
  double effective_modulus = 0.0;  ///< E* [Pa] (Hertz), eq. (23)
  double hooke_kn = 0.0;           ///< Hooke kn [N/m]; 0 for Hertz
  /// E* of the two materials (in series); Hooke: the model's kn.
  [[nodiscard]] static NormalCoefficients mix(const Material& a, const Material& b,
                                              const ContactModel& model) {
    NormalCoefficients c;
    c.effective_modulus = granular::effective_modulus(a, b);
    if (model.normal == NormalModel::Hooke) c.hooke_kn = model.normal_stiffness;
    return c;
  }
};

/// The damping part's coefficients of one material pair.
struct DampingCoefficients {
  double damping_time = -1.0;           ///< fixed A [s], or < 0: calibrate per contact
  double hertz_damping_number = 0.0;    ///< c(e) of the dimensionless Hertz impact, eq. (24)
  double damping_ratio = 0.0;           ///< zeta (MassVelocity, or Viscoelastic on Hooke) [-]
  double reference_impact_speed = 1.0;  ///< calibration speed v_ref [m/s]
  /// The number the model's damping law needs for restitution e in (0, 1]: c(e) of
  /// eq. (24) (Hertz, Viscoelastic), zeta of the linear spring-dashpot (Hooke), zeta of
  /// the LIGGGHTS mass-velocity form (Hertz, MassVelocity); 0 without damping. Costly
  /// (an inverted impact integral): the engine computes it once per distinct e.
  [[nodiscard]] static double calibration(const ContactModel& model, double restitution) {
    if (model.damping == DampingModel::None) return 0.0;
    if (model.normal == NormalModel::Hooke)
      return linear_damping_ratio(restitution);  // Viscoelastic uses A = 2 zeta sqrt(m*/kn)
    if (model.damping == DampingModel::Viscoelastic)
      return granular::hertz_damping_number(restitution);
    return hertz_mass_velocity_damping_ratio(restitution);
  }
  /// The pair's coefficients, given `calibrated` = calibration(model, pair_restitution(a, b)):
  /// A the mean of the materials' (if both give one), v_ref by pair_reference_impact_speed.
  [[nodiscard]] static DampingCoefficients mix(const Material& a, const Material& b,
                                               const ContactModel& model, double calibrated) {
    DampingCoefficients c;
    c.damping_time = pair_damping_time(a, b);
    c.reference_impact_speed = pair_reference_impact_speed(a, b, model.reference_impact_speed);
    if (model.normal == NormalModel::Hertz && model.damping == DampingModel::Viscoelastic)
      c.hertz_damping_number = calibrated;
    else
      c.damping_ratio = calibrated;
    return c;
  }
};

/// The tangential part's coefficients of one material pair.
struct TangentialCoefficients {
  double effective_shear = 0.0;  ///< G* [Pa] (Mindlin, with Hertz), eq. (23)
  double friction = 0.0;         ///< mu [-], eq. (3)
  double hooke_ks = 0.0;         ///< Hooke ks [N/m]; 0 for Hertz
  /// G* of the two materials (in series), mu = sqrt(mu_a mu_b); Hooke: the model's ks.
  [[nodiscard]] static TangentialCoefficients mix(const Material& a, const Material& b,
                                                  const ContactModel& model) {
    TangentialCoefficients c;
    c.effective_shear = effective_shear_modulus(a, b);
    c.friction = pair_friction(a, b);
    if (model.normal == NormalModel::Hooke) c.hooke_ks = model.tangential_stiffness;
    return c;
  }
};

/// Per-pair constants the kernels read: each part's coefficients. (A rolling
/// resistance part adds its RollingCoefficients member here; see NoRolling.)
struct PairConstants {
  NormalCoefficients normal;          ///< the normal part's
  DampingCoefficients damping;        ///< the damping part's
  TangentialCoefficients tangential;  ///< the tangential part's
};

/// The pair constants of materials `a`, `b` under `model`, given
/// `calibrated` = DampingCoefficients::calibration(model, pair_restitution(a, b)).
[[nodiscard]] inline PairConstants pair_constants(const Material& a, const Material& b,
                                                  const ContactModel& model, double calibrated) {
  return {NormalCoefficients::mix(a, b, model), DampingCoefficients::mix(a, b, model, calibrated),
          TangentialCoefficients::mix(a, b, model)};
}
/// The pair constants of materials `a`, `b` under `model`, calibrating the damping here.
[[nodiscard]] inline PairConstants pair_constants(const Material& a, const Material& b,
                                                  const ContactModel& model) {
  return pair_constants(a, b, model,
                        DampingCoefficients::calibration(model, pair_restitution(a, b)));
}

/// History and per-contact constants of one contact, kept while it lasts. Each field
/// belongs to one part (noted); the layout is flat and fixed because Engine::save
/// writes it as raw bytes (a new part's history means a new state format).
struct ContactHistory {
  /// Tangential part: spring elongation xs [m].
  Eigen::Vector3d shear = Eigen::Vector3d::Zero();
  /// Damping part: per-contact damping time A [s] (Viscoelastic), computed at first
  /// touch; < 0 = unset.
  double damping_time = -1.0;
  /// Tangential part: stiffness of the previous step [N/m] (energy bookkeeping).
  double tangential_stiffness = 0.0;
  /// Damping part: normal damping force of the previous step [N] (energy bookkeeping).
  double damping_force = 0.0;
};
static_assert(sizeof(ContactHistory) == 6 * sizeof(double),
              "ContactHistory is saved as raw bytes: a changed layout needs a new state format");

/// Geometry and kinematics of one contact, as the kernel needs them.
struct ContactGeometry {
  Eigen::Vector3d normal;        ///< unit normal from body j to body i [-]
  double overlap;                ///< xn > 0 [m]
  Eigen::Vector3d velocity;      ///< relative velocity v_i - v_j at the contact point [m/s]
  double effective_radius;       ///< R* [m]
  double sqrt_effective_radius;  ///< sqrt(R*) [m^0.5], precomputed per pair (eqs. (5)-(6))
  double effective_mass;         ///< m* [kg]
};

/// What the kernel returns: the force on body i (body j gets the opposite), and
/// the energies the engine books.
struct ContactForce {
  Eigen::Vector3d force = Eigen::Vector3d::Zero();  ///< total force on i [N]
  double normal_force = 0.0;                        ///< signed normal force, > 0 repulsive [N]
  double elastic_energy = 0.0;  ///< stored normal + tangential energy after the step [J]
  double dissipated = 0.0;      ///< energy dissipated in this step [J] (damping, slip)
};

/// Hertz normal part, eqs. (1), (5): reads NormalCoefficients::effective_modulus.
struct HertzNormal {
  static constexpr bool kLinear = false;  ///< force not linear in xn
  /// Kn = (4/3) E* sqrt(R*) [N/m^1.5], given sqrt(R*).
  static double stiffness(const NormalCoefficients& p, double sqrt_r_eff) {
    return (4.0 / 3.0) * p.effective_modulus * sqrt_r_eff;
  }
  /// Elastic force Kn xn^(3/2) [N]; sets `k_tangent` = dF/dxn = (3/2) Kn xn^(1/2).
  static double force(double kn, double xn, double sqrt_xn, double& k_tangent) {
    k_tangent = 1.5 * kn * sqrt_xn;
    return kn * xn * sqrt_xn;
  }
  /// Stored energy (2/5) Kn xn^(5/2) [J].
  static double energy(double kn, double xn, double sqrt_xn) {
    return 0.4 * kn * xn * xn * sqrt_xn;
  }
};

/// Hooke (linear spring) normal part: reads NormalCoefficients::hooke_kn.
struct HookeNormal {
  static constexpr bool kLinear = true;  ///< force linear in xn
  /// kn [N/m].
  static double stiffness(const NormalCoefficients& p, double /*r_eff*/) { return p.hooke_kn; }
  /// Elastic force kn xn [N]; k_tangent = kn.
  static double force(double kn, double xn, double /*sqrt_xn*/, double& k_tangent) {
    k_tangent = kn;
    return kn * xn;
  }
  /// Stored energy kn xn^2 / 2 [J].
  static double energy(double kn, double xn, double /*sqrt_xn*/) { return 0.5 * kn * xn * xn; }
};

/// No normal damping.
struct NoDamping {
  static constexpr bool kStateless = true;  ///< coefficient independent of the history
  /// Damping coefficient [N s/m].
  template <class Normal>
  static double coefficient(const DampingCoefficients&, ContactHistory&, double, double, double) {
    return 0.0;
  }
};

/// Viscoelastic damping Fd = A k dxn/dt (eq. (1) for Hertz); history: A, calibrated
/// at first touch (ContactHistory::damping_time).
struct ViscoelasticDamping {
  static constexpr bool kStateless = false;  ///< A is calibrated into the history at first touch
  /// Damping coefficient A k [N s/m]; calibrates A at first touch when the pair has none.
  template <class Normal>
  static double coefficient(const DampingCoefficients& p, ContactHistory& h, double kn,
                            double k_tangent, double m_eff) {
    if (h.damping_time < 0.0) h.damping_time = calibrate<Normal>(p, kn, m_eff);
    return h.damping_time * k_tangent;
  }
  /// A [s] for this pair: fixed, or from c(e) with x0 = (m* v_ref^2 / Kn)^(2/5) (Hertz,
  /// eq. (24)) or A = 2 zeta sqrt(m*/kn) (a linear Normal part).
  template <class Normal>
  static double calibrate(const DampingCoefficients& p, double kn, double m_eff) {
    if (p.damping_time >= 0.0) return p.damping_time;
    if constexpr (Normal::kLinear) {
      return 2.0 * p.damping_ratio * std::sqrt(m_eff / kn);
    } else {
      const double v = p.reference_impact_speed;
      const double x0 = std::pow(m_eff * v * v / kn, 0.4);
      return p.hertz_damping_number * x0 / v;
    }
  }
};

/// Mass-velocity damping Fd = 2 zeta sqrt(k m*) dxn/dt.
struct MassVelocityDamping {
  static constexpr bool kStateless = true;  ///< coefficient independent of the history
  /// Damping coefficient [N s/m].
  template <class Normal>
  static double coefficient(const DampingCoefficients& p, ContactHistory&, double, double k_tangent,
                            double m_eff) {
    return 2.0 * p.damping_ratio * std::sqrt(k_tangent * m_eff);
  }
};

/// Frictionless tangential part.
struct NoTangential {
  static constexpr bool kActive = false;  ///< no tangential force computed
};
/// Incremental Coulomb tangential spring with history, eqs. (2)-(3): reads
/// TangentialCoefficients; history: the spring xs and last step's stiffness.
struct CoulombHistoryTangential {
  static constexpr bool kActive = true;  ///< tangential force computed
  /// Spring stiffness [N/m]: Mindlin 8 G* sqrt(R* xn), eqs. (2), (6), on a Hertz normal
  /// part (its contact radius sqrt(R* xn)); ks on a linear one.
  template <class Normal>
  static double stiffness(const TangentialCoefficients& p, double sqrt_r_eff, double sqrt_xn) {
    if constexpr (Normal::kLinear)
      return p.hooke_ks;
    else
      return 8.0 * p.effective_shear * sqrt_r_eff * sqrt_xn;
  }
};

/// The seam for a rolling-resistance part (none yet: every model runs with this
/// one). A rolling part, like LAMMPS's rolling sub-models, would own a
/// RollingCoefficients member of PairConstants (a rolling friction mu_r mixed from
/// the materials by its `mix`), a rolling spring in the history (a new state format,
/// see ContactHistory) and return a torque beside the force; dispatch_contact_model
/// gains a RollingModel switch and the force loops one more template parameter.
struct NoRolling {
  static constexpr bool kActive = false;  ///< no rolling torque computed
};

/// The normal part of one contact that does not depend on its history: what a
/// force loop may compute for a whole batch of contacts at once (packed square
/// roots), before the per-contact remainder of contact_force.
struct NormalPart {
  double sqrt_overlap;  ///< xn^(1/2) [m^0.5]
  double stiffness;     ///< Kn (Hertz) [N/m^1.5] or kn (Hooke) [N/m]
  double elastic;       ///< elastic normal force [N]
  double tangent;       ///< k = dFn/dxn [N/m]
  double damping;       ///< damping coefficient [N s/m] (only if the damping is stateless)
};

/// The history-free normal part for overlap xn: xn^(1/2), stiffness, elastic force,
/// tangent stiffness and, where `Damping::kStateless`, the damping coefficient.
/// Always inlined, branch-free: a loop of it over a batch vectorises.
template <class Normal, class Damping>
[[gnu::always_inline]] inline NormalPart normal_part(const PairConstants& p, double xn,
                                                     double sqrt_effective_radius,
                                                     double effective_mass) {
  NormalPart out;
  out.sqrt_overlap = std::sqrt(xn);
  out.stiffness = Normal::stiffness(p.normal, sqrt_effective_radius);
  out.elastic = Normal::force(out.stiffness, xn, out.sqrt_overlap, out.tangent);
  if constexpr (Damping::kStateless) {
    ContactHistory unused;
    out.damping = Damping::template coefficient<Normal>(p.damping, unused, out.stiffness,
                                                        out.tangent, effective_mass);
  } else {
    out.damping = 0.0;
  }
  return out;
}

/// A 3-vector of plain doubles (the plain-data form of the kernel).
struct PlainVector {
  double x, y, z;  ///< components
};
/// The plain-data form of ContactHistory (same meaning and units).
struct PlainHistory {
  PlainVector shear;            ///< tangential spring elongation xs [m]
  double damping_time;          ///< per-contact A [s], < 0 = unset (Viscoelastic)
  double tangential_stiffness;  ///< kt of the previous step [N/m]
  double damping_force;         ///< normal damping force of the previous step [N]
};
/// The plain-data form of ContactForce (same meaning and units).
struct PlainForce {
  PlainVector force;      ///< total force on i [N]
  double normal_force;    ///< signed normal force [N]
  double elastic_energy;  ///< stored energy after the step [J]
  double dissipated;      ///< energy dissipated in this step [J]
};

/// The contact law in plain doubles, without branches (selects only), for the
/// normal `n` (unit, from j to i), overlap `xn` with its history-free normal part
/// `np`, relative contact-point velocity `vel` (v_i - v_j), sqrt(R*) and m*: a
/// force loop over structure-of-arrays batches of contacts vectorises over it.
/// The Eigen form contact_force() below is this function; see there for the steps.
template <class Normal, class Damping, class Tangential>
[[gnu::always_inline]] inline PlainForce contact_force_plain(const PairConstants& p, PlainVector n,
                                                             double xn, PlainVector vel,
                                                             double sqrt_r_eff, double m_eff,
                                                             const NormalPart& np, PlainHistory& h,
                                                             double dt) {
  PlainForce out;
  const double sqrt_xn = np.sqrt_overlap;
  const double kn = np.stiffness;
  const double f_elastic = np.elastic;
  const double vn = vel.x * n.x + vel.y * n.y + vel.z * n.z;  // < 0 while approaching
  const double rate = -vn;                                    // dxn/dt
  double c;
  if constexpr (Damping::kStateless) {
    c = np.damping;
  } else {
    ContactHistory tmp;
    tmp.damping_time = h.damping_time;
    c = Damping::template coefficient<Normal>(p.damping, tmp, kn, np.tangent, m_eff);
    h.damping_time = tmp.damping_time;
  }
  // No attraction: the total normal force is clipped at zero (the spheres then
  // separate freely); the calibrations in material.hpp assume the same.
  const double fn = std::max(0.0, f_elastic + c * rate);
  const double f_damp = fn - f_elastic;
  out.normal_force = fn;
  out.force = {fn * n.x, fn * n.y, fn * n.z};
  out.elastic_energy = Normal::energy(kn, xn, sqrt_xn);
  // Work of the damping force as velocity Verlet applies it: a force acts over the
  // half steps on both sides of its evaluation, so each step books half of the last
  // force and half of this one against this step's overlap rate.
  out.dissipated = 0.5 * (h.damping_force + f_damp) * rate * dt;
  h.damping_force = f_damp;
  if constexpr (Tangential::kActive) {
    // Rotate the spring into the current tangent plane, keeping its length (a zero
    // spring stays zero; one along n is only projected).
    PlainVector s = h.shear;
    const double s2 = s.x * s.x + s.y * s.y + s.z * s.z;
    const double sn = s.x * n.x + s.y * n.y + s.z * n.z;
    s = {s.x - sn * n.x, s.y - sn * n.y, s.z - sn * n.z};
    const double t2 = s.x * s.x + s.y * s.y + s.z * s.z;
    const double keep = std::sqrt(t2 > 0.0 ? s2 / t2 : 1.0);
    s = {s.x * keep, s.y * keep, s.z * keep};
    const PlainVector ds = {(vel.x - vn * n.x) * dt, (vel.y - vn * n.y) * dt,
                            (vel.z - vn * n.z) * dt};
    const double kt_old = h.tangential_stiffness;
    // Last step's force, in today's tangent plane.
    const PlainVector f_old = {-kt_old * s.x, -kt_old * s.y, -kt_old * s.z};
    s = {s.x + ds.x, s.y + ds.y, s.z + ds.z};
    const double kt = Tangential::template stiffness<Normal>(p.tangential, sqrt_r_eff, sqrt_xn);
    PlainVector ft = {-kt * s.x, -kt * s.y, -kt * s.z};
    const double ft2 = ft.x * ft.x + ft.y * ft.y + ft.z * ft.z;
    const double cap = p.tangential.friction * fn;
    // Gross slip: rescale the spring so that |Fs| = mu Fn, eq. (3) (ft2 > cap^2 >= 0).
    const double scale = ft2 > cap * cap ? cap / std::sqrt(ft2 > 0.0 ? ft2 : 1.0) : 1.0;
    s = {s.x * scale, s.y * scale, s.z * scale};
    ft = {ft.x * scale, ft.y * scale, ft.z * scale};
    // Energy: the work the bodies did on the spring over the step (trapezoidal in the
    // force, like the velocity-Verlet kicks) minus the change of its stored energy is
    // what slip (and the incremental stiffness change) dissipated.
    const double work_in =
        -0.5 * ((f_old.x + ft.x) * ds.x + (f_old.y + ft.y) * ds.y + (f_old.z + ft.z) * ds.z);
    const double u_old = 0.5 * kt_old * s2;
    const double u_new = 0.5 * kt * (s.x * s.x + s.y * s.y + s.z * s.z);
    out.dissipated += work_in - (u_new - u_old);
    h.shear = s;
    h.tangential_stiffness = kt;
    out.force = {out.force.x + ft.x, out.force.y + ft.y, out.force.z + ft.z};
    out.elastic_energy += u_new;
  }
  return out;
}

/// contact_force given the contact's history-free normal part `np` (from
/// normal_part<Normal, Damping> for g.overlap): the same result.
template <class Normal, class Damping, class Tangential>
[[gnu::always_inline]] inline ContactForce contact_force(const PairConstants& p,
                                                         const ContactGeometry& g,
                                                         ContactHistory& h, double dt,
                                                         const NormalPart& np) {
  PlainHistory ph{{h.shear.x(), h.shear.y(), h.shear.z()},
                  h.damping_time,
                  h.tangential_stiffness,
                  h.damping_force};
  const PlainForce pf = contact_force_plain<Normal, Damping, Tangential>(
      p, {g.normal.x(), g.normal.y(), g.normal.z()}, g.overlap,
      {g.velocity.x(), g.velocity.y(), g.velocity.z()}, g.sqrt_effective_radius, g.effective_mass,
      np, ph, dt);
  h.shear = Eigen::Vector3d(ph.shear.x, ph.shear.y, ph.shear.z);
  h.damping_time = ph.damping_time;
  h.tangential_stiffness = ph.tangential_stiffness;
  h.damping_force = ph.damping_force;
  ContactForce out;
  out.force = Eigen::Vector3d(pf.force.x, pf.force.y, pf.force.z);
  out.normal_force = pf.normal_force;
  out.elastic_energy = pf.elastic_energy;
  out.dissipated = pf.dissipated;
  return out;
}

/// The contact kernel: force on body i for one contact of overlap xn > 0 over a
/// step dt, updating the tangential history. Composed of Normal, Damping and
/// Tangential parts. The tangential spring is first rotated into the current
/// tangent plane (magnitude kept), then incremented by v_t dt, then capped at
/// mu |Fn| by rescaling (the energy released is booked as dissipated).
/// Always inlined: the force loops then keep the geometry in registers.
template <class Normal, class Damping, class Tangential>
[[gnu::always_inline]] inline ContactForce contact_force(const PairConstants& p,
                                                         const ContactGeometry& g,
                                                         ContactHistory& h, double dt) {
  return contact_force<Normal, Damping, Tangential>(
      p, g, h, dt,
      normal_part<Normal, Damping>(p, g.overlap, g.sqrt_effective_radius, g.effective_mass));
}

/// Calls f(Normal{}, Damping{}, Tangential{}) with the parts that `model` selects,
/// so that a force loop is instantiated once per combination (the one run-time
/// dispatch; rolling resistance would be a fourth level, see NoRolling).
template <class F>
decltype(auto) dispatch_contact_model(const ContactModel& model, F&& f) {
  auto with_tangential = [&](auto normal, auto damping) -> decltype(auto) {
    switch (model.tangential) {
      case TangentialModel::None:
        return f(normal, damping, NoTangential{});
      case TangentialModel::CoulombHistory:
        return f(normal, damping, CoulombHistoryTangential{});
    }
    throw std::invalid_argument("ContactModel: unknown tangential model");
  };
  auto with_damping = [&](auto normal) -> decltype(auto) {
    switch (model.damping) {
      case DampingModel::None:
        return with_tangential(normal, NoDamping{});
      case DampingModel::Viscoelastic:
        return with_tangential(normal, ViscoelasticDamping{});
      case DampingModel::MassVelocity:
        return with_tangential(normal, MassVelocityDamping{});
    }
    throw std::invalid_argument("ContactModel: unknown damping model");
  };
  switch (model.normal) {
    case NormalModel::Hertz:
      return with_damping(HertzNormal{});
    case NormalModel::Hooke:
      return with_damping(HookeNormal{});
  }
  throw std::invalid_argument("ContactModel: unknown normal model");
}

}  // namespace trackbed::granular
