// Engine state I/O: save() and load() of the bit-exact DEM state (raw bytes:
// trackbed/core/binary_io.hpp).
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <istream>
#include <ostream>
#include <stdexcept>
#include <vector>

#include <fmt/format.h>

#include "engine_impl.hpp"
#include "trackbed/core/binary_io.hpp"
#include "trackbed/granular/engine.hpp"

namespace trackbed::granular {

using detail::BoundaryKey;
using detail::next_epoch;

namespace {

constexpr std::uint64_t kMagic = 0x74726b6264656d32ULL;    // "trkbdem2": v1 + the force-pass parts
constexpr std::uint64_t kMagicV1 = 0x74726b6264656d31ULL;  // "trkbdem1": refused by load()

using core::read_raw;
using core::read_raw_array;
using core::write_counted;
using core::write_raw;
using core::write_raw_array;

/// write_counted for a struct with padding: each element's `members` are copied
/// into zeroed bytes, so that the padding (indeterminate in memory) is written
/// as zeros and a state's bytes depend on the state alone (a resumed run's
/// checkpoint equals an uninterrupted run's byte for byte). Read back with
/// read_vec; `members` must name every member of T.
template <class T, class... M>
void write_vec_zero_padded(std::ostream& out, const std::vector<T>& v, M T::*... members) {
  write_raw(out, static_cast<std::uint64_t>(v.size()));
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
  write_raw_array(out, bytes.data(), bytes.size());
}
template <class T>
void read_vec(std::istream& in, std::vector<T>& v, const char* what) {
  std::uint64_t n = 0;
  read_raw(in, n);
  if (!in || n > (std::uint64_t{1} << 40))
    throw std::runtime_error(fmt::format("Engine::load: corrupt or truncated state at '{}'", what));
  v.resize(n);
  read_raw_array(in, v.data(), v.size());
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

}  // namespace

void Engine::save(std::ostream& out) const {
  const Impl& m = *impl_;
  write_raw(out, kMagic);
  write_raw(out, static_cast<std::uint64_t>(clump_count()));
  write_raw(out, static_cast<std::uint64_t>(sphere_count()));
  write_raw(out, static_cast<std::uint64_t>(boundaries_.size()));
  write_raw(out, time_);
  write_raw(out, step_);
  write_raw(out, dt_);
  write_raw(out, m.skin);
  write_raw(out, m.elastic);
  write_raw(out, m.dissipated);
  write_raw(out, m.external_work);
  write_raw(out, m.steps_since_build);
  write_raw(out, static_cast<std::uint8_t>(m.need_build));
  write_counted(out, clump_x_);
  write_counted(out, clump_v_);
  write_counted(out, clump_l_);
  write_counted(out, clump_w_);
  write_counted(out, clump_f_);
  write_counted(out, clump_t_);
  write_counted(out, clump_q_);
  write_counted(out, clump_fext_);
  write_counted(out, clump_text_);
  write_counted(out, clump_mask_);
  write_counted(out, clump_lock_rotation_);
  write_counted(out, sphere_x_);
  write_counted(out, sphere_v_);
  write_counted(out, sphere_w_);
  write_counted(out, sphere_arm_);
  const std::vector<std::int64_t> off(m.nlist.offsets().begin(), m.nlist.offsets().end());
  const std::vector<NeighborList::Entry> ent(m.nlist.entries().begin(), m.nlist.entries().end());
  const std::vector<Eigen::Vector3d> bp(m.nlist.build_positions().begin(),
                                        m.nlist.build_positions().end());
  write_counted(out, off);
  write_counted(out, ent);
  write_counted(out, bp);
  write_raw(out, m.nlist.builds());
  write_raw(out, m.nlist.skin());
  write_counted(out, m.hist);
  write_counted(out, m.entry_force);
  write_counted(out, m.touching);
  write_counted(out, m.part);
  write_raw(out, static_cast<std::uint8_t>(m.parts_without_boundaries));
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
    write_counted(out, hist);
    write_counted(out, force);
    boundaries_[b]->save_state(out);
  }
  write_raw(out, kMagic);
  if (!out) throw std::runtime_error("Engine::save: write failed");
}

void Engine::load(std::istream& in) {
  Impl& m = *impl_;
  std::uint64_t magic = 0, nc = 0, ns = 0, nb = 0;
  read_raw(in, magic);
  if (in && magic == kMagicV1)
    throw std::runtime_error(
        "Engine::load: a DEM state of an older trackbed (format trkbdem1, without the force-pass "
        "parts), which this one no longer reads; rerun without --resume");
  if (!in || magic != kMagic)
    throw std::runtime_error("Engine::load: not a trackbed DEM state (bad magic)");
  read_raw(in, nc);
  read_raw(in, ns);
  read_raw(in, nb);
  if (nc != clump_count() || ns != sphere_count() || nb != boundaries_.size())
    throw std::runtime_error(
        fmt::format("Engine::load: the state has {} clumps, {} spheres, {} boundaries; this engine "
                    "has {}, {}, {}. "
                    "Set the engine up identically before load()",
                    nc, ns, nb, clump_count(), sphere_count(), boundaries_.size()));
  prepare();
  std::uint8_t need_build = 0;
  read_raw(in, time_);
  read_raw(in, step_);
  read_raw(in, dt_);
  read_raw(in, m.skin);
  read_raw(in, m.elastic);
  read_raw(in, m.dissipated);
  read_raw(in, m.external_work);
  read_raw(in, m.steps_since_build);
  read_raw(in, need_build);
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
  read_raw(in, builds);
  read_raw(in, skin);
  read_vec_expect(in, m.hist, ent.size(), "contact histories");
  read_vec_expect(in, m.entry_force, ent.size(), "contact forces");
  read_vec_expect(in, m.touching, ent.size(), "contact flags");
  std::vector<std::int64_t> parts;
  std::uint8_t parts_without_boundaries = 0;
  read_vec(in, parts, "force-pass parts");
  read_raw(in, parts_without_boundaries);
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
  read_raw(in, magic);
  if (!in || magic != kMagic)
    throw std::runtime_error("Engine::load: truncated state (no end marker)");
  // After the boundary states (the saved parts, not ones weighed from the loaded contacts).
  compute_pair_geometry(&parts);
  // Whether the saved parts still wait for their first boundary contacts (else a
  // continuation would balance them at another step than the saving run).
  m.parts_without_boundaries = parts_without_boundaries != 0;
}

}  // namespace trackbed::granular
