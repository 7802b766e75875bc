#pragma once
/// \file
/// FE materials at a Gauss point (DESIGN.md §4): linear isotropic elastic and
/// Drucker–Prager elastic–perfectly-plastic with non-associated flow.
///
/// Conventions: small strain; Voigt order [xx, yy, zz, xy, yz, xz]; strain
/// vectors carry engineering shear strains (gamma = 2 eps); tension positive
/// (a compressive stress is negative). Each material is a small value type
/// with one non-virtual `update` (stress, consistent tangent, state update, in
/// the manner of MFEM's HyperelasticModel); `Material` is a std::variant so that
/// the element loop dispatches once per element (std::visit), never per Gauss
/// point.

#include <Eigen/Core>

#include <cstdint>
#include <variant>

namespace trackbed::continuum {

/// Stress [Pa] or strain [-] in Voigt order [xx, yy, zz, xy, yz, xz].
using Voigt = Eigen::Matrix<double, 6, 1>;
/// Material tangent d(stress)/d(strain) [Pa], 6x6 in Voigt order.
using Tangent = Eigen::Matrix<double, 6, 6>;

/// How the last update at a Gauss point ended.
enum class YieldMode : std::uint8_t {
  Elastic = 0,  ///< trial state admissible
  Cone = 1,     ///< returned to the smooth cone
  Apex = 2,     ///< returned to the apex of the cone
};

/// The state kept at one Gauss point.
/// The stress update is incremental, sigma = sigma_n + D (eps - eps_n) + plastic
/// correction, so an initial (e.g. geostatic) stress with zero strain is a valid
/// state.
struct MaterialPoint {
  Voigt stress = Voigt::Zero();          ///< Cauchy stress [Pa]
  Voigt strain = Voigt::Zero();          ///< total small strain [-] (engineering shear)
  Voigt plastic_strain = Voigt::Zero();  ///< accumulated plastic strain [-] (engineering shear)
  double eq_plastic_strain = 0.0;        ///< equivalent plastic strain [-] (DP: xi * sum dgamma)
  YieldMode mode = YieldMode::Elastic;   ///< how the last update ended
};

/// Isotropic elastic stiffness in Voigt form for Young's modulus E [Pa] and
/// Poisson's ratio nu [-].
Tangent isotropic_elasticity(double youngs_modulus, double poisson_ratio);

/// Linear isotropic elasticity.
struct LinearElastic {
  double youngs_modulus = 0.0;  ///< E [Pa], > 0
  double poisson_ratio = 0.0;   ///< nu [-], in (-1, 0.5)

  /// Throws std::invalid_argument naming the bad parameter.
  void validate() const;
  /// Elastic tangent [Pa].
  [[nodiscard]] Tangent elasticity() const {
    return isotropic_elasticity(youngs_modulus, poisson_ratio);
  }
  /// New state `out` for total strain `strain` from the committed state `old`;
  /// `tangent` receives the consistent tangent.
  void update(const Voigt& strain, const MaterialPoint& old, MaterialPoint& out,
              Tangent& tangent) const;
  /// The tangent is symmetric.
  [[nodiscard]] bool symmetric_tangent() const { return true; }
};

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
  /// Whether the consistent tangent is symmetric (associated flow).
  [[nodiscard]] bool symmetric_tangent() const { return dilation_angle == friction_angle; }
};

/// A material of an element block.
using Material = std::variant<LinearElastic, DruckerPrager>;

/// Validates any material (throws std::invalid_argument).
void validate(const Material& material);
/// Elastic tangent of any material [Pa].
Tangent elasticity(const Material& material);
/// Whether the material's consistent tangent is symmetric.
bool symmetric_tangent(const Material& material);
/// Whether the material is linear (then the FE problem is linear).
inline bool is_linear(const Material& material) {
  return std::holds_alternative<LinearElastic>(material);
}

/// von Mises-like invariant sqrt(J2) [Pa] of a stress.
double sqrt_j2(const Voigt& stress);
/// Mean stress p = tr(sigma)/3 [Pa] (tension positive).
inline double mean_stress(const Voigt& stress) { return (stress[0] + stress[1] + stress[2]) / 3.0; }

}  // namespace trackbed::continuum
