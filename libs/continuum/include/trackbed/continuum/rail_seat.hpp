#pragma once
/// \file
/// A rail seat of the track section (issue 21): the rail pad, a spring–dashpot
/// between the rail and the sleeper, and the sleeper's support, its share of
/// the sleeper as a point mass on a spring–dashpot to fixed ground (a Winkler
/// stand-in for the ballast, to be replaced by the DEM sleeper). Pad and
/// support act in series: statically the rail rests on one spring of stiffness
/// k_eq = k_pad k_support / (k_pad + k_support).

namespace trackbed::continuum {

/// A rail pad: a linear spring and a viscous dashpot in parallel, between the
/// rail's axis and the sleeper, at the sleeper's centre line.
/// Invariant (validate()): stiffness > 0, damping >= 0.
/// Default stiffness: 120 MN/m, a medium-soft studded rubber pad of a ballasted
/// main line (Esveld, Modern Railway Track, 2nd ed., 2001, ch. 13: studded
/// rubber pads of about 100–200 MN/m). Default damping:
/// 50 kN s/m, the order vehicle–track models use for rubber pads (Zhai, Wang &
/// Cai, Fundamentals of vehicle–track coupled dynamics, Vehicle System
/// Dynamics 47(11), 2009, ch. 2 parameters).
struct RailPad {
  double stiffness = 1.2e8;  ///< k_pad [N/m]
  double damping = 5.0e4;    ///< c_pad [N s/m]

  /// Throws std::invalid_argument naming the field, its value and the range.
  void validate() const;
};

/// What a sleeper gives one rail seat: half a sleeper's mass on a
/// spring–dashpot to fixed ground.
/// Invariant (validate()): mass > 0, stiffness > 0, damping >= 0.
/// Defaults: 150 kg, half a B70 monoblock concrete sleeper (about 300 kg);
/// 40 MN/m, so that with the default pad k_eq = 30 MN/m and the support modulus
/// k_eq / s at s = 0.6 m is the 50 MN/m^2 per rail of the slice's load rule
/// (DESIGN.md §6.4, `track_modulus`); no damping (the ballast's dissipation is
/// the DEM's once the sleeper is a DEM body).
struct SleeperSupport {
  double mass = 150.0;       ///< m_s [kg], the sleeper's share under one rail
  double stiffness = 4.0e7;  ///< k_s [N/m], the support under one rail seat
  double damping = 0.0;      ///< c_s [N s/m]

  /// Throws std::invalid_argument naming the field, its value and the range.
  void validate() const;
};

/// The support that puts a rail seat at the equivalent stiffness k_eq [N/m]
/// with `pad`: k_s = k_pad k_eq / (k_pad - k_eq), the inverse of
/// RailSeat::equivalent_stiffness, with the given mass [kg] and damping [N s/m].
/// k_eq is the track's support modulus k_f [N/m^2] per rail times the sleeper
/// spacing s [m] (the slice's `track_modulus`, DESIGN.md §6.4: 50 MN/m^2 x
/// 0.6 m = 30 MN/m, so k_s = 40 MN/m with the default pad, SleeperSupport's
/// default). Throws std::invalid_argument unless 0 < k_eq < k_pad (a seat in
/// series with its pad is softer than the pad) and the support is valid.
[[nodiscard]] SleeperSupport support_for_equivalent_stiffness(const RailPad& pad,
                                                              double equivalent_stiffness,
                                                              double mass = 150.0,
                                                              double damping = 0.0);

/// One rail seat: the pad on the sleeper's support.
struct RailSeat {
  RailPad pad;             ///< between rail and sleeper
  SleeperSupport support;  ///< between sleeper and ground

  /// k_eq = k_pad k_s / (k_pad + k_s) [N/m], the static stiffness under the rail.
  [[nodiscard]] double equivalent_stiffness() const {
    return pad.stiffness * support.stiffness / (pad.stiffness + support.stiffness);
  }
};

}  // namespace trackbed::continuum
