#include "trackbed/continuum/coupled_surface.hpp"

namespace trackbed::continuum {
CoupledSurface::~CoupledSurface() = default;
}  // namespace trackbed::continuum
