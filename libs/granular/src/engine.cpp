// Engine set-up: settings, materials, templates, clumps, boundaries, time step, prepare().
#include "trackbed/granular/engine.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "engine_impl.hpp"

namespace trackbed::granular {

using detail::check_clump;

Engine::Engine(EngineSettings settings)
    : settings_(std::move(settings)), impl_(std::make_unique<Impl>()) {
  const auto& s = settings_;
  if (!(s.time_step_fraction > 0.0 && s.time_step_fraction <= 1.0))
    throw std::invalid_argument(
        fmt::format("EngineSettings: time_step_fraction = {} must lie in (0, 1] (0.2 by eq. (8))",
                    s.time_step_fraction));
  if (!(s.time_step >= 0.0))
    throw std::invalid_argument(
        fmt::format("EngineSettings: time_step = {} s must be >= 0 (0 = automatic)", s.time_step));
  if (!(s.skin >= 0.0))
    throw std::invalid_argument(fmt::format("EngineSettings: skin = {} m must be >= 0", s.skin));
  if (!(s.local_damping >= 0.0 && s.local_damping < 1.0))
    throw std::invalid_argument(
        fmt::format("EngineSettings: local_damping = {} must lie in [0, 1)", s.local_damping));
  if (s.threads < 0)
    throw std::invalid_argument("EngineSettings: threads must be >= 0 (0 = OpenMP default)");
  if (!s.gravity.allFinite()) throw std::invalid_argument("EngineSettings: gravity must be finite");
  if (!(s.contact.reference_impact_speed > 0.0 && std::isfinite(s.contact.reference_impact_speed)))
    throw std::invalid_argument(fmt::format(
        "EngineSettings: contact.reference_impact_speed = {} m/s must be a finite speed > 0 (the "
        "default calibration speed of the damping; a material may give its own, "
        "Material::reference_impact_speed)",
        s.contact.reference_impact_speed));
  if (s.contact.normal == NormalModel::Hooke &&
      !(s.contact.normal_stiffness > 0.0 && s.contact.tangential_stiffness >= 0.0))
    throw std::invalid_argument(
        "EngineSettings: Hooke contact needs normal_stiffness > 0 and tangential_stiffness >= 0");
  for (int a = 0; a < 3; ++a)
    if (s.periodic.periodic[a] && !(s.periodic.upper[a] > s.periodic.lower[a]))
      throw std::invalid_argument(
          fmt::format("EngineSettings: periodic axis {} needs upper > lower", a));
  impl_->threads = s.threads > 0 ? s.threads : std::max(1, omp_get_max_threads());
  dt_ = s.time_step;
}

Engine::~Engine() = default;
Engine::Engine(Engine&&) noexcept = default;
Engine& Engine::operator=(Engine&&) noexcept = default;

int Engine::add_material(const Material& material) {
  material.validate();
  materials_.push_back(material);
  prepared_ = false;
  return static_cast<int>(materials_.size()) - 1;
}

void Engine::replace_material(int id, const Material& material) {
  if (id < 0 || id >= static_cast<int>(materials_.size()))
    throw std::invalid_argument(fmt::format(
        "Engine::replace_material: material {} does not exist ({} materials); add it first", id,
        materials_.size()));
  material.validate();
  const Material& old = materials_[static_cast<std::size_t>(id)];
  if (material.density != old.density)
    throw std::invalid_argument(fmt::format(
        "Engine::replace_material: material {}'s density {} kg/m^3 would become {} kg/m^3; the "
        "clumps' masses are fixed, so keep the density",
        id, old.density, material.density));
  if (material.is_rigid() != old.is_rigid())
    throw std::invalid_argument(fmt::format(
        "Engine::replace_material: material {} would change from {} to {}; keep a wall's "
        "material rigid and a sphere's elastic",
        id, old.is_rigid() ? "rigid" : "elastic", material.is_rigid() ? "rigid" : "elastic"));
  materials_[static_cast<std::size_t>(id)] = material;
  prepared_ = false;  // prepare() mixes the pairs anew before the next step
}

int Engine::add_template(const ClumpTemplate& t) {
  t.validate();
  for (std::size_t k = 0; k < t.size(); ++k) {
    const int m = t.sphere_material(k);
    if (m < 0 || m >= static_cast<int>(materials_.size()))
      throw std::invalid_argument(
          fmt::format("Engine::add_template: sphere {} of template '{}' uses material {}, but only "
                      "{} materials exist; "
                      "add the material first",
                      k, t.name, m, materials_.size()));
    if (materials_[static_cast<std::size_t>(m)].is_rigid())
      throw std::invalid_argument(
          fmt::format("Engine::add_template: sphere {} of template '{}' uses material {}, which is "
                      "rigid (youngs_modulus = inf): a rigid material is for walls only; give the "
                      "sphere a finite youngs_modulus",
                      k, t.name, m));
  }
  templates_.push_back(t);
  return static_cast<int>(templates_.size()) - 1;
}

int Engine::add_clump(int template_id, const ClumpInit& init) {
  if (template_id < 0 || template_id >= static_cast<int>(templates_.size()))
    throw std::invalid_argument(
        fmt::format("Engine::add_clump: template {} does not exist ({} templates)", template_id,
                    templates_.size()));
  if (!init.position.allFinite() || !init.velocity.allFinite() ||
      !init.angular_velocity.allFinite())
    throw std::invalid_argument("Engine::add_clump: position and velocities must be finite");
  const auto& t = templates_[static_cast<std::size_t>(template_id)];
  const int c = static_cast<int>(clump_mass_.size());
  Eigen::Quaterniond q = init.orientation.normalized();
  clump_x_.push_back(init.position);
  clump_v_.push_back(init.velocity);
  clump_q_.push_back(q);
  clump_inertia_.push_back(t.principal_moments);
  clump_l_.push_back(q * t.principal_moments.cwiseProduct(q.conjugate() * init.angular_velocity));
  clump_w_.push_back(init.angular_velocity);
  clump_f_.push_back(Eigen::Vector3d::Zero());
  clump_t_.push_back(Eigen::Vector3d::Zero());
  clump_fext_.push_back(Eigen::Vector3d::Zero());
  clump_text_.push_back(Eigen::Vector3d::Zero());
  clump_mask_.push_back(Eigen::Vector3d::Ones());
  clump_mass_.push_back(t.mass);
  clump_template_.push_back(template_id);
  clump_first_sphere_.push_back(static_cast<std::int32_t>(sphere_radius_.size()));
  clump_sphere_count_.push_back(static_cast<std::int32_t>(t.size()));
  clump_lock_rotation_.push_back(0);
  const double imax = t.principal_moments.maxCoeff(), imin = t.principal_moments.minCoeff();
  impl_->clump_isotropic.push_back(imax - imin <= 1e-12 * imax ? 1 : 0);
  impl_->clump_simple.push_back(t.size() == 1 && t.positions[0].squaredNorm() == 0.0 ? 1 : 0);
  impl_->clump_inv_mass.push_back(1.0 / t.mass);
  impl_->clump_inv_inertia.push_back(1.0 / t.principal_moments[0]);
  for (std::size_t k = 0; k < t.size(); ++k) {
    const Eigen::Vector3d arm = q * t.positions[k];
    sphere_local_.push_back(t.positions[k]);
    sphere_arm_.push_back(arm);
    sphere_x_.push_back(init.position + arm);
    sphere_v_.push_back(init.velocity + init.angular_velocity.cross(arm));
    sphere_w_.push_back(init.angular_velocity);
    sphere_f_.push_back(Eigen::Vector3d::Zero());
    sphere_t_.push_back(Eigen::Vector3d::Zero());
    sphere_radius_.push_back(t.radii[k]);
    sphere_mass_.push_back(t.mass);
    sphere_clump_.push_back(c);
    sphere_material_.push_back(t.sphere_material(k));
  }
  impl_->need_build = true;
  return c;
}

int Engine::add_boundary(std::shared_ptr<Boundary> boundary) {
  if (!boundary) throw std::invalid_argument("Engine::add_boundary: null boundary");
  const int m = boundary->material();
  if (m < 0 || m >= static_cast<int>(materials_.size()))
    throw std::invalid_argument(
        fmt::format("Engine::add_boundary: boundary '{}' uses material {}, but only {} exist",
                    boundary->name(), m, materials_.size()));
  boundaries_.push_back(std::move(boundary));
  impl_->bstate.emplace_back();
  return static_cast<int>(boundaries_.size()) - 1;
}

void Engine::set_fixed(int clump, bool fixed) {
  check_clump(clump, clump_count(), "set_fixed");
  const auto c = static_cast<std::size_t>(clump);
  clump_mask_[c] = fixed ? Eigen::Vector3d::Zero() : Eigen::Vector3d::Ones();
  clump_lock_rotation_[c] = fixed ? 1 : 0;
  if (fixed) {
    clump_v_[c].setZero();
    clump_w_[c].setZero();
    clump_l_[c].setZero();
  }
}

void Engine::set_constraints(int clump, const Eigen::Vector3d& mask, bool lock_rotation) {
  check_clump(clump, clump_count(), "set_constraints");
  const auto c = static_cast<std::size_t>(clump);
  clump_mask_[c] = mask;
  clump_lock_rotation_[c] = lock_rotation ? 1 : 0;
  if (lock_rotation) {
    clump_w_[c].setZero();
    clump_l_[c].setZero();
  }
}

void Engine::set_external_load(int clump, const Eigen::Vector3d& force,
                               const Eigen::Vector3d& moment) {
  check_clump(clump, clump_count(), "set_external_load");
  clump_fext_[static_cast<std::size_t>(clump)] = force;
  clump_text_[static_cast<std::size_t>(clump)] = moment;
}

void Engine::set_velocity(int clump, const Eigen::Vector3d& v, const Eigen::Vector3d& w) {
  check_clump(clump, clump_count(), "set_velocity");
  const auto c = static_cast<std::size_t>(clump);
  clump_v_[c] = v;
  clump_w_[c] = w;
  const auto& q = clump_q_[c];
  clump_l_[c] = q * clump_inertia_[c].cwiseProduct(q.conjugate() * w);
}

double Engine::estimate_time_step() const {
  double best = std::numeric_limits<double>::infinity();
  std::vector<double> rmin(materials_.size(), std::numeric_limits<double>::infinity());
  for (std::size_t s = 0; s < sphere_radius_.size(); ++s) {
    auto& r = rmin[static_cast<std::size_t>(sphere_material_[s])];
    r = std::min(r, sphere_radius_[s]);
  }
  for (std::size_t m = 0; m < materials_.size(); ++m)
    if (std::isfinite(rmin[m])) best = std::min(best, rayleigh_time_step(materials_[m], rmin[m]));
  if (!std::isfinite(best))
    throw std::logic_error("Engine::estimate_time_step: no spheres yet; add clumps first");
  return settings_.time_step_fraction * best;
}

void Engine::set_local_damping(double alpha) {
  if (!(alpha >= 0.0 && alpha < 1.0))
    throw std::invalid_argument(
        fmt::format("Engine::set_local_damping: alpha = {} must lie in [0, 1)", alpha));
  settings_.local_damping = alpha;
}

void Engine::set_time_step(double dt) {
  if (!(dt > 0.0))
    throw std::invalid_argument(fmt::format("Engine::set_time_step: dt = {} s must be > 0", dt));
  if (sphere_count() > 0) {
    const double est = estimate_time_step();
    if (dt > est)
      spdlog::warn(
          "granular: time step {:.4g} s exceeds the estimate alpha t_max = {:.4g} s of eqs. "
          "(7)-(8)",
          dt, est);
  }
  dt_ = dt;
}

double Engine::time_step() const { return dt_ > 0.0 ? dt_ : estimate_time_step(); }

void Engine::prepare() {
  if (prepared_) return;
  const auto nm = materials_.size();
  if (nm == 0) throw std::logic_error("Engine: add at least one material before stepping");
  pair_.assign(nm * nm, PairConstants{});
  const auto& cm = settings_.contact;
  // Calibrate each distinct restitution once, for the damping law in use.
  std::vector<std::pair<double, double>> calibrated;
  auto calibrate = [&](double e) {
    for (const auto& [ee, c] : calibrated)
      if (ee == e) return c;
    const double c = DampingCoefficients::calibration(cm, e);
    calibrated.emplace_back(e, c);
    return c;
  };
  // Each part's coefficients by its mixing rule (contact_model.hpp).
  for (std::size_t a = 0; a < nm; ++a)
    for (std::size_t b = 0; b < nm; ++b) {
      const Material& ma = materials_[a];
      const Material& mb = materials_[b];
      pair_[a * nm + b] = pair_constants(ma, mb, cm, calibrate(pair_restitution(ma, mb)));
    }
  // Drop the push_back growth slack of the state arrays (memory per sphere).
  for (auto* v : {&clump_x_, &clump_v_, &clump_l_, &clump_w_, &clump_f_, &clump_t_, &clump_inertia_,
                  &clump_fext_, &clump_text_, &clump_mask_, &sphere_x_, &sphere_v_, &sphere_w_,
                  &sphere_local_, &sphere_arm_, &sphere_f_, &sphere_t_})
    v->shrink_to_fit();
  clump_q_.shrink_to_fit();
  for (auto* v : {&clump_mass_, &sphere_radius_, &sphere_mass_, &impl_->clump_inv_mass,
                  &impl_->clump_inv_inertia})
    v->shrink_to_fit();
  if (dt_ <= 0.0) dt_ = estimate_time_step();
  if (impl_->skin <= 0.0) {
    if (settings_.skin > 0.0) {
      impl_->skin = settings_.skin;
    } else {
      double sum = 0.0;
      for (double r : sphere_radius_) sum += r;
      impl_->skin = sphere_radius_.empty()
                        ? 0.0
                        : 0.1 * 2.0 * sum / static_cast<double>(sphere_radius_.size());
    }
  }
  impl_->team = sphere_count() >= 2048 ? impl_->threads : 1;
  const int nt = impl_->team;
  impl_->tforce.resize(static_cast<std::size_t>(nt));
  impl_->ttorque.resize(static_cast<std::size_t>(nt));
  impl_->t_elastic.assign(static_cast<std::size_t>(nt), 0.0);
  impl_->t_dissipated.assign(static_cast<std::size_t>(nt), 0.0);
  prepared_ = true;
}
}  // namespace trackbed::granular
