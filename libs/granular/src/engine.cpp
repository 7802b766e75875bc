#include "trackbed/granular/engine.hpp"

#include <omp.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <exception>
#include <istream>
#include <limits>
#include <ostream>
#include <stdexcept>
#include <type_traits>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "trackbed/granular/rigid_rotation.hpp"

namespace trackbed::granular {

namespace {

constexpr std::uint64_t kMagic = 0x74726b6264656d32ULL;    // "trkbdem2": v1 + the force-pass parts
constexpr std::uint64_t kMagicV1 = 0x74726b6264656d31ULL;  // "trkbdem1", still read

template <class T>
void write_pod(std::ostream& out, const T& v) {
  // Raw bytes of plain data (Eigen fixed-size vectors are plain arrays of doubles).
  out.write(reinterpret_cast<const char*>(&v), sizeof v);
}
template <class T>
void read_pod(std::istream& in, T& v) {
  // Raw bytes of plain data (Eigen fixed-size vectors are plain arrays of doubles).
  in.read(reinterpret_cast<char*>(&v), sizeof v);
}
template <class T>
void write_vec(std::ostream& out, const std::vector<T>& v) {
  // Raw bytes of plain data (Eigen fixed-size vectors are plain arrays of doubles).
  write_pod(out, static_cast<std::uint64_t>(v.size()));
  out.write(reinterpret_cast<const char*>(v.data()),
            static_cast<std::streamsize>(v.size() * sizeof(T)));
}
/// write_vec for a struct with padding: each element's `members` are copied
/// into zeroed bytes, so that the padding (indeterminate in memory) is written
/// as zeros and a state's bytes depend on the state alone (a resumed run's
/// checkpoint equals an uninterrupted run's byte for byte). Read back with
/// read_vec; `members` must name every member of T.
template <class T, class... M>
void write_vec_zero_padded(std::ostream& out, const std::vector<T>& v, M T::*... members) {
  write_pod(out, static_cast<std::uint64_t>(v.size()));
  std::vector<char> bytes(v.size() * sizeof(T), '\0');
  for (std::size_t i = 0; i < v.size(); ++i) {
    const char* base = reinterpret_cast<const char*>(&v[i]);
    char* to = bytes.data() + i * sizeof(T);
    const auto copy = [&](const auto& member) {
      const auto at = reinterpret_cast<const char*>(&member) - base;
      std::memcpy(to + at, &member, sizeof member);
    };
    (copy(v[i].*members), ...);
  }
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}
template <class T>
void read_vec(std::istream& in, std::vector<T>& v, const char* what) {
  std::uint64_t n = 0;
  read_pod(in, n);
  if (!in || n > (std::uint64_t{1} << 40))
    throw std::runtime_error(fmt::format("Engine::load: corrupt or truncated state at '{}'", what));
  v.resize(n);
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(n * sizeof(T)));
  if (!in) throw std::runtime_error(fmt::format("Engine::load: truncated state at '{}'", what));
}
template <class T>
void read_vec_expect(std::istream& in, std::vector<T>& v, std::size_t expect, const char* what) {
  read_vec(in, v, what);
  if (v.size() != expect)
    throw std::runtime_error(fmt::format(
        "Engine::load: '{}' has {} entries in the state but {} in this engine; set the engine up "
        "identically before load()",
        what, v.size(), expect));
}

// Key of a boundary contact history: sphere, then feature.
struct BoundaryKey {
  std::int32_t sphere;
  std::int64_t feature;
  friend bool operator<(const BoundaryKey& a, const BoundaryKey& b) {
    return a.sphere != b.sphere ? a.sphere < b.sphere : a.feature < b.feature;
  }
  friend bool operator==(const BoundaryKey& a, const BoundaryKey& b) = default;
};

// Keeps a narrow phase's overlapping contacts only (gap < 0), sorted by key (stable:
// a boundary's order among equal keys is kept).
void drop_separated_and_sort(std::vector<BoundaryContact>& c) {
  std::erase_if(c, [](const BoundaryContact& x) { return !(x.gap < 0.0); });
  auto key = [](const BoundaryContact& x) { return BoundaryKey{x.sphere, x.feature}; };
  bool sorted = true;
  for (std::size_t k = 1; k < c.size() && sorted; ++k) sorted = !(key(c[k]) < key(c[k - 1]));
  if (!sorted)
    std::stable_sort(c.begin(), c.end(), [&](const BoundaryContact& a, const BoundaryContact& b) {
      return key(a) < key(b);
    });
}

}  // namespace

struct Engine::Impl {
  int threads = 1;
  int team = 1;  // threads actually used: 1 for small systems, where a parallel region costs more
                 // than it saves
  double skin = 0.0;
  NeighborList nlist;
  std::vector<ContactHistory> hist;              // per neighbour entry
  std::vector<Eigen::Vector3d> entry_force;      // force on i of the last pass (touching entries)
  std::vector<std::uint8_t> touching;            // per neighbour entry
  std::vector<std::array<double, 2>> pair_geom;  // per neighbour entry: sqrt(R*), m*
  // One boundary's contacts with the spheres of one force-pass part, in key order,
  // overlapping only: what the contacts are, the history after the step, the force
  // on the boundary and the energy terms (elastic, dissipated, power) per contact.
  struct BoundaryPart {
    std::vector<BoundaryContact> found;
    std::vector<ContactHistory> hist;
    std::vector<Eigen::Vector3d> force_on_boundary;
    std::vector<std::array<double, 3>> energy;
    // Thrown in the part's narrow phase / its reactions; rethrown after the region.
    std::exception_ptr error, apply_error;
  };
  // Per boundary: the parts being computed and those of the last completed pass (whose
  // sphere ranges are `last_bounds`); together, in part order, all contacts sorted by key.
  struct BoundaryState {
    std::vector<BoundaryPart> parts, last;
    std::vector<std::int64_t> last_bounds{0, 0};
    std::vector<BoundaryContact> serial;  // narrow phase of a boundary without ranges
    [[nodiscard]] std::size_t contact_count() const {
      std::size_t c = 0;
      for (const auto& p : last) c += p.found.size();
      return c;
    }
  };
  std::vector<BoundaryState> bstate;
  std::vector<std::uint8_t> by_range;  // per boundary: narrow phase by sphere range this pass
  // Force-pass parts (one per thread of the team): part t owns spheres
  // [part[t], part[t+1]) and writes their forces directly; its partners beyond go to its
  // spill buffers tforce[t], ttorque[t] (index j - part[t+1]). Set at each list build.
  std::vector<std::int64_t> part{0, 0};
  std::vector<std::vector<Eigen::Vector3d>> tforce, ttorque;
  std::vector<double> t_elastic, t_dissipated;
  std::vector<double> t_work;  // per thread: external work, local-damping dissipation
  std::vector<std::uint8_t> clump_isotropic;              // I1 = I2 = I3
  std::vector<std::uint8_t> clump_simple;                 // one sphere at the centre of mass
  std::vector<double> clump_inv_mass, clump_inv_inertia;  // 1/m; 1/I (isotropic only)
  double elastic = 0.0, dissipated = 0.0, external_work = 0.0;
  std::int64_t steps_since_build = 0;
  std::int64_t epoch = 0;   // SphereView::epoch of the current lists
  double max_radius = 0.0;  // SphereView::max_radius: of the spheres the lists were built for
  bool need_build = true;
  bool parts_without_boundaries = false;  // the parts were balanced with no boundary contact
};

namespace {
// Process-wide source of fresh neighbour-list epochs (SphereView::epoch).
std::int64_t next_epoch() {
  static std::atomic<std::int64_t> counter{0};
  return ++counter;
}
}  // namespace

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
  if (!(s.contact.reference_impact_speed > 0.0))
    throw std::invalid_argument("EngineSettings: contact.reference_impact_speed must be > 0 m/s");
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

