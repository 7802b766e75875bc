#include "trackbed/continuum/coupled_surface.hpp"

namespace trackbed::continuum {
CoupledSurface::~CoupledSurface() = default;
void CoupledSurface::restore_nodal_forces(std::span<const Eigen::Vector3d> /*force*/) {}
}  // namespace trackbed::continuum
