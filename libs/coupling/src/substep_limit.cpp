#include "trackbed/coupling/substep_limit.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "trackbed/granular/engine.hpp"

namespace trackbed::coupling {
namespace {

// Constants of the error model (file comment of the header), from the
// measured worst cases.
constexpr double kHeldFirstOrder = 1.0;
constexpr double kInterpolatedFirstOrder = 1.25;
constexpr double kPredictedBase = 0.7;
constexpr double kPredictedSecondOrder = 6.0;
constexpr int kMaxSubsteps = 100000;

bool positive(double x) { return x > 0.0 && std::isfinite(x); }

}  // namespace

double hertz_contact_duration(const InterfaceContact& c) {
  if (!positive(c.sphere_radius) || !positive(c.sphere_mass) ||
      !positive(c.sphere_youngs_modulus) || !positive(c.face_youngs_modulus) ||
      !positive(c.impact_velocity) || !(std::abs(c.sphere_poisson_ratio) < 1.0) ||
      !(std::abs(c.face_poisson_ratio) < 1.0)) {
    throw std::invalid_argument(fmt::format(
        "hertz_contact_duration: radius {} m, mass {} kg, moduli {} / {} Pa and impact velocity "
        "{} m/s must be positive and finite, Poisson's ratios {} / {} in (-1, 1)",
        c.sphere_radius, c.sphere_mass, c.sphere_youngs_modulus, c.face_youngs_modulus,
        c.impact_velocity, c.sphere_poisson_ratio, c.face_poisson_ratio));
  }
  const double e_star =
      1.0 / ((1.0 - c.sphere_poisson_ratio * c.sphere_poisson_ratio) / c.sphere_youngs_modulus +
             (1.0 - c.face_poisson_ratio * c.face_poisson_ratio) / c.face_youngs_modulus);
  const double kn = 4.0 / 3.0 * e_star * std::sqrt(c.sphere_radius);
  // m v^2 / 2 = 2/5 kn delta_max^(5/2); t_c = 2 (delta_max / v) int_0^1 dx / sqrt(1 - x^(5/2))
  // = 2.9432 delta_max / v.
  const double delta_max =
      std::pow(1.25 * c.sphere_mass * c.impact_velocity * c.impact_velocity / kn, 0.4);
  return 2.9432 * delta_max / c.impact_velocity;
}

double predicted_impact_energy_error(double contact_duration, double dem_time_step, int substeps,
                                     FaceMotion motion) {
  const double y = dem_time_step / contact_duration;
  const double x = substeps * y;
  switch (motion) {
    case FaceMotion::Held:
      return kHeldFirstOrder * x;
    case FaceMotion::Interpolated:
      return kInterpolatedFirstOrder * x;
    case FaceMotion::Predicted:
    case FaceMotion::Extrapolated:
      return kPredictedBase * y + kPredictedSecondOrder * x * x;
  }
  return std::numeric_limits<double>::infinity();
}

SubstepLimit substep_limit(const InterfaceContact& contact, double dem_time_step, FaceMotion motion,
                           double tolerance) {
  if (!positive(dem_time_step) || !positive(tolerance)) {
    throw std::invalid_argument(
        fmt::format("substep_limit: the DEM step ({} s) and the tolerance ({}) must be positive",
                    dem_time_step, tolerance));
  }
  SubstepLimit r;
  r.contact_duration = hertz_contact_duration(contact);
  r.steps_per_contact = r.contact_duration / dem_time_step;
  auto err = [&](int k) {
    return predicted_impact_energy_error(r.contact_duration, dem_time_step, k, motion);
  };
  tolerance *= 1.0 + 1e-12;  // a K exactly at the tolerance is within it despite rounding
  r.resolved = err(1) <= tolerance;
  // The error grows monotonically with K: bisect for the largest K within tolerance.
  int lo = 1, hi = kMaxSubsteps;
  if (err(hi) <= tolerance) {
    lo = hi;
  } else {
    while (hi - lo > 1) {
      const int mid = lo + (hi - lo) / 2;
      (err(mid) <= tolerance ? lo : hi) = mid;
    }
  }
  r.max_substeps = lo;
  r.energy_error = err(lo);
  return r;
}

InterfaceContact stiffest_interface_contact(const granular::Engine& engine,
                                            const FeSurfaceBoundary& boundary,
                                            double impact_velocity) {
  const auto radii = engine.sphere_radii();
  if (radii.empty()) {
    throw std::invalid_argument(
        "stiffest_interface_contact: the engine has no spheres; add the clumps first");
  }
  const int face_material = boundary.material();
  if (face_material < 0 || static_cast<std::size_t>(face_material) >= engine.material_count()) {
    throw std::invalid_argument(fmt::format(
        "stiffest_interface_contact: boundary '{}' has material {}, but the engine has {} "
        "materials",
        boundary.name(), face_material, engine.material_count()));
  }
  const auto& face = engine.material(face_material);
  std::vector<double> clump_mass(engine.clump_count());
  for (std::size_t c = 0; c < clump_mass.size(); ++c) {
    clump_mass[c] = engine.clump_state(static_cast<int>(c)).mass;
  }
  const auto clumps = engine.sphere_clumps();
  const auto materials = engine.sphere_materials();
  InterfaceContact best;
  double best_tc = std::numeric_limits<double>::infinity();
  for (std::size_t s = 0; s < radii.size(); ++s) {
    const auto& m = engine.material(materials[s]);
    InterfaceContact c;
    c.sphere_radius = radii[s];
    c.sphere_mass = clump_mass[static_cast<std::size_t>(clumps[s])];
    c.sphere_youngs_modulus = m.youngs_modulus;
    c.sphere_poisson_ratio = m.poisson_ratio;
    c.face_youngs_modulus = face.youngs_modulus;
    c.face_poisson_ratio = face.poisson_ratio;
    c.impact_velocity = impact_velocity;
    const double tc = hertz_contact_duration(c);
    if (tc < best_tc) {
      best_tc = tc;
      best = c;
    }
  }
  return best;
}

}  // namespace trackbed::coupling