static void check_clump(int clump, std::size_t n, const char* fn) {
  if (clump < 0 || static_cast<std::size_t>(clump) >= n)
    throw std::invalid_argument(
        fmt::format("Engine::{}: clump {} does not exist ({} clumps)", fn, clump, n));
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
    double c = 0.0;
    if (cm.damping != DampingModel::None) {
      if (cm.normal == NormalModel::Hooke)
        c = linear_damping_ratio(e);  // Viscoelastic uses A = 2 zeta sqrt(m*/kn)
      else if (cm.damping == DampingModel::Viscoelastic)
        c = hertz_damping_number(e);
      else
        c = hertz_mass_velocity_damping_ratio(e);
    }
    calibrated.emplace_back(e, c);
    return c;
  };
  for (std::size_t a = 0; a < nm; ++a)
    for (std::size_t b = 0; b < nm; ++b) {
      const PairMaterial pm = mix(materials_[a], materials_[b]);
      PairConstants& p = pair_[a * nm + b];
      p.effective_modulus = pm.effective_modulus;
      p.effective_shear = pm.effective_shear;
      p.friction = pm.friction;
      p.damping_time = pm.damping_time;
      p.reference_impact_speed = cm.reference_impact_speed;
      const double c = calibrate(pm.restitution);
      if (cm.normal == NormalModel::Hooke) {
        p.hooke_kn = cm.normal_stiffness;
        p.hooke_ks = cm.tangential_stiffness;
        p.damping_ratio = c;
      } else if (cm.damping == DampingModel::Viscoelastic) {
        p.hertz_damping_number = c;
      } else {
        p.damping_ratio = c;
      }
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

void Engine::rebuild_neighbors() {
  Impl& m = *impl_;
  const auto& box = settings_.periodic;
  if (box.any()) {
    // Wrap clump centres into the box and move their spheres with them.
    const Eigen::Vector3d len = box.length();
    for (std::size_t c = 0; c < clump_count(); ++c) {
      Eigen::Vector3d shift = Eigen::Vector3d::Zero();
      for (int a = 0; a < 3; ++a)
        if (box.periodic[a])
          shift[a] = -len[a] * std::floor((clump_x_[c][a] - box.lower[a]) / len[a]);
      if (shift.squaredNorm() == 0.0) continue;
      clump_x_[c] += shift;
      const auto s0 = static_cast<std::size_t>(clump_first_sphere_[c]);
      for (std::size_t s = s0; s < s0 + static_cast<std::size_t>(clump_sphere_count_[c]); ++s)
        sphere_x_[s] += shift;
    }
  }
  const std::vector<std::int64_t> old_off(m.nlist.offsets().begin(), m.nlist.offsets().end());
  const std::vector<NeighborList::Entry> old_ent(m.nlist.entries().begin(),
                                                 m.nlist.entries().end());
  std::vector<ContactHistory> old_hist;
  std::vector<Eigen::Vector3d> old_force;
  std::vector<std::uint8_t> old_touch;
  old_hist.swap(m.hist);
  old_force.swap(m.entry_force);
  old_touch.swap(m.touching);
  m.nlist.build(sphere_x_, sphere_radius_, sphere_clump_, m.skin, box, m.team);
  const auto off = m.nlist.offsets();
  const auto ent = m.nlist.entries();
  m.hist.assign(ent.size(), ContactHistory{});
  m.entry_force.assign(ent.size(), Eigen::Vector3d::Zero());
  m.touching.assign(ent.size(), 0);
  const auto n = static_cast<std::int64_t>(sphere_count());
  const bool have_old = old_off.size() == static_cast<std::size_t>(n) + 1;
  if (have_old) {
#pragma omp parallel for schedule(static) num_threads(m.team)
    for (std::int64_t i = 0; i < n; ++i) {
      for (std::int64_t e = off[i]; e < off[i + 1]; ++e) {
        for (std::int64_t o = old_off[i]; o < old_off[i + 1]; ++o) {
          if (old_ent[o].j != ent[e].j) continue;
          if (old_touch[o]) {
            m.hist[e] = old_hist[o];
            m.entry_force[e] = old_force[o];
            m.touching[e] = 1;
          }
          break;
        }
      }
    }
  }
  m.steps_since_build = 0;
  m.need_build = false;
  m.epoch = next_epoch();
  m.max_radius = sphere_radius_.empty()
                     ? 0.0
                     : *std::max_element(sphere_radius_.begin(), sphere_radius_.end());
  compute_pair_geometry();
}

void Engine::compute_pair_geometry(const std::vector<std::int64_t>* saved_parts) {
  // Per-pair constants of the listed pairs, computed once per build: sqrt(R*) for
  // eqs. (5)-(6) and m* (clump masses) for the damping.
  Impl& m = *impl_;
  const auto off = m.nlist.offsets();
  const auto ent = m.nlist.entries();
  m.pair_geom.resize(ent.size());
  const auto n = static_cast<std::int64_t>(off.size()) - 1;
  // Per-pair constants, and each sphere's share of the force-pass cost: one unit per
  // entry (distance test) plus kHitCost per entry touching at the build positions
  // (the contact law). From the saved build positions, so that a loaded state gets
  // the same parts (and the same summation order) as the run that saved it.
  constexpr std::int64_t kHitCost = 3;
  const auto bpos = m.nlist.build_positions();
  const bool have_bp = bpos.size() == static_cast<std::size_t>(n);
  const bool periodic = settings_.periodic.any();
  const auto& shifts = m.nlist.shifts();
  std::vector<std::int64_t> cost(static_cast<std::size_t>(n) + 1, 0);
#pragma omp parallel for schedule(static) num_threads(m.team)
  for (std::int64_t i = 0; i < n; ++i) {
    std::int64_t c = 0;
    for (std::int64_t e = off[i]; e < off[i + 1]; ++e) {
      const auto j = static_cast<std::size_t>(ent[e].j);
      const double ri = sphere_radius_[i], rj = sphere_radius_[j];
      const double mi = sphere_mass_[i], mj = sphere_mass_[j];
      m.pair_geom[e] = {std::sqrt(ri * rj / (ri + rj)), mi * mj / (mi + mj)};
      c += 1;
      if (have_bp) {
        Eigen::Vector3d dx = bpos[i] - bpos[j];
        if (periodic) dx -= shifts[ent[e].image];
        c += dx.squaredNorm() < (ri + rj) * (ri + rj) ? kHitCost : 0;
      }
    }
    cost[static_cast<std::size_t>(i) + 1] = c;
  }
  // The boundary contacts of the last pass, each weighted by its boundary's
  // contact_cost() (an FE face's narrow phase is a Newton solve): a part holding
  // the spheres on a costly boundary gets fewer pairs.
  for (std::size_t b = 0; b < boundaries_.size(); ++b) {
    const auto w = static_cast<std::int64_t>(
        std::llround(std::max(0.0, boundaries_[b]->contact_cost()) * (1 + kHitCost)));
    for (const auto& bp : m.bstate[b].last)
      for (const auto& c : bp.found)
        if (c.sphere >= 0 && c.sphere < n) cost[static_cast<std::size_t>(c.sphere) + 1] += w;
  }
  for (std::int64_t i = 0; i < n; ++i)
    cost[static_cast<std::size_t>(i) + 1] += cost[static_cast<std::size_t>(i)];
  // Parts of the force pass, balanced by that cost (or those of a loaded state, which
  // depended on the boundary contacts of its last build), and their spill lengths.
  const int nt = m.team;
  const bool reuse = saved_parts != nullptr &&
                     saved_parts->size() == static_cast<std::size_t>(nt) + 1 &&
                     saved_parts->front() == 0 && saved_parts->back() == n &&
                     std::is_sorted(saved_parts->begin(), saved_parts->end());
  // Parts balanced without boundary contacts (none known yet, e.g. at the first
  // build) are balanced again after the first pass that has some (compute_forces).
  m.parts_without_boundaries = !reuse && !boundaries_.empty();
  for (const auto& bs : m.bstate)
    if (bs.contact_count() > 0) m.parts_without_boundaries = false;
  if (reuse) {
    m.part = *saved_parts;
  } else {
    m.part.assign(static_cast<std::size_t>(nt) + 1, n);
    m.part[0] = 0;
    const std::int64_t total = cost[static_cast<std::size_t>(n)];
    for (int t = 1; t < nt; ++t)
      m.part[static_cast<std::size_t>(t)] = static_cast<std::int64_t>(
          std::lower_bound(cost.begin(), cost.end() - 1, total * t / nt) - cost.begin());
  }
  m.tforce.resize(static_cast<std::size_t>(nt));
  m.ttorque.resize(static_cast<std::size_t>(nt));
  for (int t = 0; t < nt; ++t) {
    const auto tt = static_cast<std::size_t>(t);
    std::int64_t jmax = -1;
    for (std::int64_t e = off[static_cast<std::size_t>(m.part[tt])];
         e < off[static_cast<std::size_t>(m.part[tt + 1])]; ++e)
      jmax = std::max<std::int64_t>(jmax, ent[static_cast<std::size_t>(e)].j);
    const auto len = static_cast<std::size_t>(std::max<std::int64_t>(0, jmax + 1 - m.part[tt + 1]));
    m.tforce[tt].assign(len, Eigen::Vector3d::Zero());
    m.ttorque[tt].assign(len, Eigen::Vector3d::Zero());
  }
}

void Engine::update_spheres() {
  // Sphere positions, velocities and spins from their clumps.
  const auto nc = static_cast<std::int64_t>(clump_count());
#pragma omp parallel for schedule(static) num_threads(impl_->team)
  for (std::int64_t c = 0; c < nc; ++c) {
    const auto s0 = static_cast<std::size_t>(clump_first_sphere_[c]);
    const auto ns = static_cast<std::size_t>(clump_sphere_count_[c]);
    const Eigen::Vector3d x = clump_x_[c], v = clump_v_[c], w = clump_w_[c];
    if (ns == 1 && sphere_local_[s0].squaredNorm() == 0.0) {
      sphere_x_[s0] = x;
      sphere_v_[s0] = v;
      sphere_w_[s0] = w;
      continue;
    }
    const Eigen::Matrix3d rot = clump_q_[c].toRotationMatrix();
    for (std::size_t s = s0; s < s0 + ns; ++s) {
      const Eigen::Vector3d arm = rot * sphere_local_[s];
      sphere_arm_[s] = arm;
      sphere_x_[s] = x + arm;
      sphere_v_[s] = v + w.cross(arm);
      sphere_w_[s] = w;
    }
  }
}

namespace {

// Everything the templated pair loop reads, as plain pointers.
struct PairLoopData {
  const Eigen::Vector3d* x;
  const Eigen::Vector3d* v;
  const Eigen::Vector3d* w;
  const double* r;
  const double* m;
  const std::int32_t* mat;
  const std::int64_t* off;
  const NeighborList::Entry* ent;
  const Eigen::Vector3d* shift;
  ContactHistory* hist;
  Eigen::Vector3d* entry_force;
  std::uint8_t* touching;
  const std::array<double, 2>* geom;  // per entry: sqrt(R*), m*
  const PairConstants* pair;
  std::size_t nmat;
  double dt;
  std::int64_t n;
};

// Pairs found per batch: the first pass fills a batch (cheap distance test, no
// unpredictable branch: a hit is stored and the count advanced by 0 or 1); with one
// material a gather pass copies the touching pairs' data into structure-of-arrays
// form, a packed pass runs the whole contact law over them (contact_force_plain:
// branch-free, so it vectorises; square roots and divisions go packed), and a last
// pass adds the forces and writes the histories in entry order. About 24 KiB of
// stack, L1-resident.
constexpr std::int64_t kPairBatchSize = 64;

// The packed contact law pays where vectors hold 4 or more doubles (AVX2, AVX-512:
// TRACKBED_NATIVE_ARCH on such a CPU, about 1.4x on the dense sphere pack); with the
// 2-wide x86-64 baseline the gather and scatter cost more than it saves, and the
// per-pair scalar law is kept.
#if defined(__AVX2__) || defined(__AVX512F__)
constexpr bool kPackedContactLaw = true;
#else
constexpr bool kPackedContactLaw = false;
#endif

// One batch of touching pairs in structure-of-arrays form.
struct PairBatch {
  // Pass 1: the distance test.
  double dx[kPairBatchSize], dy[kPairBatchSize], dz[kPairBatchSize];  // x_i - x_j [m]
  double dist2[kPairBatchSize];                                       // |dx|^2 [m^2]
  double rsum[kPairBatchSize];                                        // r_i + r_j [m]
  std::int64_t e[kPairBatchSize];                                     // neighbour entry
  std::int64_t i[kPairBatchSize];                                     // owning sphere
  // Gather pass: the touching pairs' data.
  double ri[kPairBatchSize], rj[kPairBatchSize];                              // radii [m]
  double sqrt_r[kPairBatchSize], m_eff[kPairBatchSize];                       // sqrt(R*), m*
  double vx[kPairBatchSize], vy[kPairBatchSize], vz[kPairBatchSize];          // v_i - v_j [m/s]
  double wix[kPairBatchSize], wiy[kPairBatchSize], wiz[kPairBatchSize];       // w_i [rad/s]
  double wjx[kPairBatchSize], wjy[kPairBatchSize], wjz[kPairBatchSize];       // w_j [rad/s]
  double sx[kPairBatchSize], sy[kPairBatchSize], sz[kPairBatchSize];          // spring (in/out)
  double h_time[kPairBatchSize], h_kt[kPairBatchSize], h_fd[kPairBatchSize];  // history (in/out)
  // Packed pass: results.
  double fx[kPairBatchSize], fy[kPairBatchSize], fz[kPairBatchSize];  // force on i [N]
  double tx[kPairBatchSize], ty[kPairBatchSize], tz[kPairBatchSize];  // n x F [N]
  double ai[kPairBatchSize], aj[kPairBatchSize];                      // lever lengths r - xn/2 [m]
  double el[kPairBatchSize], di[kPairBatchSize];                      // energies [J]
};

template <class N, class D, class T, bool kEnergy, bool kPeriodic, bool kOneMaterial>
void pair_loop(const PairLoopData& d, Eigen::Vector3d* __restrict f, Eigen::Vector3d* __restrict tq,
               Eigen::Vector3d* __restrict f_spill, Eigen::Vector3d* __restrict t_spill,
               std::int64_t i0, std::int64_t i1, double& elastic, double& dissipated) {
  // Spheres [i0, i1) are this part's own: their forces go to f, tq directly (no other
  // part writes there); a partner j >= i1 (half lists: j > i) goes to the part's spill
  // buffers, indexed j - i1, added in part order after all parts finished.
  // Local restrict copies: stores through the history and force arrays cannot then
  // force reloads of the pointers themselves.
  const Eigen::Vector3d* __restrict x = d.x;
  const Eigen::Vector3d* __restrict v = d.v;
  const Eigen::Vector3d* __restrict w = d.w;
  const double* __restrict r = d.r;
  const std::int32_t* __restrict mat = d.mat;
  const std::int64_t* __restrict off = d.off;
  const NeighborList::Entry* __restrict ent = d.ent;
  const Eigen::Vector3d* __restrict shift = d.shift;
  ContactHistory* __restrict hist = d.hist;
  Eigen::Vector3d* __restrict entry_force = d.entry_force;
  std::uint8_t* __restrict touching = d.touching;
  const std::array<double, 2>* __restrict geom = d.geom;
  const PairConstants* __restrict pair = d.pair;
  const std::size_t nmat = d.nmat;
  const PairConstants p0 = pair[0];
  const double dt = d.dt;
  double el = 0.0, di = 0.0;
  PairBatch hb;
  std::int64_t i = i0, e = i0 < i1 ? off[i0] : 0;
  while (i < i1) {
    // Pass 1: distance test of the next entries, touching ones into the batch.
    std::int64_t cnt = 0;
    while (i < i1 && cnt < kPairBatchSize) {
      const std::int64_t e_end = std::min(off[i + 1], e + (kPairBatchSize - cnt));
      const Eigen::Vector3d xi = x[i];
      const double ri = r[i];
      for (; e < e_end; ++e) {
        const std::int32_t j = ent[e].j;
        Eigen::Vector3d dx;
        if constexpr (kPeriodic)
          dx = xi - (x[j] + shift[ent[e].image]);
        else
          dx = xi - x[j];
        const double rsum = ri + r[j];
        const double dist2 = dx.squaredNorm();
        const bool touch = dist2 < rsum * rsum;
        if (touching[e] && !touch) hist[e] = ContactHistory{};  // contact ended
        touching[e] = touch ? 1 : 0;
        hb.dx[cnt] = dx.x();
        hb.dy[cnt] = dx.y();
        hb.dz[cnt] = dx.z();
        hb.dist2[cnt] = dist2;
        hb.rsum[cnt] = rsum;
        hb.e[cnt] = e;
        hb.i[cnt] = i;
        cnt += touch ? 1 : 0;
      }
      if (e == off[i + 1])
        ++i;
      else
        break;  // batch full inside sphere i's entries
    }
    if constexpr (kOneMaterial && kPackedContactLaw) {
      // Gather: the touching pairs' radii, velocities, spins and histories.
      for (std::int64_t k = 0; k < cnt; ++k) {
        const std::int64_t ii = hb.i[k], ee = hb.e[k];
        const std::int32_t j = ent[ee].j;
        hb.ri[k] = r[ii];
        hb.rj[k] = r[j];
        hb.sqrt_r[k] = geom[ee][0];
        hb.m_eff[k] = geom[ee][1];
        const Eigen::Vector3d dv = v[ii] - v[j];
        hb.vx[k] = dv.x();
        hb.vy[k] = dv.y();
        hb.vz[k] = dv.z();
        hb.wix[k] = w[ii].x();
        hb.wiy[k] = w[ii].y();
        hb.wiz[k] = w[ii].z();
        hb.wjx[k] = w[j].x();
        hb.wjy[k] = w[j].y();
        hb.wjz[k] = w[j].z();
        const ContactHistory& h = hist[ee];
        hb.sx[k] = h.shear.x();
        hb.sy[k] = h.shear.y();
        hb.sz[k] = h.shear.z();
        hb.h_time[k] = h.damping_time;
        hb.h_kt[k] = h.tangential_stiffness;
        hb.h_fd[k] = h.damping_force;
      }
      // Packed: geometry, contact-point velocity and the contact law (DESIGN.md eqs.
      // (1)-(6)); the torques follow from n x F (arm_i = -a_i n, arm_j = a_j n).
      for (std::int64_t k = 0; k < cnt; ++k) {
        const double dist = std::sqrt(hb.dist2[k]);
        const double inv = 1.0 / dist;
        const PlainVector n{hb.dx[k] * inv, hb.dy[k] * inv, hb.dz[k] * inv};
        const double xn = hb.rsum[k] - dist;
        const double a_i = hb.ri[k] - 0.5 * xn, a_j = hb.rj[k] - 0.5 * xn;
        // v_i + w_i x (-a_i n) - v_j - w_j x (a_j n) = dv - (a_i w_i + a_j w_j) x n.
        const double ux = a_i * hb.wix[k] + a_j * hb.wjx[k];
        const double uy = a_i * hb.wiy[k] + a_j * hb.wjy[k];
        const double uz = a_i * hb.wiz[k] + a_j * hb.wjz[k];
        const PlainVector vel{hb.vx[k] - (uy * n.z - uz * n.y), hb.vy[k] - (uz * n.x - ux * n.z),
                              hb.vz[k] - (ux * n.y - uy * n.x)};
        const NormalPart np = normal_part<N, D>(p0, xn, hb.sqrt_r[k], hb.m_eff[k]);
        PlainHistory h{{hb.sx[k], hb.sy[k], hb.sz[k]}, hb.h_time[k], hb.h_kt[k], hb.h_fd[k]};
        const PlainForce cf =
            contact_force_plain<N, D, T>(p0, n, xn, vel, hb.sqrt_r[k], hb.m_eff[k], np, h, dt);
        hb.sx[k] = h.shear.x;
        hb.sy[k] = h.shear.y;
        hb.sz[k] = h.shear.z;
        hb.h_time[k] = h.damping_time;
        hb.h_kt[k] = h.tangential_stiffness;
        hb.h_fd[k] = h.damping_force;
        hb.fx[k] = cf.force.x;
        hb.fy[k] = cf.force.y;
        hb.fz[k] = cf.force.z;
        hb.tx[k] = n.y * cf.force.z - n.z * cf.force.y;
        hb.ty[k] = n.z * cf.force.x - n.x * cf.force.z;
        hb.tz[k] = n.x * cf.force.y - n.y * cf.force.x;
        hb.ai[k] = a_i;
        hb.aj[k] = a_j;
        hb.el[k] = cf.elastic_energy;
        hb.di[k] = cf.dissipated;
      }
      // Scatter in entry order: forces, torques (arm x F = -a_i n x F, a_j n x F),
      // histories, entry forces, energies.
      for (std::int64_t k = 0; k < cnt; ++k) {
        const std::int64_t ii = hb.i[k], ee = hb.e[k];
        const std::int32_t j = ent[ee].j;
        const Eigen::Vector3d fo(hb.fx[k], hb.fy[k], hb.fz[k]);
        const Eigen::Vector3d nf(hb.tx[k], hb.ty[k], hb.tz[k]);
        f[ii] += fo;
        tq[ii] -= hb.ai[k] * nf;
        if (j < i1) {
          f[j] -= fo;
          tq[j] -= hb.aj[k] * nf;
        } else {
          f_spill[j - i1] -= fo;
          t_spill[j - i1] -= hb.aj[k] * nf;
        }
        ContactHistory& h = hist[ee];
        h.shear = Eigen::Vector3d(hb.sx[k], hb.sy[k], hb.sz[k]);
        h.damping_time = hb.h_time[k];
        h.tangential_stiffness = hb.h_kt[k];
        h.damping_force = hb.h_fd[k];
        entry_force[ee] = fo;
        if constexpr (kEnergy) {
          el += hb.el[k];
          di += hb.di[k];
        }
      }
      continue;
    }
    // The contact law per touching pair (several materials: with its pair constants).
    for (std::int64_t k = 0; k < cnt; ++k) {
      const std::int64_t ii = hb.i[k], ee = hb.e[k];
      const std::int32_t j = ent[ee].j;
      const double ri = r[ii], rj = r[j];
      const double dist = std::sqrt(hb.dist2[k]);
      ContactGeometry g;
      g.normal = Eigen::Vector3d(hb.dx[k], hb.dy[k], hb.dz[k]) * (1.0 / dist);
      g.overlap = hb.rsum[k] - dist;
      const Eigen::Vector3d arm_i = -(ri - 0.5 * g.overlap) * g.normal;
      const Eigen::Vector3d arm_j = (rj - 0.5 * g.overlap) * g.normal;
      g.velocity = (v[ii] + w[ii].cross(arm_i)) - (v[j] + w[j].cross(arm_j));
      g.sqrt_effective_radius = geom[ee][0];
      g.effective_radius = g.sqrt_effective_radius * g.sqrt_effective_radius;
      g.effective_mass = geom[ee][1];
      const PairConstants& p =
          kOneMaterial
              ? p0
              : pair[static_cast<std::size_t>(mat[ii]) * nmat + static_cast<std::size_t>(mat[j])];
      const ContactForce cf = contact_force<N, D, T>(p, g, hist[ee], dt);
      f[ii] += cf.force;
      tq[ii] += arm_i.cross(cf.force);
      if (j < i1) {
        f[j] -= cf.force;
        tq[j] -= arm_j.cross(cf.force);
      } else {
        f_spill[j - i1] -= cf.force;
        t_spill[j - i1] -= arm_j.cross(cf.force);
      }
      entry_force[ee] = cf.force;
      if constexpr (kEnergy) {
        el += cf.elastic_energy;
        di += cf.dissipated;
      }
    }
  }
  elastic += el;
  dissipated += di;
}

}  // namespace

void Engine::compute_forces() {
  Impl& m = *impl_;
  const auto n = static_cast<std::int64_t>(sphere_count());
  const int nt = m.team;
  PairLoopData d{sphere_x_.data(),
                 sphere_v_.data(),
                 sphere_w_.data(),
                 sphere_radius_.data(),
                 sphere_mass_.data(),
                 sphere_material_.data(),
                 m.nlist.offsets().data(),
                 m.nlist.entries().data(),
                 m.nlist.shifts().data(),
                 m.hist.data(),
                 m.entry_force.data(),
                 m.touching.data(),
                 m.pair_geom.data(),
                 pair_.data(),
                 materials_.size(),
                 dt_,
                 n};
  const bool energy = settings_.track_energy;
  const bool periodic = settings_.periodic.any();
  const bool one_material = materials_.size() == 1;

  // 1. Boundaries. One that searches by sphere range is prepared here and searched in
  //    the parallel region, each part for its own spheres. Any other runs its narrow
  //    phase here (one virtual call, serial: it may run its own parallel search); its
  //    contacts are sorted by key and split over the parts in the region.
  const SphereView view{sphere_x_, sphere_v_, sphere_radius_,
                        m.epoch,   m.skin,    m.need_build ? 0.0 : m.max_radius};
  m.by_range.resize(boundaries_.size());
  for (std::size_t b = 0; b < boundaries_.size(); ++b) {
    auto& bs = m.bstate[b];
    Boundary& bnd = *boundaries_[b];
    bs.parts.resize(static_cast<std::size_t>(nt));
    m.by_range[b] = bnd.finds_contacts_by_range() ? 1 : 0;
    if (m.by_range[b]) {
      bnd.prepare_contacts(view, 0.0, nt);
      continue;
    }
    bs.serial.clear();
    bnd.find_contacts(view, 0.0, bs.serial);
    drop_separated_and_sort(bs.serial);
    if (!bs.serial.empty() && (bs.serial.front().sphere < 0 || bs.serial.back().sphere >= n))
      throw std::runtime_error(fmt::format(
          "boundary '{}' reported sphere {} of {}", bnd.name(),
          bs.serial.front().sphere < 0 ? bs.serial.front().sphere : bs.serial.back().sphere, n));
  }
  const std::size_t nm = materials_.size();

  // 2. One parallel region: per part (fixed per list build, balanced by entries) the
  //    sphere-sphere contacts (each part zeroes and fills its own sphere range and its
  //    spill), then its spheres' boundary contacts.
  dispatch_contact_model(settings_.contact, [&](auto normal, auto damping, auto tangential) {
    using N = decltype(normal);
    using D = decltype(damping);
    using T = decltype(tangential);
    // Part t's contacts with boundary b: found here (by range) or taken from the
    // serial narrow phase; forces by the sphere-sphere kernel with R_b = m_b = infinity
    // (eqs (1)-(6)); histories matched by key with the last pass's contacts, whose parts
    // in order are sorted by key (a merge walk from sphere i0 on).
    auto boundary_part = [&](std::size_t b, int t, std::int64_t i0, std::int64_t i1) {
      auto& bs = m.bstate[b];
      auto& bp = bs.parts[static_cast<std::size_t>(t)];
      bp.found.clear();
      bp.error = nullptr;
      bp.apply_error = nullptr;
      try {
        if (m.by_range[b]) {
          Boundary& bnd = *boundaries_[b];
          bnd.find_contacts_in(view, 0.0, t, static_cast<std::int32_t>(i0),
                               static_cast<std::int32_t>(i1), bp.found);
          drop_separated_and_sort(bp.found);
          if (!bp.found.empty() && (bp.found.front().sphere < i0 || bp.found.back().sphere >= i1))
            throw std::runtime_error(fmt::format(
                "boundary '{}' reported sphere {} for the sphere range [{}, {})", bnd.name(),
                bp.found.front().sphere < i0 ? bp.found.front().sphere : bp.found.back().sphere, i0,
                i1));
        } else {
          auto by_sphere = [](const BoundaryContact& c, std::int64_t s) { return c.sphere < s; };
          const auto a = std::lower_bound(bs.serial.begin(), bs.serial.end(), i0, by_sphere);
          const auto e = std::lower_bound(a, bs.serial.end(), i1, by_sphere);
          bp.found.assign(a, e);
        }
      } catch (...) {
        bp.error = std::current_exception();
        bp.found.clear();
      }
      const std::size_t nb = bp.found.size();
      bp.hist.resize(nb);
      bp.force_on_boundary.resize(nb);
      bp.energy.resize(nb);
      const PairConstants* prow =
          pair_.data() + static_cast<std::size_t>(boundaries_[b]->material());
      const auto& last = bs.last;
      const std::size_t np = last.size();
      std::size_t p = static_cast<std::size_t>(
          std::upper_bound(bs.last_bounds.begin(), bs.last_bounds.end(), i0) -
          bs.last_bounds.begin());
      p = p > 0 ? p - 1 : 0;
      std::size_t o = 0;
      for (std::size_t k = 0; k < nb; ++k) {
        const BoundaryContact& c = bp.found[k];
        const BoundaryKey key{c.sphere, c.feature};
        while (p < np) {
          const auto& lf = last[p].found;
          if (o == lf.size()) {
            ++p;
            o = 0;
          } else if (BoundaryKey{lf[o].sphere, lf[o].feature} < key) {
            ++o;
          } else {
            break;
          }
        }
        ContactHistory h =
            p < np && BoundaryKey{last[p].found[o].sphere, last[p].found[o].feature} == key
                ? last[p].hist[o]
                : ContactHistory{};
        const auto i = static_cast<std::size_t>(c.sphere);
        ContactGeometry g;
        g.normal = c.normal;
        g.overlap = -c.gap;
        const Eigen::Vector3d arm = c.point - sphere_x_[i];
        g.velocity = sphere_v_[i] + sphere_w_[i].cross(arm) - c.velocity;
        g.effective_radius = sphere_radius_[i];
        g.sqrt_effective_radius = std::sqrt(sphere_radius_[i]);
        g.effective_mass = sphere_mass_[i];
        const PairConstants& pc = prow[static_cast<std::size_t>(sphere_material_[i]) * nm];
        const ContactForce cf = contact_force<N, D, T>(pc, g, h, dt_);
        bp.force_on_boundary[k] = -cf.force;
        bp.hist[k] = h;
        bp.energy[k] = {cf.elastic_energy, cf.dissipated, cf.force.dot(c.velocity)};
      }
    };
#pragma omp parallel num_threads(nt)
    {
      const int tn = omp_get_num_threads();
      for (int t = omp_get_thread_num(); t < nt; t += tn) {
        const auto tt = static_cast<std::size_t>(t);
        const std::int64_t i0 = m.part[tt], i1 = m.part[tt + 1];
        std::fill(sphere_f_.data() + i0, sphere_f_.data() + i1, Eigen::Vector3d::Zero());
        std::fill(sphere_t_.data() + i0, sphere_t_.data() + i1, Eigen::Vector3d::Zero());
        std::fill(m.tforce[tt].begin(), m.tforce[tt].end(), Eigen::Vector3d::Zero());
        std::fill(m.ttorque[tt].begin(), m.ttorque[tt].end(), Eigen::Vector3d::Zero());
        double& el = m.t_elastic[tt];
        double& di = m.t_dissipated[tt];
        el = 0.0;
        di = 0.0;
        Eigen::Vector3d* f = sphere_f_.data();
        Eigen::Vector3d* tq = sphere_t_.data();
        Eigen::Vector3d* fs = m.tforce[tt].data();
        Eigen::Vector3d* ts = m.ttorque[tt].data();
        auto run = [&](auto energy_c, auto periodic_c, auto one_c) {
          pair_loop<N, D, T, decltype(energy_c)::value, decltype(periodic_c)::value,
                    decltype(one_c)::value>(d, f, tq, fs, ts, i0, i1, el, di);
        };
        auto with_one = [&](auto e, auto per) {
          if (one_material)
            run(e, per, std::true_type{});
          else
            run(e, per, std::false_type{});
        };
        auto with_periodic = [&](auto e) {
          if (periodic)
            with_one(e, std::true_type{});
          else
            with_one(e, std::false_type{});
        };
        if (energy)
          with_periodic(std::true_type{});
        else
          with_periodic(std::false_type{});
        // The part's sphere-boundary contacts (same kernel with R_b = m_b = infinity),
        // histories matched with the last pass's by key.
        for (std::size_t b = 0; b < boundaries_.size(); ++b) boundary_part(b, t, i0, i1);
      }
      // 3. Sums onto the spheres, each part by its own thread after all contacts are
      //    done: per sphere, the spills of the parts before it in part order, then the
      //    boundary forces in boundary and contact order (the order of a serial sum:
      //    deterministic for a fixed thread count).
#pragma omp barrier
      bool failed = false;
      for (const auto& bs : m.bstate)
        for (const auto& bp : bs.parts) failed = failed || bp.error != nullptr;
      for (int t = omp_get_thread_num(); t < nt; t += tn) {
        const auto tt = static_cast<std::size_t>(t);
        const std::int64_t i0 = m.part[tt], i1 = m.part[tt + 1];
        for (int u = 0; u < t; ++u) {
          const auto uu = static_cast<std::size_t>(u);
          const std::int64_t base = m.part[uu + 1];
          const std::int64_t k0 = std::max<std::int64_t>(0, i0 - base);
          const std::int64_t k1 =
              std::min<std::int64_t>(static_cast<std::int64_t>(m.tforce[uu].size()), i1 - base);
          for (std::int64_t k = k0; k < k1; ++k) {
            sphere_f_[base + k] += m.tforce[uu][k];
            sphere_t_[base + k] += m.ttorque[uu][k];
          }
        }
        for (std::size_t b = 0; b < boundaries_.size(); ++b) {
          const auto& bp = m.bstate[b].parts[tt];
          for (std::size_t k = 0; k < bp.found.size(); ++k) {
            const auto i = static_cast<std::size_t>(bp.found[k].sphere);
            const Eigen::Vector3d f = -bp.force_on_boundary[k];
            sphere_f_[i] += f;
            sphere_t_[i] += (bp.found[k].point - sphere_x_[i]).cross(f);
          }
          // The reactions of a boundary that works by range, from the same thread
          // (its contacts stay in this thread's cache); unless a narrow phase failed.
          if (m.by_range[b] && !failed) {
            try {
              boundaries_[b]->apply_contact_forces_in(t, bp.found, bp.force_on_boundary);
            } catch (...) {
              m.bstate[b].parts[tt].apply_error = std::current_exception();
            }
          }
        }
      }
    }
  });

  // 4. Errors of the parts' narrow phases (then nothing was applied); energy partials
  //    in part, boundary and contact order; histories and the boundaries' reactions
  //    (finished, or one call per part with contacts, in part order).
  for (const auto& bs : m.bstate)
    for (const auto& bp : bs.parts) {
      if (bp.error) std::rethrow_exception(bp.error);
      if (bp.apply_error) std::rethrow_exception(bp.apply_error);
    }
  double elastic = 0.0, dissipated = 0.0;
  for (int t = 0; t < nt; ++t) {
    elastic += m.t_elastic[static_cast<std::size_t>(t)];
    dissipated += m.t_dissipated[static_cast<std::size_t>(t)];
  }
  double boundary_power = 0.0;
  for (std::size_t b = 0; b < boundaries_.size(); ++b) {
    auto& bs = m.bstate[b];
    if (energy)
      for (const auto& bp : bs.parts)
        for (const auto& en : bp.energy) {
          elastic += en[0];
          dissipated += en[1];
          boundary_power += en[2];
        }
    bs.last.swap(bs.parts);
    bs.last_bounds.assign(m.part.begin(), m.part.end());
    if (m.by_range[b]) {
      boundaries_[b]->finish_contact_forces();
    } else {
      for (const auto& bp : bs.last)
        if (!bp.found.empty()) boundaries_[b]->apply_contact_forces(bp.found, bp.force_on_boundary);
    }
  }
  if (m.parts_without_boundaries)
    for (const auto& bs : m.bstate)
      if (bs.contact_count() > 0) {
        compute_pair_geometry();
        break;
      }
  m.elastic = elastic;
  if (energy) {
    m.dissipated += dissipated;
    m.external_work += boundary_power * dt_;
  }
}

void Engine::step(std::int64_t nsteps) {
  if (nsteps < 0) throw std::invalid_argument("Engine::step: n must be >= 0");
  prepare();
  Impl& m = *impl_;
  const auto nc = static_cast<std::int64_t>(clump_count());
  const double dt = dt_, half = 0.5 * dt_;
  const Eigen::Vector3d gravity = settings_.gravity;
  const double alpha = settings_.local_damping;
  const bool energy = settings_.track_energy;
  if (m.need_build) {
    update_spheres();
    rebuild_neighbors();
  }
  if (nsteps == 0) return;
  const std::uint8_t* simple = m.clump_simple.data();
  const std::uint8_t* iso = m.clump_isotropic.data();
  const int team = m.team;
  m.t_work.assign(2 * static_cast<std::size_t>(team), 0.0);
  // One pass over the clumps per step (velocity Verlet / NO_SQUISH, DESIGN.md §3.5):
  //   finish step s-1 (clump resultants of its forces, gravity, loads, local damping;
  //   second half kick), then start step s (first half kick with the same resultant,
  //   drift, rotate, place the spheres, largest displacement since the list build).
  // Per clump the operations are those of two separate passes in the same order; fusing
  // them saves one parallel region (a synchronisation) per step. `finish` / `start`
  // select the halves (the first step only starts, the last one only finishes).
  auto clump_pass = [&](bool finish, bool start) {
    const bool have_bp = m.nlist.build_positions().size() == sphere_count();
    const auto* bpos = m.nlist.build_positions().data();
    double maxd2 = have_bp ? 0.0 : std::numeric_limits<double>::infinity();
    double* work = m.t_work.data();
#pragma omp parallel num_threads(team) reduction(max : maxd2)
    {
      double ext_work = 0.0, local_diss = 0.0;
#pragma omp for schedule(static) nowait
      for (std::int64_t c = 0; c < nc; ++c) {
        const auto s0 = static_cast<std::size_t>(clump_first_sphere_[c]);
        if (finish) {
          Eigen::Vector3d f, t;
          if (simple[c]) {
            f = sphere_f_[s0];
            t = sphere_t_[s0];
          } else {
            f.setZero();
            t.setZero();
            const auto nsph = static_cast<std::size_t>(clump_sphere_count_[c]);
            for (std::size_t k = s0; k < s0 + nsph; ++k) {
              f += sphere_f_[k];
              t += sphere_t_[k] + sphere_arm_[k].cross(sphere_f_[k]);
            }
          }
          f += clump_mass_[c] * gravity + clump_fext_[c];
          t += clump_text_[c];
          if (alpha > 0.0) {
            // Cundall local damping, per DOF, against the (half-step) velocity.
            auto sgn = [](double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); };
            for (int a = 0; a < 3; ++a) {
              const double fd = -alpha * std::abs(f[a]) * sgn(clump_v_[c][a]);
              const double td = -alpha * std::abs(t[a]) * sgn(clump_w_[c][a]);
              f[a] += fd;
              t[a] += td;
              local_diss -= (fd * clump_v_[c][a] * clump_mask_[c][a] +
                             (clump_lock_rotation_[c] ? 0.0 : td * clump_w_[c][a])) *
                            dt;
            }
          }
          clump_f_[c] = f;
          clump_t_[c] = t;
          clump_v_[c] += (half * m.clump_inv_mass[c]) * f.cwiseProduct(clump_mask_[c]);
          if (!clump_lock_rotation_[c]) {
            clump_l_[c] += half * t;
            // The end-of-step spin; when the next step starts in this pass, its rotor
            // step overwrites it before anything reads it, so it is skipped there.
            if (!start)
              clump_w_[c] = iso[c] ? Eigen::Vector3d(clump_l_[c] * m.clump_inv_inertia[c])
                                   : angular_velocity(clump_q_[c], clump_l_[c], clump_inertia_[c]);
          }
        }
        if (!start) continue;
        const Eigen::Vector3d mask = clump_mask_[c];
        const double hinv = half * m.clump_inv_mass[c];
        const Eigen::Vector3d v = clump_v_[c] + hinv * clump_f_[c].cwiseProduct(mask);
        const Eigen::Vector3d dx = dt * v;
        const Eigen::Vector3d x = clump_x_[c] + dx;
        clump_v_[c] = v;
        clump_x_[c] = x;
        if (energy) ext_work += clump_fext_[c].cwiseProduct(mask).dot(dx);
        Eigen::Vector3d w = clump_w_[c];
        if (!clump_lock_rotation_[c]) {
          const Eigen::Vector3d l = clump_l_[c] + half * clump_t_[c];
          clump_l_[c] = l;
          if (iso[c]) {
            // Isotropic body: omega = L / I; orientation by the Cayley map (second order).
            w = l * m.clump_inv_inertia[c];
            const Eigen::Vector3d h = (0.5 * dt) * w;
            const Eigen::Quaterniond& q = clump_q_[c];
            const double qw = q.w() - h.dot(q.vec());
            const Eigen::Vector3d qv = q.w() * h + q.vec() + h.cross(q.vec());
            // A one-sphere clump needs no orientation in this pass: its normalisation
            // (sqrt, divisions) is left to the tight loop below, where the independent
            // divisions pipeline; others need it now for their sphere arms. The
            // coefficients are stored one by one: a quaternion assembled on the stack
            // and copied as one 32-byte load stalled on store forwarding (a fifth of the
            // sphere pack's clump pass, perf).
            auto& qc = clump_q_[c].coeffs();  // x, y, z, w
            if (simple[c]) {
              qc[0] = qv.x();
              qc[1] = qv.y();
              qc[2] = qv.z();
              qc[3] = qw;
            } else {
              const double nq = std::sqrt(qw * qw + qv.squaredNorm());
              qc[0] = qv.x() / nq;
              qc[1] = qv.y() / nq;
              qc[2] = qv.z() / nq;
              qc[3] = qw / nq;
            }
          } else {
            w = free_rotor_step(clump_q_[c], l, clump_inertia_[c], dt);
          }
          clump_w_[c] = w;
        }
        if (simple[c]) {
          sphere_x_[s0] = x;
          sphere_v_[s0] = v;
          sphere_w_[s0] = w;
          if (have_bp) maxd2 = std::max(maxd2, (x - bpos[s0]).squaredNorm());
          continue;
        }
        const Eigen::Matrix3d rot = clump_q_[c].toRotationMatrix();
        const auto ns = static_cast<std::size_t>(clump_sphere_count_[c]);
        for (std::size_t k = s0; k < s0 + ns; ++k) {
          const Eigen::Vector3d arm = rot * sphere_local_[k];
          sphere_arm_[k] = arm;
          sphere_x_[k] = x + arm;
          sphere_v_[k] = v + w.cross(arm);
          sphere_w_[k] = w;
          if (have_bp) maxd2 = std::max(maxd2, (sphere_x_[k] - bpos[k]).squaredNorm());
        }
      }
      if (start) {
        // Same static schedule and trip count as above: each thread normalises the
        // quaternions it left, no synchronisation needed.
#pragma omp for schedule(static) nowait
        for (std::int64_t c = 0; c < nc; ++c)
          if (simple[c] && iso[c] && !clump_lock_rotation_[c]) clump_q_[c].normalize();
      }
      const auto tid = static_cast<std::size_t>(omp_get_thread_num());
      work[2 * tid] = ext_work;
      work[2 * tid + 1] = local_diss;
    }
    // Energy partials in thread order (deterministic for a fixed thread count).
    if (energy)
      for (int t = 0; t < team; ++t) {
        m.external_work += m.t_work[2 * static_cast<std::size_t>(t)];
        m.dissipated += m.t_work[2 * static_cast<std::size_t>(t) + 1];
        m.t_work[2 * static_cast<std::size_t>(t)] = 0.0;
        m.t_work[2 * static_cast<std::size_t>(t) + 1] = 0.0;
      }
    return maxd2;
  };
  for (std::int64_t s = 0; s < nsteps; ++s) {
    // 1. (Finish the last step and) half kick, drift, rotate, place the spheres.
    const double maxd2 = clump_pass(s > 0, true);
    if (s > 0) {
      for (auto& b : boundaries_) b->end_step(time_, dt);
    }
    // 2. Rebuild the neighbour lists when a sphere moved more than half the skin.
    if (maxd2 > 0.25 * m.skin * m.skin) rebuild_neighbors();
    ++m.steps_since_build;
    const double t_new = time_ + dt;
    for (auto& b : boundaries_) b->begin_step(t_new, dt);
    // 3. Forces at the new positions.
    compute_forces();
    time_ = t_new;
    ++step_;
  }
  // 4. Finish the last step: resultants and second half kick.
  clump_pass(true, false);
  for (auto& b : boundaries_) b->end_step(time_, dt);
}

