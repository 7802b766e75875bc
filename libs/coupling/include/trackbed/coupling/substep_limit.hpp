#pragma once
/// \file
/// How many DEM steps one FE step may span (DESIGN.md §5): the Hertz duration
/// of the stiffest sphere–face contact the interface sees and the largest
/// subcycling ratio K that keeps the energy of such an impact within a
/// tolerance, for each FaceMotion.
///
/// Error model. A sphere striking the FE surface is an undamped Hertz impact
/// of duration t_c (eq. below). The staggered step exchanges force and motion
/// once per FE step K dt, and the interface energy error of one step is
/// exactly (F_avg - F_last) . (jump of the faces) (the FE receives the
/// window's average nodal force F_avg, the DEM did work with the last step's
/// F_last; see FaceMotion). Summed over an impact, relative to its kinetic
/// energy, with x = K dt / t_c and y = dt / t_c:
///  - Held, Interpolated (first order: the jump is ~ dt_FE v):
///      err <= c1 x;
///  - Predicted, Extrapolated (second order: the jump is ~ dt_FE^2 a):
///      err <= c0 y + c2 x^2.
/// The constants bound the measured maximum error over and after an impact
/// at 0.5 m/s (tests/coupling/coupled_engines_test.cpp's case and the scan
/// behind it: a 17.5 mm stone sphere, E = 5 GPa, on hex20 blocks of E = 5e7 to
/// 1e9 Pa, density 2000 kg/m^3, faces of 62.5 mm and 125 mm, struck on a
/// corner node — the worst place, the lightest FE response — and inside a
/// face, the default DEM step 0.2 of the Rayleigh step and t_c / 2000, K = 1
/// to 40, x up to 0.15): Held c1 = 1.0, Interpolated c1 = 1.25, Predicted and
/// Extrapolated c0 = 0.7, c2 = 6 (their error grows faster than x^2 beyond
/// x ~ 0.15; the limit keeps x well below that). Lighter FE nodes (finer
/// surface meshes, lighter materials) against heavier stones err more: the
/// constants are not a bound there.
///
/// At the default DEM step a ballast stone on a soft embankment (t_c ~ 140
/// DEM steps) allows K = 2 with held faces at 2 %, 7 with extrapolated ones;
/// K = 40 there loses 4-25 % of the impact energy (held faces; the more, the
/// lighter the struck nodes). With a DEM step of t_c / 2000, K = 40 keeps 2 %.

#include "trackbed/coupling/fe_surface_boundary.hpp"

namespace trackbed::granular {
class Engine;
}  // namespace trackbed::granular

namespace trackbed::coupling {

/// The sphere–face contact that sets the interface's time scale (the
/// stiffest, i.e. shortest, one). Hertz law of the engine: F = kn delta^(3/2),
/// kn = 4/3 E* sqrt(R), 1/E* = (1 - v_s^2)/E_s + (1 - v_f^2)/E_f, the face a
/// body of infinite radius and mass (R* = R, m* = m).
struct InterfaceContact {
  double sphere_radius = 0.0;          ///< R [m] (> 0)
  double sphere_mass = 0.0;            ///< m [kg] (> 0): of the clump the sphere belongs to
  double sphere_youngs_modulus = 5e9;  ///< E_s [Pa] (> 0)
  double sphere_poisson_ratio = 0.22;  ///< v_s [-]
  double face_youngs_modulus = 0.0;    ///< E_f [Pa] (> 0): the FE material at the surface
  double face_poisson_ratio = 0.3;     ///< v_f [-]
  double impact_velocity = 0.5;        ///< v [m/s] (> 0): t_c ~ v^(-1/5)
  /// True once the fields are set (sphere_radius > 0).
  [[nodiscard]] bool known() const { return sphere_radius > 0.0; }
};

/// Hertz duration of the contact's undamped impact on a rigid-backed face at
/// its impact velocity [s]: t_c = 2.9432 (5 m / (4 kn))^(2/5) v^(-1/5).
/// Throws std::invalid_argument for non-positive or non-finite inputs.
[[nodiscard]] double hertz_contact_duration(const InterfaceContact& contact);

/// The error model of the file comment: the predicted largest relative energy
/// error [-] of an impact of duration `contact_duration` [s] with DEM step
/// `dem_time_step` [s] and `substeps` DEM steps per FE step.
[[nodiscard]] double predicted_impact_energy_error(double contact_duration, double dem_time_step,
                                                   int substeps, FaceMotion motion);

/// What substep_limit() found.
struct SubstepLimit {
  double contact_duration = 0.0;   ///< t_c [s]
  double steps_per_contact = 0.0;  ///< t_c / dt [-]
  /// The largest K whose predicted impact energy error is within the
  /// tolerance (>= 1, at most 100000).
  int max_substeps = 1;
  /// Predicted relative impact energy error at max_substeps [-].
  double energy_error = 0.0;
  /// False where even K = 1 exceeds the tolerance: the DEM step itself does
  /// not resolve the contact (max_substeps is then 1).
  bool resolved = true;
};

/// The Hertz contact duration of `contact` and the largest number of DEM
/// steps of `dem_time_step` [s] per FE step that keeps its impact energy
/// within `tolerance` [-] (relative, e.g. 0.02) for `motion`. Throws
/// std::invalid_argument for bad inputs (see hertz_contact_duration; dt and
/// tolerance > 0).
[[nodiscard]] SubstepLimit substep_limit(const InterfaceContact& contact, double dem_time_step,
                                         FaceMotion motion, double tolerance = 0.02);

/// The stiffest contact between the engine's spheres and the boundary: over
/// all spheres (radius, clump mass, material), the one of the shortest Hertz
/// duration against the boundary's material (boundary.material() in the
/// engine's table) at `impact_velocity` [m/s]. Throws std::invalid_argument
/// for an engine without spheres or a boundary material not in its table.
[[nodiscard]] InterfaceContact stiffest_interface_contact(const granular::Engine& engine,
                                                          const FeSurfaceBoundary& boundary,
                                                          double impact_velocity = 0.5);

}  // namespace trackbed::coupling
