// Engine state exchange for a domain decomposition (clump_motion.hpp): a clump's exact
// integrator state and the contact histories, out of one engine and into another.
#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include <fmt/format.h>

#include "engine_impl.hpp"
#include "trackbed/granular/engine.hpp"

namespace trackbed::granular {

using detail::BoundaryKey;
using detail::check_clump;

ClumpMotion Engine::clump_motion(int clump) const {
  check_clump(clump, clump_count(), "clump_motion");
  const auto c = static_cast<std::size_t>(clump);
  return {clump_x_[c], clump_q_[c], clump_v_[c], clump_l_[c],
          clump_w_[c], clump_f_[c], clump_t_[c]};
}

void Engine::set_clump_motion(int clump, const ClumpMotion& s) {
  check_clump(clump, clump_count(), "set_clump_motion");
  const auto c = static_cast<std::size_t>(clump);
  clump_x_[c] = s.position;
  clump_q_[c] = s.orientation;
  clump_v_[c] = s.velocity;
  clump_l_[c] = s.angular_momentum;
  clump_w_[c] = s.angular_velocity;
  clump_f_[c] = s.force;
  clump_t_[c] = s.torque;
  // The spheres as update_spheres() places them (the next step's first pass places
  // them again from the state just set; this keeps queries and list builds in between
  // consistent).
  const auto s0 = static_cast<std::size_t>(clump_first_sphere_[c]);
  const auto ns = static_cast<std::size_t>(clump_sphere_count_[c]);
  if (ns == 1 && sphere_local_[s0].squaredNorm() == 0.0) {
    sphere_x_[s0] = s.position;
    sphere_v_[s0] = s.velocity;
    sphere_w_[s0] = s.angular_velocity;
    return;
  }
  const Eigen::Matrix3d rot = clump_q_[c].toRotationMatrix();
  for (std::size_t k = s0; k < s0 + ns; ++k) {
    const Eigen::Vector3d arm = rot * sphere_local_[k];
    sphere_arm_[k] = arm;
    sphere_x_[k] = s.position + arm;
    sphere_v_[k] = s.velocity + s.angular_velocity.cross(arm);
    sphere_w_[k] = s.angular_velocity;
  }
}

void Engine::set_clock(double time, std::int64_t step) {
  time_ = time;
  step_ = step;
}

std::vector<PairContactHistory> Engine::pair_histories() const {
  std::vector<PairContactHistory> out;
  const Impl& m = *impl_;
  const auto off = m.nlist.offsets();
  const auto ent = m.nlist.entries();
  if (off.size() != sphere_count() + 1 || m.touching.size() != ent.size()) return out;
  for (std::size_t i = 0; i < sphere_count(); ++i)
    for (auto e = off[i]; e < off[i + 1]; ++e) {
      const auto ee = static_cast<std::size_t>(e);
      if (!m.touching[ee]) continue;
      out.push_back({static_cast<std::int32_t>(i), ent[ee].j, m.hist[ee], m.entry_force[ee]});
    }
  return out;
}

std::vector<BoundaryContactHistory> Engine::boundary_histories() const {
  std::vector<BoundaryContactHistory> out;
  const Impl& m = *impl_;
  for (std::size_t b = 0; b < m.bstate.size(); ++b)
    for (const auto& bp : m.bstate[b].last)
      for (std::size_t k = 0; k < bp.found.size(); ++k)
        out.push_back(
            {static_cast<std::int32_t>(b), bp.found[k], bp.hist[k], bp.force_on_boundary[k]});
  return out;
}

void Engine::set_contact_histories(std::span<const PairContactHistory> pairs,
                                   std::span<const BoundaryContactHistory> boundaries) {
  prepare();
  Impl& m = *impl_;
  if (m.need_build) {
    update_spheres();
    rebuild_neighbors();
  }
  const auto off = m.nlist.offsets();
  const auto ent = m.nlist.entries();
  const auto n = static_cast<std::int64_t>(sphere_count());
  // Every record is checked before anything is changed (a refused call leaves the
  // engine as it was).
  std::vector<std::size_t> entry(pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    const auto& p = pairs[k];
    if (!(p.sphere_a >= 0 && p.sphere_a < p.sphere_b && p.sphere_b < n))
      throw std::invalid_argument(fmt::format(
          "Engine::set_contact_histories: pair record {} names spheres ({}, {}); they must satisfy "
          "0 <= sphere_a < sphere_b < {} (the sphere count)",
          k, p.sphere_a, p.sphere_b, n));
    const auto a = static_cast<std::size_t>(p.sphere_a);
    const auto* first = ent.data() + off[a];
    const auto* last = ent.data() + off[a + 1];
    const auto* it =
        std::find_if(first, last, [&](const NeighborList::Entry& x) { return x.j == p.sphere_b; });
    if (it == last)
      throw std::invalid_argument(fmt::format(
          "Engine::set_contact_histories: pair record {} (spheres {}, {}) is not in the neighbour "
          "list: the spheres are farther apart than r_a + r_b + skin; pass only touching pairs",
          k, p.sphere_a, p.sphere_b));
    entry[k] = static_cast<std::size_t>(it - ent.data());
  }
  const auto nb = boundaries_.size();
  std::vector<std::vector<const BoundaryContactHistory*>> by_boundary(nb);
  for (std::size_t k = 0; k < boundaries.size(); ++k) {
    const auto& h = boundaries[k];
    if (h.boundary < 0 || static_cast<std::size_t>(h.boundary) >= nb || h.contact.sphere < 0 ||
        h.contact.sphere >= n)
      throw std::invalid_argument(fmt::format(
          "Engine::set_contact_histories: boundary record {} names boundary {} and sphere {}; "
          "there are {} boundaries and {} spheres",
          k, h.boundary, h.contact.sphere, nb, n));
    by_boundary[static_cast<std::size_t>(h.boundary)].push_back(&h);
  }
  std::fill(m.touching.begin(), m.touching.end(), std::uint8_t{0});
  std::fill(m.hist.begin(), m.hist.end(), ContactHistory{});
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    m.hist[entry[k]] = pairs[k].history;
    m.entry_force[entry[k]] = pairs[k].force;
    m.touching[entry[k]] = 1;
  }
  // One part over all spheres, sorted by key: the force pass's history merge works
  // with any split (as after load()).
  for (std::size_t b = 0; b < nb; ++b) {
    auto& list = by_boundary[b];
    std::stable_sort(list.begin(), list.end(), [](const auto* x, const auto* y) {
      return BoundaryKey{x->contact.sphere, x->contact.feature} <
             BoundaryKey{y->contact.sphere, y->contact.feature};
    });
    auto& bs = m.bstate[b];
    bs.last.assign(1, {});
    auto& bp = bs.last[0];
    for (const auto* h : list) {
      bp.found.push_back(h->contact);
      bp.hist.push_back(h->history);
      bp.force_on_boundary.push_back(h->force_on_boundary);
      bp.energy.push_back({0.0, 0.0, 0.0});
    }
    bs.last_bounds = {0, n};
  }
}

}  // namespace trackbed::granular
