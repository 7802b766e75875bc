// The material handle of an element block (material.hpp).
#include "trackbed/continuum/material.hpp"

#include <stdexcept>
#include <utility>

namespace trackbed::continuum {

Material::Material(std::shared_ptr<const ConstitutiveLaw> law) : law_(std::move(law)) {
  if (!law_)
    throw std::invalid_argument(
        "Material: null constitutive law; give a LinearElastic, DruckerPrager or a user law");
}

}  // namespace trackbed::continuum
