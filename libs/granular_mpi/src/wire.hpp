// Private to trackbed::granular_mpi: plain records for MPI messages (trivially
// copyable, sent as bytes between ranks of one build) and their collective gather.
#pragma once

#include <mpi.h>

#include <cstdint>
#include <stdexcept>
#include <type_traits>
#include <vector>

#include <fmt/format.h>

#include "trackbed/granular/clump_motion.hpp"

namespace trackbed::granular_mpi::detail {

// ClumpMotion as 22 doubles: position, orientation (x, y, z, w), velocity, angular
// momentum, angular velocity, force, torque.
constexpr int kMotionDoubles = 22;
inline void pack_motion(const granular::ClumpMotion& m, double* d) {
  const auto put = [&d](const Eigen::Vector3d& v) {
    d[0] = v.x();
    d[1] = v.y();
    d[2] = v.z();
    d += 3;
  };
  put(m.position);
  d[0] = m.orientation.x();
  d[1] = m.orientation.y();
  d[2] = m.orientation.z();
  d[3] = m.orientation.w();
  d += 4;
  put(m.velocity);
  put(m.angular_momentum);
  put(m.angular_velocity);
  put(m.force);
  put(m.torque);
}
inline granular::ClumpMotion unpack_motion(const double* d) {
  granular::ClumpMotion m;
  const auto get = [&d] {
    const Eigen::Vector3d v(d[0], d[1], d[2]);
    d += 3;
    return v;
  };
  m.position = get();
  m.orientation.coeffs() << d[0], d[1], d[2], d[3];  // x, y, z, w
  d += 4;
  m.velocity = get();
  m.angular_momentum = get();
  m.angular_velocity = get();
  m.force = get();
  m.torque = get();
  return m;
}

struct MotionWire {
  std::int64_t clump;
  double d[kMotionDoubles];
};
struct HistoryWire {  // ContactHistory: shear, damping_time, tangential_stiffness, damping_force
  double d[6];
};
inline HistoryWire pack_history(const granular::ContactHistory& h) {
  return {{h.shear.x(), h.shear.y(), h.shear.z(), h.damping_time, h.tangential_stiffness,
           h.damping_force}};
}
inline granular::ContactHistory unpack_history(const HistoryWire& w) {
  granular::ContactHistory h;
  h.shear = Eigen::Vector3d(w.d[0], w.d[1], w.d[2]);
  h.damping_time = w.d[3];
  h.tangential_stiffness = w.d[4];
  h.damping_force = w.d[5];
  return h;
}
struct PairWire {
  std::int64_t a, b;  // global spheres, a < b
  HistoryWire h;
  double force[3];
};
struct BoundaryWire {
  std::int64_t sphere, feature, boundary;
  double point[3], normal[3], velocity[3], gap;
  HistoryWire h;
  double force_on_boundary[3];
};
struct ContactWire {
  std::int64_t a, b, boundary;
  double point[3], normal[3], force[3], overlap;
};

// Every rank's `mine`, concatenated in rank order, on every rank.
template <class T>
std::vector<T> all_gather(MPI_Comm comm, const std::vector<T>& mine) {
  static_assert(std::is_trivially_copyable_v<T>);
  int ranks = 1;
  MPI_Comm_size(comm, &ranks);
  const auto bytes = static_cast<long long>(mine.size() * sizeof(T));
  if (bytes > 2147483647LL)
    throw std::runtime_error(fmt::format(
        "granular_mpi: {} bytes from one rank exceed MPI's int counts in a gather", bytes));
  const int mine_bytes = static_cast<int>(bytes);
  std::vector<int> counts(static_cast<std::size_t>(ranks)), displs(static_cast<std::size_t>(ranks));
  MPI_Allgather(&mine_bytes, 1, MPI_INT, counts.data(), 1, MPI_INT, comm);
  long long total = 0;
  for (int r = 0; r < ranks; ++r) {
    displs[static_cast<std::size_t>(r)] = static_cast<int>(total);
    total += counts[static_cast<std::size_t>(r)];
  }
  if (total > 2147483647LL)
    throw std::runtime_error(
        fmt::format("granular_mpi: a gather of {} bytes exceeds MPI's int counts", total));
  std::vector<T> all(static_cast<std::size_t>(total) / sizeof(T));
  MPI_Allgatherv(mine.data(), mine_bytes, MPI_BYTE, all.data(), counts.data(), displs.data(),
                 MPI_BYTE, comm);
  return all;
}

}  // namespace trackbed::granular_mpi::detail