ClumpState Engine::clump_state(int clump) const {
  check_clump(clump, clump_count(), "clump_state");
  const auto c = static_cast<std::size_t>(clump);
  return ClumpState{clump_x_[c], clump_q_[c], clump_v_[c],    clump_w_[c],       clump_l_[c],
                    clump_f_[c], clump_t_[c], clump_mass_[c], clump_template_[c]};
}

Energies Engine::energies() const {
  Energies e;
  for (std::size_t c = 0; c < clump_count(); ++c) {
    e.kinetic_translational += 0.5 * clump_mass_[c] * clump_v_[c].squaredNorm();
    e.kinetic_rotational += 0.5 * clump_w_[c].dot(clump_l_[c]);
    e.gravitational -= clump_mass_[c] * settings_.gravity.dot(clump_x_[c]);
  }
  e.elastic = impl_->elastic;
  e.dissipated = impl_->dissipated;
  e.external_work = impl_->external_work;
  return e;
}

std::vector<ContactRecord> Engine::contacts() const {
  std::vector<ContactRecord> out;
  const Impl& m = *impl_;
  const auto off = m.nlist.offsets();
  const auto ent = m.nlist.entries();
  if (off.size() == sphere_count() + 1 && m.touching.size() == ent.size()) {
    for (std::size_t i = 0; i < sphere_count(); ++i)
      for (auto e = off[i]; e < off[i + 1]; ++e) {
        if (!m.touching[static_cast<std::size_t>(e)]) continue;
        const auto j = static_cast<std::size_t>(ent[e].j);
        const Eigen::Vector3d dx = sphere_x_[i] - (sphere_x_[j] + m.nlist.shift(ent[e].image));
        const double dist = dx.norm();
        ContactRecord r;
        r.sphere_a = static_cast<std::int32_t>(i);
        r.sphere_b = static_cast<std::int32_t>(j);
        r.normal = dx / dist;
        r.overlap = sphere_radius_[i] + sphere_radius_[j] - dist;
        r.point = sphere_x_[i] - (sphere_radius_[i] - 0.5 * r.overlap) * r.normal;
        r.force = m.entry_force[static_cast<std::size_t>(e)];
        out.push_back(r);
      }
  }
  for (std::size_t b = 0; b < m.bstate.size(); ++b) {
    const auto& bs = m.bstate[b];
    for (const auto& bp : bs.last)
      for (std::size_t k = 0; k < bp.found.size(); ++k) {
        ContactRecord r;
        r.sphere_a = bp.found[k].sphere;
        r.boundary = static_cast<std::int32_t>(b);
        r.point = bp.found[k].point;
        r.normal = bp.found[k].normal;
        r.overlap = -bp.found[k].gap;
        r.force = -bp.force_on_boundary[k];
        out.push_back(r);
      }
  }
  return out;
}

