// SlabEngine's per-step communication: the step loop, the ghost refresh, the
// migration test, failing together, and the gathers of the state and the contacts.
#include <algorithm>
#include <optional>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include <fmt/format.h>

#include "attempt.hpp"
#include "rank_boundary.hpp"
#include "trackbed/granular_mpi/slab_engine.hpp"
#include "wire.hpp"

namespace trackbed::granular_mpi {

using granular::ClumpMotion;

void SlabEngine::step(std::int64_t n) {
  if (n < 0) throw std::invalid_argument("SlabEngine::step: n must be >= 0");
  check_usable("step");
  prepare();
  for (std::int64_t s = 0; s < n; ++s) {
    // One step at a time: the ghosts must be their owners' exact state before the
    // next force pass (Engine::step(n) would fuse the finish of one step with the
    // start of the next; step(1) n times gives the same numbers, engine.hpp).
    double t0 = MPI_Wtime();
    const double sums0 = reactions_->seconds;
    reactions_->exchanged = false;
    const std::int64_t step_number = local_->step_count() + 1;
    const double step_end = local_->time() + dt_;
    std::optional<std::string> error;
    try {
      local_->step(1);
    } catch (const detail::PeerFailure&) {
      // Another rank failed before this step's reaction exchange; it reports below.
    } catch (...) {
      error = detail::attempt([] { throw; });  // the exception being handled, as a message
    }
    // A rank that failed before the reaction exchange (inside its local step) meets
    // the others there, so that none waits for it.
    if (error && !reactions_->exchanged && !boundaries_.empty()) reactions_->exchange(true);
    double t1 = MPI_Wtime();
    const double sums = reactions_->seconds - sums0;  // the reactions' all-gather, inside
    timings_.local_steps += t1 - t0 - sums;
    timings_.boundary_sums += sums;
    // The step's one all-reduce: the lowest failing rank (as ranks - rank, 0 = none)
    // and whether some owned centre moved s_m / 2 since the last migration (then the
    // ghost sets no longer certify that every partner within 2 r_max is local,
    // slab_partition.hpp). It reads owned states only, so it may precede the refresh.
    int flags[2] = {error ? ranks_ - rank_ : 0, !error && owned_moved_far() ? 1 : 0};
    int all[2] = {0, 0};
    MPI_Allreduce(flags, all, 2, MPI_INT, MPI_MAX, comm_);
    t0 = MPI_Wtime();
    timings_.migration_test += t0 - t1;
    if (all[0] > 0)
      fail_together(ranks_ - all[0], error,
                    fmt::format("in step {} (to t = {} s)", step_number, step_end));
    if (all[1] != 0) {
      // A migration rebuilds every engine from the owners' states: no refresh first.
      migrate();
      timings_.migrations += MPI_Wtime() - t0;
    } else {
      refresh_ghosts();
      timings_.ghost_refresh += MPI_Wtime() - t0;
    }
  }
}

void SlabEngine::check_usable(const char* caller) const {
  if (!failure_.empty())
    throw std::logic_error(fmt::format(
        "SlabEngine::{}: this engine failed earlier and cannot go on (its ranks' states no "
        "longer agree); build a new one. The failure was: {}",
        caller, failure_));
}

void SlabEngine::agree(const std::optional<std::string>& error, const std::string& phase) {
  const int mine = error ? ranks_ - rank_ : 0;
  int worst = 0;
  MPI_Allreduce(&mine, &worst, 1, MPI_INT, MPI_MAX, comm_);
  if (worst > 0) fail_together(ranks_ - worst, error, phase);
}

void SlabEngine::fail_together(int origin, const std::optional<std::string>& error,
                               const std::string& phase) {
  std::string what = rank_ == origin && error ? *error : std::string();
  int length = static_cast<int>(what.size());
  MPI_Bcast(&length, 1, MPI_INT, origin, comm_);
  what.resize(static_cast<std::size_t>(length));
  MPI_Bcast(what.data(), length, MPI_CHAR, origin, comm_);
  failure_ = fmt::format(
      "SlabEngine: rank {} of {} failed {}: {} (every rank stops here, none waits for it; "
      "the ranks' states no longer agree: fix the cause and build the engine again)",
      origin, ranks_, phase, what);
  throw RankFailure(origin, failure_);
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

bool SlabEngine::owned_moved_far() const {
  const auto x = local_->clump_positions();
  const double limit = 0.25 * migration_skin_ * migration_skin_;
  for (std::size_t k = 0; k < owned_local_.size(); ++k)
    if ((x[static_cast<std::size_t>(owned_local_[k])] - anchor_[k]).squaredNorm() > limit)
      return true;
  return false;
}

std::vector<detail::MotionWire> SlabEngine::owned_motion() const {
  std::vector<detail::MotionWire> mine(owned_local_.size());
  for (std::size_t k = 0; k < owned_local_.size(); ++k) {
    const auto l = owned_local_[k];
    mine[k].clump = local_ids_[static_cast<std::size_t>(l)];
    detail::pack_motion(local_->clump_motion(l), mine[k].d);
  }
  return mine;
}

std::vector<ClumpMotion> SlabEngine::gather_motion() const {
  if (!local_) throw std::logic_error("SlabEngine::gather_motion: no step taken yet");
  check_usable("gather_motion");
  const auto all = detail::all_gather(comm_, owned_motion());
  if (all.size() != clumps_.size())
    throw std::logic_error("SlabEngine::gather_motion: the ranks own a wrong number of clumps");
  std::vector<ClumpMotion> out(clumps_.size());
  for (const auto& w : all) out[static_cast<std::size_t>(w.clump)] = detail::unpack_motion(w.d);
  return out;
}

std::vector<GlobalContact> SlabEngine::gather_contacts() const {
  if (!local_) throw std::logic_error("SlabEngine::gather_contacts: no step taken yet");
  check_usable("gather_contacts");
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
