#pragma once
/// \file
/// Drucker–Prager elastic–perfectly-plastic material with non-associated flow
/// (DESIGN.md §4), a constitutive law of the FE model (wrapped by Material,
/// material.hpp), and the stress invariants it is written in.

#include "trackbed/continuum/constitutive_law.hpp"
#include "trackbed/continuum/linear_elastic.hpp"
#include "trackbed/continuum/material_point.hpp"

#include <optional>
#include <span>

namespace trackbed::continuum {

/// von Mises-like invariant sqrt(J2) [Pa] of a stress.
double sqrt_j2(const Voigt& stress);
/// Mean stress p = tr(sigma)/3 [Pa] (tension positive).
inline double mean_stress(const Voigt& stress) { return (stress[0] + stress[1] + stress[2]) / 3.0; }

/// Which Drucker–Prager cone matches the Mohr–Coulomb surface of (c, phi)
/// (de Souza Neto, Peric & Owen, Computational Methods for Plasticity, §6.4.2).
enum class MohrCoulombMatch {
  /// Outer edges: coincides with Mohr–Coulomb in triaxial compression.
  /// eta = 6 sin(phi) / (sqrt(3) (3 - sin(phi))), xi = 6 cos(phi) / (sqrt(3) (3 - sin(phi))).
  Compression,
  /// Inner edges: coincides in triaxial extension (3 + sin(phi) in the denominators).
  Extension,
  /// Plane-strain match: the same plane-strain limit loads as Mohr–Coulomb
  /// (for associated flow). eta = 3 tan(phi) / sqrt(9 + 12 tan^2 phi),
  /// xi = 3 / sqrt(9 + 12 tan^2 phi). The default, because the reference model is
  /// a slice with roller y-faces (plane strain, DESIGN.md §6).
  PlaneStrain,
};

/// Drucker–Prager elastic–perfectly-plastic material:
/// yield  f = sqrt(J2) + eta p - xi c,   flow potential g = sqrt(J2) + eta_bar p,
/// with p = tr(sigma)/3 (tension positive) and eta_bar from the dilation angle
/// psi by the same matching formula as eta from phi. Return mapping to the smooth
/// cone (closed form for perfect plasticity) or to the apex, with the consistent
/// (algorithmic) tangent; non-symmetric when psi != phi.
struct DruckerPrager {
  double youngs_modulus = 0.0;                             ///< E [Pa], > 0
  double poisson_ratio = 0.0;                              ///< nu [-], in (-1, 0.5)
  double cohesion = 0.0;                                   ///< c [Pa], >= 0
  double friction_angle = 0.0;                             ///< phi [rad], in [0, pi/2)
  double dilation_angle = 0.0;                             ///< psi [rad], in [0, phi]
  MohrCoulombMatch match = MohrCoulombMatch::PlaneStrain;  ///< cone choice (see enum)

  /// Throws std::invalid_argument naming the bad parameter.
  void validate() const;
  /// Elastic tangent [Pa].
  [[nodiscard]] Tangent elasticity() const {
    return isotropic_elasticity(youngs_modulus, poisson_ratio);
  }
  /// Friction coefficient eta [-] of the yield cone.
  [[nodiscard]] double eta() const;
  /// Cohesion coefficient xi [-] of the yield cone.
  [[nodiscard]] double xi() const;
  /// Dilatancy coefficient eta_bar [-] of the flow potential.
  [[nodiscard]] double eta_bar() const;
  /// Yield function f [Pa] of a stress (f <= 0 admissible).
  [[nodiscard]] double yield_function(const Voigt& stress) const;
  /// Return mapping: new state `out` for total strain `strain` from the committed
  /// state `old`; `tangent` receives the consistent tangent.
  void update(const Voigt& strain, const MaterialPoint& old, MaterialPoint& out,
              Tangent& tangent) const;
  /// What update() derives from the parameters alone (the cone coefficients
  /// take three tangents or sines per call): computed once, e.g. per element.
  struct Constants {
    Tangent elastic;       ///< elastic tangent D_e [Pa]
    double shear = 0.0;    ///< shear modulus G [Pa]
    double bulk = 0.0;     ///< bulk modulus K [Pa]
    double eta = 0.0;      ///< eta() [-]
    double xi = 0.0;       ///< xi() [-]
    double eta_bar = 0.0;  ///< eta_bar() [-]
  };
  /// The constants of this law.
  [[nodiscard]] Constants constants() const;
  /// update() with the constants given (bit for bit the same result when
  /// `c` = constants()).
  void update(const Voigt& strain, const MaterialPoint& old, MaterialPoint& out, Tangent& tangent,
              const Constants& c) const;
  /// update() of the points of one element (ConstitutiveLaw::update_points):
  /// constants() once, then the return mapping per point.
  void update_points(std::span<const Voigt> strain, std::span<const MaterialPoint> old,
                     std::span<MaterialPoint> out, std::span<Tangent> tangent) const;
  /// Whether the consistent tangent is symmetric (associated flow).
  [[nodiscard]] bool symmetric_tangent() const { return dilation_angle == friction_angle; }
  /// The law is not linear.
  [[nodiscard]] bool is_linear() const { return false; }
  /// Lame constants of E and nu: a point left in YieldMode::Elastic has the
  /// elastic tangent.
  [[nodiscard]] std::optional<LameConstants> lame_constants() const {
    return LameConstants::of(youngs_modulus, poisson_ratio);
  }
};

}  // namespace trackbed::continuum
