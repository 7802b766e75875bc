// RankBoundary and the reactions' sum over the ranks (rank_boundary.hpp).
#include "rank_boundary.hpp"

#include <algorithm>

namespace trackbed::granular_mpi::detail {

bool BoundaryReactions::exchange(bool failed) {
  const double t0 = MPI_Wtime();
  exchanged = true;
  const std::size_t nb = inner.size();
  const std::size_t per = 1 + 6 * nb;  // failed flag, then force and moment per boundary
  send.resize(per);
  recv.resize(per * static_cast<std::size_t>(ranks));
  send[0] = failed ? 1.0 : 0.0;
  for (std::size_t b = 0; b < nb && !failed; ++b) {
    const Eigen::Vector3d f = inner[b]->force(), m = inner[b]->moment();
    for (int k = 0; k < 3; ++k) {
      send[1 + 6 * b + static_cast<std::size_t>(k)] = f[k];
      send[4 + 6 * b + static_cast<std::size_t>(k)] = m[k];
    }
  }
  MPI_Allgather(send.data(), static_cast<int>(per), MPI_DOUBLE, recv.data(), static_cast<int>(per),
                MPI_DOUBLE, comm);
  bool any_failed = false;
  for (int r = 0; r < ranks; ++r)
    any_failed = any_failed || recv[per * static_cast<std::size_t>(r)] != 0.0;
  if (!any_failed) {
    force.resize(nb);
    moment.resize(nb);
    for (std::size_t b = 0; b < nb; ++b) {
      // Rank 0's partial, then the others' in rank order: every rank adds the same
      // numbers in the same order (one rank: its own reaction, unchanged).
      const double* p = recv.data() + 1 + 6 * b;
      Eigen::Vector3d f(p[0], p[1], p[2]), m(p[3], p[4], p[5]);
      for (int r = 1; r < ranks; ++r) {
        const double* q = p + per * static_cast<std::size_t>(r);
        f += Eigen::Vector3d(q[0], q[1], q[2]);
        m += Eigen::Vector3d(q[3], q[4], q[5]);
      }
      force[b] = f;
      moment[b] = m;
      if (walls[b] != nullptr) walls[b]->set_reaction(f, m);
    }
  }
  seconds += MPI_Wtime() - t0;
  return !any_failed;
}

void RankBoundary::drop_ghosts(std::vector<granular::BoundaryContact>& out,
                               std::size_t first) const {
  const std::uint8_t* owned = sums_.owned.data();
  out.erase(std::remove_if(out.begin() + static_cast<std::ptrdiff_t>(first), out.end(),
                           [owned](const granular::BoundaryContact& c) {
                             return owned[static_cast<std::size_t>(c.sphere)] == 0;
                           }),
            out.end());
}

void RankBoundary::find_contacts(const granular::SphereView& spheres, double range,
                                 std::vector<granular::BoundaryContact>& out) {
  const std::size_t first = out.size();
  inner_->find_contacts(spheres, range, out);
  drop_ghosts(out, first);
}

void RankBoundary::find_contacts_in(const granular::SphereView& spheres, double range, int part,
                                    std::int32_t first, std::int32_t last,
                                    std::vector<granular::BoundaryContact>& out) {
  const std::size_t n0 = out.size();
  inner_->find_contacts_in(spheres, range, part, first, last, out);
  drop_ghosts(out, n0);
}

void RankBoundary::end_step(double time, double dt) {
  if (index_ == 0 && !sums_.exchange(false)) throw PeerFailure{};
  inner_->end_step(time, dt);
}

}  // namespace trackbed::granular_mpi::detail
