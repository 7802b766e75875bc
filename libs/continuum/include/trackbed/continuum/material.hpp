#pragma once
/// \file
/// The material of an element block (DESIGN.md §4): any constitutive law
/// (constitutive_law.hpp) behind one value handle, Material. The built-in laws
/// LinearElastic (linear_elastic.hpp) and DruckerPrager (drucker_prager.hpp)
/// and a user's law enter it the same way, so the Model's element loop runs
/// them all: one virtual call per element (ConstitutiveLaw::update_points),
/// none per Gauss point.
///
/// A user law is, most simply, a value type with the per-point protocol of the
/// built-in laws (PointLaw: `elasticity()` and `update(strain, old, out,
/// tangent)`, in the manner of MFEM's HyperelasticModel), optionally
/// `validate()`, `symmetric_tangent()`, `is_linear()`, `lame_constants()` and a
/// batch `update_points(...)`; or a class derived from ConstitutiveLaw.

#include "trackbed/continuum/constitutive_law.hpp"
#include "trackbed/continuum/drucker_prager.hpp"
#include "trackbed/continuum/linear_elastic.hpp"
#include "trackbed/continuum/material_point.hpp"

#include <concepts>
#include <cstddef>
#include <memory>
#include <optional>
#include <span>
#include <utility>

namespace trackbed::continuum {

/// A value type that is a constitutive law point by point: `elasticity()`
/// gives D_e [Pa]; `update(strain, old, out, tangent)` the new state `out` for
/// total strain `strain` [-] from the committed state `old`, and the
/// consistent tangent [Pa], with the conventions of material_point.hpp.
template <class L>
concept PointLaw = std::copy_constructible<L> &&
    requires(const L& law, const Voigt& strain, const MaterialPoint& old, MaterialPoint& out,
             Tangent& tangent) {
  { law.elasticity() } -> std::convertible_to<Tangent>;
  law.update(strain, old, out, tangent);
};

namespace material_detail {

/// ConstitutiveLaw of a PointLaw value: its optional members where it has
/// them, else the safe defaults (no parameter check, a non-symmetric and
/// nonlinear law, every tangent as B^T D B); the batch update loops over the
/// points, calling the law's non-virtual update (inlined here).
template <PointLaw L>
class PointLawAdaptor final : public ConstitutiveLaw {
 public:
  explicit PointLawAdaptor(L law) : law_(std::move(law)) {}
  /// The wrapped law.
  [[nodiscard]] const L& law() const { return law_; }

  void validate() const override {
    if constexpr (requires { law_.validate(); }) law_.validate();
  }
  [[nodiscard]] Tangent elasticity() const override { return law_.elasticity(); }
  [[nodiscard]] bool symmetric_tangent() const override {
    if constexpr (requires { bool(law_.symmetric_tangent()); })
      return law_.symmetric_tangent();
    else
      return false;
  }
  [[nodiscard]] bool is_linear() const override {
    if constexpr (requires { bool(law_.is_linear()); })
      return law_.is_linear();
    else
      return false;
  }
  [[nodiscard]] std::optional<LameConstants> lame_constants() const override {
    if constexpr (requires { std::optional<LameConstants>(law_.lame_constants()); })
      return law_.lame_constants();
    else
      return std::nullopt;
  }
  void update_points(std::span<const Voigt> strain, std::span<const MaterialPoint> old,
                     std::span<MaterialPoint> out, std::span<Tangent> tangent) const override {
    if constexpr (requires { law_.update_points(strain, old, out, tangent); }) {
      law_.update_points(strain, old, out, tangent);
    } else {
      Tangent scratch;
      for (std::size_t q = 0; q < strain.size(); ++q)
        law_.update(strain[q], old[q], out[q], tangent.empty() ? scratch : tangent[q]);
    }
  }

 private:
  L law_;
};

}  // namespace material_detail

/// The constitutive law of an element block, shared and immutable: copies of
/// a Material refer to the same law.
class Material {
 public:
  /// LinearElastic{} (E = 0): refused by validate(), as a block given no law must be.
  Material() : Material(LinearElastic{}) {}
  /// A value law (LinearElastic, DruckerPrager, a user's PointLaw).
  template <PointLaw L>
  requires(!std::derived_from<L, ConstitutiveLaw>)
      Material(L law)  // NOLINT(google-explicit-constructor): Region{LinearElastic{...}, rho}
      : law_(std::make_shared<const material_detail::PointLawAdaptor<L>>(std::move(law))) {}
  /// A law derived from ConstitutiveLaw, copied in.
  template <class L>
  requires std::derived_from<L, ConstitutiveLaw> Material(
      L law)  // NOLINT(google-explicit-constructor)
      : law_(std::make_shared<const L>(std::move(law))) {}
  /// A shared law derived from ConstitutiveLaw; throws std::invalid_argument if null.
  explicit Material(std::shared_ptr<const ConstitutiveLaw> law);

  /// The law.
  [[nodiscard]] const ConstitutiveLaw& law() const { return *law_; }
  /// The law as the type it was given as (a value law, or a ConstitutiveLaw
  /// subclass), or nullptr if it is another: e.g. target<DruckerPrager>().
  template <class T>
  [[nodiscard]] const T* target() const {
    if constexpr (std::derived_from<T, ConstitutiveLaw>) {
      return dynamic_cast<const T*>(law_.get());
    } else {
      const auto* a = dynamic_cast<const material_detail::PointLawAdaptor<T>*>(law_.get());
      return a != nullptr ? &a->law() : nullptr;
    }
  }

 private:
  std::shared_ptr<const ConstitutiveLaw> law_;
};

/// Validates any material (throws std::invalid_argument).
inline void validate(const Material& material) { material.law().validate(); }
/// Elastic tangent of any material [Pa].
inline Tangent elasticity(const Material& material) { return material.law().elasticity(); }
/// Whether the material's consistent tangent is symmetric.
inline bool symmetric_tangent(const Material& material) {
  return material.law().symmetric_tangent();
}
/// Whether the material is linear (then the FE problem is linear).
inline bool is_linear(const Material& material) { return material.law().is_linear(); }

}  // namespace trackbed::continuum
