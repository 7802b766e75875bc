// Linear isotropic elasticity (linear_elastic.hpp) and the elastic-parameter check of the laws.
#include "trackbed/continuum/linear_elastic.hpp"

#include "elastic_parameters.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace trackbed::continuum {

namespace material_detail {

void check_elastic(const char* law, double e, double nu) {
  if (!(e > 0.0) || !std::isfinite(e))
    throw std::invalid_argument(
        fmt::format("{}: Young's modulus must be positive and finite, got {} Pa", law, e));
  if (!(nu > -1.0 && nu < 0.5))
    throw std::invalid_argument(
        fmt::format("{}: Poisson's ratio must lie in (-1, 0.5), got {}", law, nu));
}

}  // namespace material_detail

Tangent isotropic_elasticity(double e, double nu) {
  const double lambda = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
  const double mu = e / (2.0 * (1.0 + nu));
  Tangent d = Tangent::Zero();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) d(i, j) = lambda;
    d(i, i) = lambda + 2.0 * mu;
    d(i + 3, i + 3) = mu;  // engineering shear strain: tau = G gamma
  }
  return d;
}

void LinearElastic::validate() const {
  material_detail::check_elastic("LinearElastic", youngs_modulus, poisson_ratio);
}

void LinearElastic::update(const Voigt& strain, const MaterialPoint& old, MaterialPoint& out,
                           Tangent& tangent) const {
  tangent = elasticity();
  out = old;
  out.stress = old.stress + tangent * (strain - old.strain);
  out.strain = strain;
  out.mode = YieldMode::Elastic;
}

void LinearElastic::update_points(std::span<const Voigt> strain, std::span<const MaterialPoint> old,
                                  std::span<MaterialPoint> out, std::span<Tangent> tangent) const {
  // update() per point with D_e formed once (the same arithmetic).
  const Tangent d = elasticity();
  for (std::size_t q = 0; q < strain.size(); ++q) {
    out[q] = old[q];
    out[q].stress = old[q].stress + d * (strain[q] - old[q].strain);
    out[q].strain = strain[q];
    out[q].mode = YieldMode::Elastic;
    if (!tangent.empty()) tangent[q] = d;
  }
}

}  // namespace trackbed::continuum