double Engine::coordination_number() const {
  if (clump_count() == 0) return 0.0;
  std::size_t pairs = 0, walls = 0;
  for (auto t : impl_->touching) pairs += t;
  for (const auto& bs : impl_->bstate) walls += bs.contact_count();
  return static_cast<double>(2 * pairs + walls) / static_cast<double>(clump_count());
}

NeighborStats Engine::neighbor_stats() const {
  NeighborStats s;
  s.builds = impl_->nlist.builds();
  s.skin = impl_->skin > 0.0 ? impl_->skin : settings_.skin;
  s.pairs = impl_->nlist.entries().size();
  s.mean_neighbors =
      sphere_count() ? static_cast<double>(s.pairs) / static_cast<double>(sphere_count()) : 0.0;
  s.steps_since_build = impl_->steps_since_build;
  return s;
}

void Engine::evaluate_contact_forces() {
  prepare();
  if (impl_->need_build) {
    update_spheres();
    rebuild_neighbors();
  }
  compute_forces();
}

namespace {
template <class T>
std::size_t bytes(const std::vector<T>& v) {
  return v.capacity() * sizeof(T);
}
}  // namespace

std::size_t Engine::memory_bytes() const {
  const Impl& m = *impl_;
  std::size_t b = bytes(clump_x_) + bytes(clump_v_) + bytes(clump_l_) + bytes(clump_w_) +
                  bytes(clump_f_) + bytes(clump_t_) + bytes(clump_q_) + bytes(clump_inertia_) +
                  bytes(clump_fext_) + bytes(clump_text_) + bytes(clump_mask_) +
                  bytes(clump_mass_) + bytes(clump_template_) + bytes(clump_first_sphere_) +
                  bytes(clump_sphere_count_) + bytes(clump_lock_rotation_) +
                  bytes(m.clump_isotropic) + bytes(m.clump_simple) + bytes(m.clump_inv_mass) +
                  bytes(m.clump_inv_inertia);
  b += bytes(sphere_x_) + bytes(sphere_v_) + bytes(sphere_w_) + bytes(sphere_local_) +
       bytes(sphere_arm_) + bytes(sphere_f_) + bytes(sphere_t_) + bytes(sphere_radius_) +
       bytes(sphere_mass_) + bytes(sphere_clump_) + bytes(sphere_material_);
  b += m.nlist.offsets().size() * sizeof(std::int64_t) +
       m.nlist.entries().size() * sizeof(NeighborList::Entry) +
       m.nlist.build_positions().size() * sizeof(Eigen::Vector3d) +
       2 * sphere_count() * sizeof(std::int32_t);
  b += bytes(m.hist) + bytes(m.entry_force) + bytes(m.touching) + bytes(m.pair_geom);
  for (const auto& v : m.tforce) b += bytes(v);
  for (const auto& v : m.ttorque) b += bytes(v);
  for (const auto& bs : m.bstate)
    for (const auto* parts : {&bs.parts, &bs.last})
      for (const auto& bp : *parts)
        b += bytes(bp.found) + bytes(bp.hist) + bytes(bp.force_on_boundary) + bytes(bp.energy);
  return b;
}

