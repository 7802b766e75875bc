#include "trackbed/granular/clump_template.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

namespace trackbed::granular {

void ClumpTemplate::validate() const {
  auto fail = [this](const std::string& what) {
    throw std::invalid_argument(fmt::format("ClumpTemplate '{}': {}", name, what));
  };
  if (radii.empty()) fail("has no spheres; give at least one radius and position");
  if (positions.size() != radii.size())
    fail(fmt::format("{} positions but {} radii; they must match", positions.size(), radii.size()));
  if (!sphere_materials.empty() && sphere_materials.size() != radii.size())
    fail(fmt::format("{} sphere_materials for {} spheres; give one per sphere or none",
                     sphere_materials.size(), radii.size()));
  for (std::size_t k = 0; k < radii.size(); ++k) {
    if (!(radii[k] > 0.0))
      fail(fmt::format("radius of sphere {} is {} m; must be > 0", k, radii[k]));
    if (!positions[k].allFinite()) fail(fmt::format("position of sphere {} is not finite", k));
  }
  if (!(mass > 0.0)) fail(fmt::format("mass = {} kg must be > 0", mass));
  const auto& i = principal_moments;
  if (!(i.minCoeff() > 0.0))
    fail(fmt::format("principal moments ({}, {}, {}) kg m^2 must all be > 0", i[0], i[1], i[2]));
  const double tol = 1e-9 * i.sum();
  if (i[0] + i[1] < i[2] - tol || i[1] + i[2] < i[0] - tol || i[0] + i[2] < i[1] - tol)
    fail(fmt::format("principal moments ({}, {}, {}) violate the triangle inequality", i[0], i[1],
                     i[2]));
}

ClumpTemplate ClumpTemplate::sphere(double radius, double density, int material) {
  if (!(radius > 0.0 && density > 0.0))
    throw std::invalid_argument(
        fmt::format("ClumpTemplate::sphere: radius = {} m and density = {} kg/m^3 must be > 0",
                    radius, density));
  ClumpTemplate t;
  t.positions = {Eigen::Vector3d::Zero()};
  t.radii = {radius};
  t.material = material;
  t.mass = 4.0 / 3.0 * std::numbers::pi * radius * radius * radius * density;
  t.principal_moments = Eigen::Vector3d::Constant(0.4 * t.mass * radius * radius);
  t.name = "sphere";
  return t;
}

ClumpTemplate ClumpTemplate::from_principal(std::vector<Eigen::Vector3d> positions,
                                            std::vector<double> radii, double mass,
                                            const Eigen::Vector3d& principal_moments,
                                            int material) {
  ClumpTemplate t;
  t.positions = std::move(positions);
  t.radii = std::move(radii);
  t.mass = mass;
  t.principal_moments = principal_moments;
  t.material = material;
  t.validate();
  return t;
}

}  // namespace trackbed::granular
