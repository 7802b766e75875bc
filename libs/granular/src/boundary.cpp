#include "trackbed/granular/boundary.hpp"

namespace trackbed::granular {
Boundary::~Boundary() = default;
void Boundary::save_state(std::ostream& /*out*/) const {}
void Boundary::load_state(std::istream& /*in*/) {}
}  // namespace trackbed::granular
