#pragma once
/// \file
/// Linear isotropic elasticity (DESIGN.md §4), a constitutive law of the FE
/// model (wrapped by Material, material.hpp).

#include "trackbed/continuum/constitutive_law.hpp"
#include "trackbed/continuum/material_point.hpp"

#include <optional>
#include <span>

namespace trackbed::continuum {

/// Isotropic elastic stiffness in Voigt form for Young's modulus E [Pa] and
/// Poisson's ratio nu [-] (engineering shear: tau = G gamma).
Tangent isotropic_elasticity(double youngs_modulus, double poisson_ratio);

/// Linear isotropic elasticity: sigma = sigma_n + D_e (eps - eps_n).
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
  /// update() of the points of one element (ConstitutiveLaw::update_points):
  /// D_e formed once; bit for bit the per-point result.
  void update_points(std::span<const Voigt> strain, std::span<const MaterialPoint> old,
                     std::span<MaterialPoint> out, std::span<Tangent> tangent) const;
  /// The tangent is symmetric.
  [[nodiscard]] bool symmetric_tangent() const { return true; }
  /// The law is linear (ConstitutiveLaw::is_linear).
  [[nodiscard]] bool is_linear() const { return true; }
  /// Lame constants of E and nu (every point is elastic).
  [[nodiscard]] std::optional<LameConstants> lame_constants() const {
    return LameConstants::of(youngs_modulus, poisson_ratio);
  }
};

}  // namespace trackbed::continuum
