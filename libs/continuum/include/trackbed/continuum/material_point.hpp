#pragma once
/// \file
/// The state kept at one Gauss point of the FE model (DESIGN.md §4), and the
/// Voigt vectors it is made of.
///
/// Conventions: small strain; Voigt order [xx, yy, zz, xy, yz, xz]; strain
/// vectors carry engineering shear strains (gamma = 2 eps); tension positive
/// (a compressive stress is negative).

#include <Eigen/Core>

#include <cstdint>

namespace trackbed::continuum {

/// Stress [Pa] or strain [-] in Voigt order [xx, yy, zz, xy, yz, xz].
using Voigt = Eigen::Matrix<double, 6, 1>;
/// Material tangent d(stress)/d(strain) [Pa], 6x6 in Voigt order.
using Tangent = Eigen::Matrix<double, 6, 6>;

/// How the last update at a Gauss point ended.
enum class YieldMode : std::uint8_t {
  Elastic = 0,  ///< trial state admissible (the tangent is the elastic one)
  Cone = 1,     ///< returned to the smooth cone
  Apex = 2,     ///< returned to the apex of the cone
};

/// The state kept at one Gauss point: all that a constitutive law may carry
/// from one step to the next, and all that the Model commits, reverts, saves
/// (Newmark::write) and restores. The stress update is incremental,
/// sigma = sigma_n + D (eps - eps_n) + plastic correction, so an initial (e.g.
/// geostatic) stress with zero strain is a valid state.
///
/// A user law (ConstitutiveLaw) keeps its internal variables in
/// `plastic_strain` (six values) and `eq_plastic_strain` (one), whatever they
/// mean to it: they are saved and restored bit for bit with the rest, and
/// reset_strains_keep_stress() zeroes them. A law needing more state than this
/// does not fit the Model (docs/notes/fem.md, "user materials").
struct MaterialPoint {
  Voigt stress = Voigt::Zero();          ///< Cauchy stress [Pa]
  Voigt strain = Voigt::Zero();          ///< total small strain [-] (engineering shear)
  Voigt plastic_strain = Voigt::Zero();  ///< accumulated plastic strain [-] (engineering shear)
  double eq_plastic_strain = 0.0;        ///< equivalent plastic strain [-] (DP: xi * sum dgamma)
  YieldMode mode = YieldMode::Elastic;   ///< how the last update ended
};

}  // namespace trackbed::continuum
