#pragma once
/// \file
/// The constitutive-law interface of the FE model (DESIGN.md §4): stress,
/// consistent tangent and state update of the Gauss points of one element in
/// one call, so that the element loop makes one virtual call per element and
/// none per Gauss point. LinearElastic and DruckerPrager are two
/// implementations (through Material); a user law is a third.

#include "trackbed/continuum/material_point.hpp"

#include <optional>
#include <span>

namespace trackbed::continuum {

/// Lame constants of an isotropic elastic tangent.
struct LameConstants {
  double lambda = 0.0;  ///< first Lame constant [Pa]
  double mu = 0.0;      ///< shear modulus G [Pa]

  /// The constants of Young's modulus E [Pa] and Poisson's ratio nu [-]:
  /// lambda = E nu / ((1 + nu)(1 - 2 nu)), mu = E / (2 (1 + nu)).
  [[nodiscard]] static LameConstants of(double youngs_modulus, double poisson_ratio) {
    const double e = youngs_modulus, nu = poisson_ratio;
    return {e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), e / (2.0 * (1.0 + nu))};
  }
};

/// A small-strain constitutive law at the Gauss points of an element block.
/// Laws are immutable once given to a Model (every method is const) and are
/// called concurrently from the OpenMP element loop: update_points() must not
/// write to shared data. All the state a law carries between steps lies in
/// MaterialPoint (material_point.hpp).
///
/// Most laws need not derive from this class: a value type with a per-point
/// `update` wrapped by Material (material.hpp) implements it.
class ConstitutiveLaw {
 public:
  virtual ~ConstitutiveLaw() = default;

  /// Checks the parameters; throws std::invalid_argument naming the bad one,
  /// its value and the admissible range (the Model calls it once, at
  /// construction).
  virtual void validate() const = 0;
  /// Elastic (initial) tangent D_e [Pa]: the stiffness of Model::elastic_stiffness().
  [[nodiscard]] virtual Tangent elasticity() const = 0;
  /// Whether every consistent tangent is symmetric (then the solvers may use a
  /// symmetric factorisation).
  [[nodiscard]] virtual bool symmetric_tangent() const = 0;
  /// Whether the law is linear elastic: every update gives
  /// sigma = old.stress + elasticity() (strain - old.strain), tangent
  /// elasticity() and YieldMode::Elastic, from any committed state. The Model
  /// then evaluates the block's force by a matrix-vector product and computes
  /// its Gauss points only when read (Model::defer_linear_points).
  [[nodiscard]] virtual bool is_linear() const = 0;
  /// Lame constants if elasticity() is isotropic. Promise: every point that an
  /// update leaves in YieldMode::Elastic has the tangent elasticity(); the Model
  /// then assembles those points' stiffness in closed form (about 10x fewer
  /// operations) and ignores their tangent. nullopt: every point's tangent
  /// enters as B^T D B.
  [[nodiscard]] virtual std::optional<LameConstants> lame_constants() const = 0;
  /// Updates the Gauss points of one element: for each q, the new state
  /// out[q] for total strain strain[q] [-] (engineering shear) from the
  /// committed state old[q], and the consistent tangent d(stress)/d(strain)
  /// [Pa] in tangent[q]. The spans have one entry per point, except `tangent`,
  /// which is empty when the caller needs no tangent (the law may then skip
  /// forming it). `out` never aliases `old`.
  virtual void update_points(std::span<const Voigt> strain, std::span<const MaterialPoint> old,
                             std::span<MaterialPoint> out, std::span<Tangent> tangent) const = 0;
};

}  // namespace trackbed::continuum