void Engine::save(std::ostream& out) const {
  const Impl& m = *impl_;
  write_pod(out, kMagic);
  write_pod(out, static_cast<std::uint64_t>(clump_count()));
  write_pod(out, static_cast<std::uint64_t>(sphere_count()));
  write_pod(out, static_cast<std::uint64_t>(boundaries_.size()));
  write_pod(out, time_);
  write_pod(out, step_);
  write_pod(out, dt_);
  write_pod(out, m.skin);
  write_pod(out, m.elastic);
  write_pod(out, m.dissipated);
  write_pod(out, m.external_work);
  write_pod(out, m.steps_since_build);
  write_pod(out, static_cast<std::uint8_t>(m.need_build));
  write_vec(out, clump_x_);
  write_vec(out, clump_v_);
  write_vec(out, clump_l_);
  write_vec(out, clump_w_);
  write_vec(out, clump_f_);
  write_vec(out, clump_t_);
  write_vec(out, clump_q_);
  write_vec(out, clump_fext_);
  write_vec(out, clump_text_);
  write_vec(out, clump_mask_);
  write_vec(out, clump_lock_rotation_);
  write_vec(out, sphere_x_);
  write_vec(out, sphere_v_);
  write_vec(out, sphere_w_);
  write_vec(out, sphere_arm_);
  const std::vector<std::int64_t> off(m.nlist.offsets().begin(), m.nlist.offsets().end());
  const std::vector<NeighborList::Entry> ent(m.nlist.entries().begin(), m.nlist.entries().end());
  const std::vector<Eigen::Vector3d> bp(m.nlist.build_positions().begin(),
                                        m.nlist.build_positions().end());
  write_vec(out, off);
  write_vec(out, ent);
  write_vec(out, bp);
  write_pod(out, m.nlist.builds());
  write_pod(out, m.nlist.skin());
  write_vec(out, m.hist);
  write_vec(out, m.entry_force);
  write_vec(out, m.touching);
  write_vec(out, m.part);
  write_pod(out, static_cast<std::uint8_t>(m.parts_without_boundaries));
  for (std::size_t b = 0; b < boundaries_.size(); ++b) {
    const auto& bs = m.bstate[b];
    // The last pass's contacts of all parts in part order (sorted by key), as one list.
    std::vector<BoundaryContact> found;
    std::vector<BoundaryKey> keys;
    std::vector<ContactHistory> hist;
    std::vector<Eigen::Vector3d> force;
    for (const auto& bp : bs.last) {
      found.insert(found.end(), bp.found.begin(), bp.found.end());
      for (const auto& c : bp.found) keys.push_back({c.sphere, c.feature});
      hist.insert(hist.end(), bp.hist.begin(), bp.hist.end());
      force.insert(force.end(), bp.force_on_boundary.begin(), bp.force_on_boundary.end());
    }
    // Both structs have padding after their int32 sphere index (the static
    // asserts: a new member must be added to the lists).
    static_assert(sizeof(BoundaryContact) == 8 + 8 + 3 * sizeof(Eigen::Vector3d) + 8);
    static_assert(sizeof(BoundaryKey) == 16);
    write_vec_zero_padded(out, found, &BoundaryContact::sphere, &BoundaryContact::feature,
                          &BoundaryContact::point, &BoundaryContact::normal, &BoundaryContact::gap,
                          &BoundaryContact::velocity);
    write_vec_zero_padded(out, keys, &BoundaryKey::sphere, &BoundaryKey::feature);
    write_vec(out, hist);
    write_vec(out, force);
    boundaries_[b]->save_state(out);
  }
  write_pod(out, kMagic);
  if (!out) throw std::runtime_error("Engine::save: write failed");
}

