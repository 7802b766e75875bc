// Shared by the built-in constitutive laws (linear_elastic.cpp, drucker_prager.cpp).
#pragma once

namespace trackbed::continuum::material_detail {

/// Throws std::invalid_argument unless E [Pa] is positive and finite and nu [-]
/// lies in (-1, 0.5); the message names the law `law` and the value.
void check_elastic(const char* law, double e, double nu);

}  // namespace trackbed::continuum::material_detail
