// The plastic zone of a model's Gauss points (plastic_zone.hpp).
#include "trackbed/app/plastic_zone.hpp"

#include <algorithm>
#include <cstddef>

namespace trackbed::app {

PlasticZone plastic_zone(const continuum::Model& model, const std::vector<double>& gauss_volume,
                         const std::vector<Eigen::Vector3d>& gauss_position, double threshold,
                         double top_z, int block) {
  PlasticZone z;
  const auto& pts = model.material_points();
  const auto& blocks = model.mesh().element_block;
  const auto gp = static_cast<std::size_t>(model.gauss_points_per_element());
  for (std::size_t q = 0; q < pts.size(); ++q) {
    if (block >= 0 && blocks[q / gp] != block) continue;
    if (pts[q].eq_plastic_strain > 0.0) z.yielded_volume += gauss_volume[q];
    if (pts[q].eq_plastic_strain > threshold) {
      z.volume += gauss_volume[q];
      z.depth = std::max(z.depth, top_z - gauss_position[q].z());
    }
  }
  return z;
}

}  // namespace trackbed::app
