// Engine queries: clump state, energies, contacts, coordination, list stats, memory.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine_impl.hpp"
#include "trackbed/granular/engine.hpp"

namespace trackbed::granular {

using detail::check_clump;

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

const StepTimings& Engine::step_timings() const { return impl_->timings; }

void Engine::reset_step_timings() { impl_->timings = StepTimings{}; }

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

}  // namespace trackbed::granular
