#include "dem_common.hpp"

#include <trackbed/granular/particle_vtk.hpp>

#include <fmt/format.h>

#include <algorithm>

namespace trackbed::app::detail {

granular::Material dem_material(const Material& m) {
  // A rigid wall: E = +infinity, so that its term of eq. (23) vanishes (v does not enter).
  granular::Material g =
      m.rigid ? granular::Material::rigid(m.friction, m.restitution) : granular::Material{};
  g.density = m.density;
  if (!m.rigid) {
    g.youngs_modulus = m.young_modulus;
    g.poisson_ratio = m.poisson_ratio;
  }
  g.friction = m.friction;
  g.restitution = m.restitution;
  g.reference_impact_speed = m.reference_impact_speed;  // 0: the engine's
  return g;
}

granular::ContactModel dem_contact_model(const Scenario& s, const std::vector<std::string>& used) {
  granular::ContactModel c;
  if (used.empty()) return c;
  const Material& first = s.material(used.front());
  for (const auto& n : used) {
    if (s.material(n).contact_law != first.contact_law) {
      throw std::invalid_argument(fmt::format(
          "materials '{}' ({}) and '{}' ({}) ask for different DEM contact laws; the engine uses "
          "one law for all pairs: set the same contact_law in both",
          first.name, first.contact_law, n, s.material(n).contact_law));
    }
  }
  if (first.contact_law == "linear") {
    c.normal = granular::NormalModel::Hooke;
    c.damping = granular::DampingModel::MassVelocity;
    c.normal_stiffness = first.normal_stiffness;
    c.tangential_stiffness = first.shear_stiffness;
  }
  return c;
}

double max_overlap_ratio(const granular::Engine& engine,
                         const std::vector<granular::ContactRecord>& c) {
  const auto radius = engine.sphere_radii();
  double worst = 0.0;
  // Sphere-sphere contacts only: the indentation into a soft boundary (the FE
  // embankment face) is the contact law's local compliance, not a blow-up.
  for (const auto& r : c) {
    if (r.sphere_b < 0) continue;
    const double rmin = std::min(radius[static_cast<std::size_t>(r.sphere_a)],
                                 radius[static_cast<std::size_t>(r.sphere_b)]);
    worst = std::max(worst, r.overlap / rmin);
  }
  return worst;
}

void write_dem_frame(const granular::Engine& engine, const OutputControl& out,
                     const std::filesystem::path& dir, int frame, double time,
                     continuum::PvdCollection& particles, continuum::PvdCollection& chains) {
  const auto contacts = engine.contacts();
  auto has = [&](const char* f) {
    return std::find(out.vtk_fields.begin(), out.vtk_fields.end(), f) != out.vtk_fields.end();
  };
  granular::ParticleFields fields;
  fields.radius = has("radius");
  fields.clump = has("clump");
  fields.velocity = has("velocity");
  fields.force = has("force");
  const std::string pname = fmt::format("particles_{:06d}.vtp", frame);
  granular::write_particles_vtp(dir / pname, engine, fields, contacts);
  particles.add(time, dir / pname);
  if (!out.force_chains) return;
  const std::string cname = fmt::format("chains_{:06d}.vtp", frame);
  granular::write_force_chains_vtp(dir / cname, engine, contacts, out.force_threshold);
  chains.add(time, dir / cname);
}

}  // namespace trackbed::app::detail
