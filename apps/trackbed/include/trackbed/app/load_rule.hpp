#pragma once
/// \file
/// The load a slice carries and whether the embankment can carry it
/// (docs/DESIGN.md, "The load rule"). The reference study's 75 kN is the
/// dynamic wheel load P of its 15 t axle; the 0.23 m slice with roller
/// y-faces stands for one rail seat of a sleeper over its tributary width, so
/// the peak force on the slice is
///   F_slice = n_rs · DF · P · (w / s),
/// DF the rail seat's share of a wheel load (by default from the beam on
/// elastic foundation, DF = β s / 2, β = (k / 4EI)^(1/4)), s the sleeper
/// spacing, w the slice width, n_rs the rail seats the slice carries.

#include <string>

namespace trackbed::app {

/// The chain wheel load -> rail-seat load -> slice load.
struct SliceLoad {
  double wheel_load = 0.0;           ///< P [N]
  double distribution_factor = 0.0;  ///< DF as used [-]
  bool factor_from_beam = true;      ///< DF = beta s / 2 (else given)
  double beta = 0.0;                 ///< beam wavenumber (k / 4EI)^(1/4) [1/m]
  double sleeper_spacing = 0.0;      ///< s [m]
  int rail_seats = 1;                ///< n_rs [-]
  double slice_width = 0.0;          ///< w [m]
  double rail_seat_load = 0.0;       ///< DF P [N]
  double rule_force = 0.0;           ///< n_rs DF P w / s [N]
  double slice_force = 0.0;          ///< the peak applied to the slice [N] (rule or override)
  bool overridden = false;           ///< slice_force given explicitly (load.train.peak_force)
  /// One line per link of the chain, for `trackbed check`.
  [[nodiscard]] std::string describe() const;
};

/// Evaluates the rule. `distribution_factor` 0 selects DF = beta s / 2;
/// `override_force` > 0 replaces the rule's force. Throws std::invalid_argument
/// for non-positive P, s, w or beta, or a DF above 1.
[[nodiscard]] SliceLoad slice_load(double wheel_load, double distribution_factor, double beta,
                                   double sleeper_spacing, int rail_seats, double slice_width,
                                   double override_force = 0.0);

/// Limit pressure [Pa] of a thin cohesive layer of thickness H [m] loaded over
/// its whole width B [m] and squeezed out between rough plates (Prandtl):
/// q = 2 c (1 + B / (4 H)), c the cohesion [Pa]. Friction is left out: for the
/// reference embankment (c = 10 kPa, phi = 15 deg, B = 2.0 m, H = 0.3 m) it
/// gives 53.3 kPa against the Drucker–Prager FE limit load of 53-55 kPa
/// (examples/embankment_capacity; tests/integration LoadRule test): the
/// free slopes offset what friction adds.
[[nodiscard]] double squeezed_layer_limit_pressure(double cohesion, double width, double thickness);

/// The bearing check of `trackbed check` and of the start of a run.
struct BearingCheck {
  double traffic_pressure = 0.0;  ///< peak slice load / embankment top area [Pa]
  double dead_pressure = 0.0;     ///< (ballast + sleeper weight) / embankment top area [Pa]
  double limit_pressure = 0.0;    ///< squeezed_layer_limit_pressure [Pa]
  /// (traffic + dead) / limit [-]: above 1 the embankment cannot carry the load.
  [[nodiscard]] double ratio() const {
    return limit_pressure > 0.0 ? (traffic_pressure + dead_pressure) / limit_pressure : 0.0;
  }
  /// Two lines for `trackbed check` (and a warning text when ratio() > 1).
  [[nodiscard]] std::string describe() const;
};

struct Scenario;

/// The bearing check of a track scenario: its peak load (the slice load, or
/// the largest value of another history over a cycle) and the dead load of
/// ballast and sleeper over the embankment top (geometry.embankment_top_width
/// x slice_width), against the squeezed-layer limit of the embankment's
/// cohesion. `ballast_mass` [kg] > 0 is the packed bed's; 0 estimates it from
/// the layer's volume at porosity 0.4. An elastic embankment has no limit
/// (limit_pressure 0, ratio 0).
[[nodiscard]] BearingCheck track_bearing_check(const Scenario& scenario, double ballast_mass = 0.0);

}  // namespace trackbed::app
