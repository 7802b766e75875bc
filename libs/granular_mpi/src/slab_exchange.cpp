// SlabEngine's per-step communication: the step loop, the ghost refresh, the
// migration test, and the gathers of the state and the contacts.
#include <algorithm>
#include <stdexcept>
#include <tuple>
#include <vector>

#include "rank_boundary.hpp"
#include "trackbed/granular_mpi/slab_engine.hpp"
#include "wire.hpp"

namespace trackbed::granular_mpi {

using granular::ClumpMotion;

void SlabEngine::step(std::int64_t n) {
  if (n < 0) throw std::invalid_argument("SlabEngine::step: n must be >= 0");
  prepare();
  for (std::int64_t s = 0; s < n; ++s) {
    // One step at a time: the ghosts must be their owners' exact state before the
    // next force pass (Engine::step(n) would fuse the finish of one step with the
    // start of the next; step(1) n times gives the same numbers, engine.hpp).
    double t0 = MPI_Wtime();
    const double sums0 = reactions_->seconds;
    local_->step(1);
    double t1 = MPI_Wtime();
    const double sums = reactions_->seconds - sums0;  // the reactions' all-gather, inside
    timings_.local_steps += t1 - t0 - sums;
    timings_.boundary_sums += sums;
    refresh_ghosts();
    t0 = MPI_Wtime();
    timings_.ghost_refresh += t0 - t1;
    const bool due = migration_due();
    t1 = MPI_Wtime();
    timings_.migration_test += t1 - t0;
    if (due) {
      migrate();
      timings_.migrations += MPI_Wtime() - t1;
    }
  }
}

void SlabEngine::refresh_ghosts() {
  // Owners send the state of their clumps ghosted on each peer, in ascending global
  // id; each side knows both lists (from the replicated state of the last migration).
  constexpr int kTag = 2201;
  std::vector<MPI_Request> req;
  for (int q = 0; q < ranks_; ++q) {
    const auto qq = static_cast<std::size_t>(q);
    if (!recv_[qq].empty()) {
      recv_buf_[qq].resize(recv_[qq].size() * detail::kMotionDoubles);
      req.emplace_back();
      MPI_Irecv(recv_buf_[qq].data(), static_cast<int>(recv_buf_[qq].size()), MPI_DOUBLE, q, kTag,
                comm_, &req.back());
    }
  }
  for (int q = 0; q < ranks_; ++q) {
    const auto qq = static_cast<std::size_t>(q);
    if (send_[qq].empty()) continue;
    auto& buf = send_buf_[qq];
    buf.resize(send_[qq].size() * detail::kMotionDoubles);
    for (std::size_t k = 0; k < send_[qq].size(); ++k)
      detail::pack_motion(local_->clump_motion(send_[qq][k]),
                          buf.data() + k * detail::kMotionDoubles);
    req.emplace_back();
    MPI_Isend(buf.data(), static_cast<int>(buf.size()), MPI_DOUBLE, q, kTag, comm_, &req.back());
  }
  MPI_Waitall(static_cast<int>(req.size()), req.data(), MPI_STATUSES_IGNORE);
  for (int q = 0; q < ranks_; ++q) {
    const auto qq = static_cast<std::size_t>(q);
    for (std::size_t k = 0; k < recv_[qq].size(); ++k)
      local_->set_clump_motion(
          recv_[qq][k], detail::unpack_motion(recv_buf_[qq].data() + k * detail::kMotionDoubles));
  }
}

bool SlabEngine::migration_due() const {
  // Some owned centre moved more than s_m / 2 since the last migration: the ghost sets
  // no longer certify that every partner within 2 r_max is local (slab_partition.hpp).
  const auto x = local_->clump_positions();
  const double limit = 0.25 * migration_skin_ * migration_skin_;
  int due = 0;
  for (std::size_t k = 0; k < owned_local_.size() && !due; ++k)
    due = (x[static_cast<std::size_t>(owned_local_[k])] - anchor_[k]).squaredNorm() > limit ? 1 : 0;
  int any = 0;
  MPI_Allreduce(&due, &any, 1, MPI_INT, MPI_LOR, comm_);
  return any != 0;
}

std::vector<ClumpMotion> SlabEngine::gather_motion() const {
  if (!local_) throw std::logic_error("SlabEngine::gather_motion: no step taken yet");
  std::vector<detail::MotionWire> mine(owned_local_.size());
  for (std::size_t k = 0; k < owned_local_.size(); ++k) {
    const auto l = owned_local_[k];
    mine[k].clump = local_ids_[static_cast<std::size_t>(l)];
    detail::pack_motion(local_->clump_motion(l), mine[k].d);
  }
  const auto all = detail::all_gather(comm_, mine);
  if (all.size() != clumps_.size())
    throw std::logic_error("SlabEngine::gather_motion: the ranks own a wrong number of clumps");
  std::vector<ClumpMotion> out(clumps_.size());
  for (const auto& w : all) out[static_cast<std::size_t>(w.clump)] = detail::unpack_motion(w.d);
  return out;
}

std::vector<GlobalContact> SlabEngine::gather_contacts() const {
  if (!local_) throw std::logic_error("SlabEngine::gather_contacts: no step taken yet");
  const auto sphere_clump = local_->sphere_clumps();
  std::vector<detail::ContactWire> mine;
  for (const auto& c : local_->contacts()) {
    const auto lc = static_cast<std::size_t>(sphere_clump[static_cast<std::size_t>(c.sphere_a)]);
    if (owner_[static_cast<std::size_t>(local_ids_[lc])] != rank_) continue;
    mine.push_back(
        {local_sphere_global_[static_cast<std::size_t>(c.sphere_a)],
         c.sphere_b < 0 ? -1 : local_sphere_global_[static_cast<std::size_t>(c.sphere_b)],
         c.boundary,
         {c.point.x(), c.point.y(), c.point.z()},
         {c.normal.x(), c.normal.y(), c.normal.z()},
         {c.force.x(), c.force.y(), c.force.z()},
         c.overlap});
  }
  std::vector<GlobalContact> out;
  for (const auto& w : detail::all_gather(comm_, mine)) {
    GlobalContact g;
    g.sphere_a = w.a;
    g.sphere_b = w.b;
    g.boundary = static_cast<std::int32_t>(w.boundary);
    g.point = Eigen::Vector3d(w.point[0], w.point[1], w.point[2]);
    g.normal = Eigen::Vector3d(w.normal[0], w.normal[1], w.normal[2]);
    g.force = Eigen::Vector3d(w.force[0], w.force[1], w.force[2]);
    g.overlap = w.overlap;
    out.push_back(g);
  }
  sort_contacts(out);
  return out;
}

void sort_contacts(std::vector<GlobalContact>& contacts) {
  std::stable_sort(
      contacts.begin(), contacts.end(), [](const GlobalContact& a, const GlobalContact& b) {
        return std::tie(a.sphere_a, a.boundary, a.sphere_b, a.point.x(), a.point.y(), a.point.z()) <
               std::tie(b.sphere_a, b.boundary, b.sphere_b, b.point.x(), b.point.y(), b.point.z());
      });
}

}  // namespace trackbed::granular_mpi
