#include "trackbed/granular/boundary.hpp"

namespace trackbed::granular {
Boundary::~Boundary() = default;
}  // namespace trackbed::granular
