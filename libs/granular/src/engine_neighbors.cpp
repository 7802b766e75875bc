// Engine neighbour lists: rebuilds, history carry-over, pair geometry, parts, sphere placement.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <vector>

#include "engine_impl.hpp"
#include "trackbed/granular/engine.hpp"

namespace trackbed::granular {

namespace detail {
// Process-wide source of fresh neighbour-list epochs (SphereView::epoch).
std::int64_t next_epoch() {
  static std::atomic<std::int64_t> counter{0};
  return ++counter;
}
}  // namespace detail

using detail::next_epoch;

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
}  // namespace trackbed::granular
