#include "trackbed/granular/clump_shape.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace trackbed::granular {

double ClumpShape::bounding_radius() const {
  double r = 0.0;
  for (std::size_t i = 0; i < centre.size(); ++i) r = std::max(r, centre[i].norm() + radius[i]);
  return r;
}

double ClumpShape::equivalent_diameter() const {
  return std::cbrt(6.0 * volume / std::numbers::pi);
}

ClumpShape make_clump_shape(const ConvexPolyhedron& poly, const Eigen::Vector3d& dims,
                            const GrownSpheres& grown, int mass_resolution) {
  if (grown.centre.empty()) {
    throw std::invalid_argument("make_clump_shape: no spheres (growth produced an empty clump)");
  }
  // Density 1: per-unit-density moments.
  const MassProperties mp =
      sphere_union_mass_properties(grown.centre, grown.radius, 1.0, mass_resolution);
  ClumpShape shape;
  shape.volume = mp.volume;
  shape.volume_error = mp.volume_error;
  shape.inertia_per_density = mp.principal_moments;
  const Eigen::Matrix3d rt = mp.principal_axes.transpose();
  for (std::size_t i = 0; i < grown.centre.size(); ++i) {
    shape.centre.push_back(rt * (grown.centre[i] - mp.centre_of_mass));
    shape.radius.push_back(grown.radius[i]);
  }
  shape.polyhedron = poly.transformed(rt, -rt * mp.centre_of_mass);

  ClumpQuality& q = shape.quality;
  q.spheres = static_cast<int>(grown.centre.size());
  q.volume_ratio = mp.volume / poly.volume();
  for (std::size_t i = 0; i < grown.centre.size(); ++i) {
    q.max_protrusion =
        std::max(q.max_protrusion, poly.protrusion(grown.centre[i], grown.radius[i]));
  }
  Eigen::Vector3d sorted = dims;
  std::sort(sorted.data(), sorted.data() + 3, std::greater<>());
  q.dims = sorted;
  q.relative_protrusion = q.max_protrusion / sorted.z();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (std::size_t i = 0; i < shape.centre.size(); ++i) {
    lo = lo.cwiseMin(shape.centre[i] - Eigen::Vector3d::Constant(shape.radius[i]));
    hi = hi.cwiseMax(shape.centre[i] + Eigen::Vector3d::Constant(shape.radius[i]));
  }
  Eigen::Vector3d ext = hi - lo;
  std::sort(ext.data(), ext.data() + 3, std::greater<>());
  q.principal_extent = ext;
  q.converged = grown.converged;
  q.cycles = grown.cycles;
  q.dropped_spheres = static_cast<int>(grown.dropped_radius.size());
  if (q.dropped_spheres > 0) {
    // Effect of dropping: the same integration over all spheres before dropping.
    std::vector<Eigen::Vector3d> all_c = grown.centre;
    std::vector<double> all_r = grown.radius;
    all_c.insert(all_c.end(), grown.dropped_centre.begin(), grown.dropped_centre.end());
    all_r.insert(all_r.end(), grown.dropped_radius.begin(), grown.dropped_radius.end());
    const MassProperties full = sphere_union_mass_properties(all_c, all_r, 1.0, mass_resolution);
    q.dropped_volume_fraction = (full.volume - mp.volume) / full.volume;
    q.dropped_inertia_change = ((full.principal_moments - mp.principal_moments).cwiseAbs().array() /
                                full.principal_moments.array())
                                   .maxCoeff();
  }
  return shape;
}

ClumpShape generate_clump(const Eigen::Vector3d& dims, const ClumpGenerationParams& params,
                          ShapeRandom& rng) {
  const ConvexPolyhedron poly =
      random_convex_polyhedron(dims.x(), dims.y(), dims.z(), params.polyhedron, rng);
  const GrownSpheres grown = grow_spheres(poly, dims, params.growth);
  return make_clump_shape(poly, dims, grown, params.mass_resolution);
}

}  // namespace trackbed::granular