void Engine::load(std::istream& in) {
  Impl& m = *impl_;
  std::uint64_t magic = 0, nc = 0, ns = 0, nb = 0;
  read_pod(in, magic);
  if (!in || (magic != kMagic && magic != kMagicV1))
    throw std::runtime_error("Engine::load: not a trackbed DEM state (bad magic)");
  const bool v1 = magic == kMagicV1;
  read_pod(in, nc);
  read_pod(in, ns);
  read_pod(in, nb);
  if (nc != clump_count() || ns != sphere_count() || nb != boundaries_.size())
    throw std::runtime_error(
        fmt::format("Engine::load: the state has {} clumps, {} spheres, {} boundaries; this engine "
                    "has {}, {}, {}. "
                    "Set the engine up identically before load()",
                    nc, ns, nb, clump_count(), sphere_count(), boundaries_.size()));
  prepare();
  std::uint8_t need_build = 0;
  read_pod(in, time_);
  read_pod(in, step_);
  read_pod(in, dt_);
  read_pod(in, m.skin);
  read_pod(in, m.elastic);
  read_pod(in, m.dissipated);
  read_pod(in, m.external_work);
  read_pod(in, m.steps_since_build);
  read_pod(in, need_build);
  m.need_build = need_build != 0;
  read_vec_expect(in, clump_x_, nc, "clump positions");
  read_vec_expect(in, clump_v_, nc, "clump velocities");
  read_vec_expect(in, clump_l_, nc, "clump angular momenta");
  read_vec_expect(in, clump_w_, nc, "clump spins");
  read_vec_expect(in, clump_f_, nc, "clump forces");
  read_vec_expect(in, clump_t_, nc, "clump torques");
  read_vec_expect(in, clump_q_, nc, "clump orientations");
  read_vec_expect(in, clump_fext_, nc, "clump external forces");
  read_vec_expect(in, clump_text_, nc, "clump external moments");
  read_vec_expect(in, clump_mask_, nc, "clump masks");
  read_vec_expect(in, clump_lock_rotation_, nc, "clump rotation locks");
  read_vec_expect(in, sphere_x_, ns, "sphere positions");
  read_vec_expect(in, sphere_v_, ns, "sphere velocities");
  read_vec_expect(in, sphere_w_, ns, "sphere spins");
  read_vec_expect(in, sphere_arm_, ns, "sphere arms");
  std::vector<std::int64_t> off;
  std::vector<NeighborList::Entry> ent;
  std::vector<Eigen::Vector3d> bp;
  std::int64_t builds = 0;
  double skin = 0.0;
  read_vec(in, off, "neighbour offsets");
  read_vec(in, ent, "neighbour entries");
  read_vec(in, bp, "neighbour build positions");
  read_pod(in, builds);
  read_pod(in, skin);
  read_vec_expect(in, m.hist, ent.size(), "contact histories");
  read_vec_expect(in, m.entry_force, ent.size(), "contact forces");
  read_vec_expect(in, m.touching, ent.size(), "contact flags");
  std::vector<std::int64_t> parts;  // v1 states have none: parts from the cost model
  std::uint8_t parts_without_boundaries = 0;
  if (!v1) {
    read_vec(in, parts, "force-pass parts");
    read_pod(in, parts_without_boundaries);
  }
  m.nlist.assign(std::move(off), std::move(ent), std::move(bp), builds, skin, settings_.periodic);
  // A fresh epoch: boundaries must not keep candidate lists of the state before load().
  m.epoch = next_epoch();
  m.max_radius = sphere_radius_.empty()
                     ? 0.0
                     : *std::max_element(sphere_radius_.begin(), sphere_radius_.end());
  for (std::size_t b = 0; b < boundaries_.size(); ++b) {
    auto& bs = m.bstate[b];
    // One part over all spheres: the history merge works with any split.
    bs.last.assign(1, {});
    auto& bp = bs.last[0];
    std::vector<BoundaryKey> keys;
    read_vec(in, bp.found, "boundary contacts");
    read_vec_expect(in, keys, bp.found.size(), "boundary keys");
    read_vec_expect(in, bp.hist, bp.found.size(), "boundary histories");
    read_vec_expect(in, bp.force_on_boundary, bp.found.size(), "boundary forces");
    for (std::size_t k = 0; k < keys.size(); ++k)
      if (!(keys[k] == BoundaryKey{bp.found[k].sphere, bp.found[k].feature}))
        throw std::runtime_error(fmt::format(
            "Engine::load: boundary {} contact {} has key (sphere {}, feature {}) but the state "
            "keys it as (sphere {}, feature {}); the state file is corrupt",
            b, k, bp.found[k].sphere, bp.found[k].feature, keys[k].sphere, keys[k].feature));
    bs.last_bounds = {0, static_cast<std::int64_t>(ns)};
    boundaries_[b]->load_state(in);
  }
  read_pod(in, magic);
  if (!in || magic != (v1 ? kMagicV1 : kMagic))
    throw std::runtime_error("Engine::load: truncated state (no end marker)");
  // After the boundary states: a state without parts weighs the loaded contacts.
  compute_pair_geometry(v1 ? nullptr : &parts);
  // Whether the saved parts still wait for their first boundary contacts (else a
  // continuation would balance them at another step than the saving run).
  if (!v1) m.parts_without_boundaries = parts_without_boundaries != 0;
}

}  // namespace trackbed::granular
