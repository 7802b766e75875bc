// SlabEngine::save / load on the settling pack of slab_engine_test.cpp (test_pack.hpp,
// thrown together at 0.5 m/s, migrations every ~10 steps): resumed on the rank count
// that saved it, the run continues bit for bit; resumed on another (sub-communicators
// of the first ranks of the world), it continues to rounding. Run on 1, 2 and 3 ranks.
#include <gtest/gtest.h>
#include <mpi.h>

#include <algorithm>
#include <cstdio>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "test_pack.hpp"
#include "trackbed/granular_mpi/slab_engine.hpp"

namespace trackbed::granular_mpi {
namespace {

using granular::ClumpMotion;
using granular::EngineSettings;

constexpr int kSteps = 300;  // 60 ms: the clumps collide, cross the cuts and migrate

EngineSettings one_thread() {
  EngineSettings s;
  s.threads = 1;
  return s;
}

SlabSettings slabs() {
  SlabSettings s;
  s.migration_skin = 0.006;  // as the settling test: a migration every ~10 steps
  return s;
}

test::PackSpec spec() {
  test::PackSpec p;
  p.speed = 0.5;
  return p;
}

// The end of a run: every clump's state and every boundary's summed reaction.
struct End {
  std::vector<ClumpMotion> motion;
  std::vector<Eigen::Vector3d> force, moment;
  double time = 0.0;
};

End end_of(const SlabEngine& e) {
  End out{e.gather_motion(), {}, {}, e.time()};
  for (int b = 0; b < static_cast<int>(e.boundary_count()); ++b) {
    out.force.push_back(e.boundary_force(b));
    out.moment.push_back(e.boundary_moment(b));
  }
  return out;
}

// Rank 0's `bytes` on every rank of `comm`.
void share(MPI_Comm comm, std::string& bytes) {
  unsigned long long n = bytes.size();
  MPI_Bcast(&n, 1, MPI_UNSIGNED_LONG_LONG, 0, comm);
  bytes.resize(n);
  MPI_Bcast(bytes.data(), static_cast<int>(n), MPI_CHAR, 0, comm);
}

// The first `n` ranks of the world (MPI_COMM_NULL on the others).
MPI_Comm first_ranks(int n) {
  int rank = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm c = MPI_COMM_NULL;
  MPI_Comm_split(MPI_COMM_WORLD, rank < n ? 0 : MPI_UNDEFINED, rank, &c);
  return c;
}

// Resumed on the rank count that saved it, every rank's engine is restored as it was
// (its neighbour lists, contact histories, decomposition and the migration anchors), so
// the continuation is the straight run's, bit for bit: every clump's 22 numbers and
// every wall's summed reaction. (A resume that rebuilt the engines from the global state
// would differ at rounding level at once: each sphere's contact forces are then added
// in another neighbour-list order, and the migrations would fall on other steps.)
TEST(SlabCheckpoint, ResumedOnTheSameRanksContinuesBitForBit) {
  SlabEngine straight(MPI_COMM_WORLD, one_thread(), slabs());
  test::build_pack(straight, spec());
  straight.step(kSteps);
  const End a = end_of(straight);

  std::string bytes;
  double save_seconds = 0.0;
  {
    SlabEngine first(MPI_COMM_WORLD, one_thread(), slabs());
    test::build_pack(first, spec());
    first.step(kSteps / 2);
    std::ostringstream out(std::ios::binary);
    MPI_Barrier(MPI_COMM_WORLD);
    const double t0 = MPI_Wtime();
    first.save(out);
    save_seconds = MPI_Wtime() - t0;
    bytes = out.str();
    if (first.rank() == 0) {
      EXPECT_GT(bytes.size(), 300u * 22 * 8);
    }
  }
  SlabEngine resumed(MPI_COMM_WORLD, one_thread(), slabs());
  test::build_pack(resumed, spec());
  std::istringstream in(bytes, std::ios::binary);  // read on rank 0 only
  MPI_Barrier(MPI_COMM_WORLD);
  const double t0 = MPI_Wtime();
  resumed.load(in);
  const double load_seconds = MPI_Wtime() - t0;
  EXPECT_GT(resumed.time(), 0.0);
  resumed.step(kSteps / 2);
  const End b = end_of(resumed);
  EXPECT_EQ(b.time, a.time);
  EXPECT_EQ(resumed.migrations(), straight.migrations());
  EXPECT_EQ(resumed.clumps_moved(), straight.clumps_moved());
  ASSERT_EQ(a.motion.size(), b.motion.size());
  std::size_t differ = 0;
  for (std::size_t g = 0; g < a.motion.size(); ++g) {
    const auto &p = a.motion[g], &q = b.motion[g];
    if (p.position != q.position || p.orientation.coeffs() != q.orientation.coeffs() ||
        p.velocity != q.velocity || p.angular_momentum != q.angular_momentum ||
        p.angular_velocity != q.angular_velocity || p.force != q.force || p.torque != q.torque)
      ++differ;
  }
  EXPECT_EQ(differ, 0u) << "clumps whose state is not the straight run's bit for bit";
  for (std::size_t k = 0; k < a.force.size(); ++k) {
    EXPECT_EQ(a.force[k], b.force[k]) << "boundary " << k;
    EXPECT_EQ(a.moment[k], b.moment[k]) << "boundary " << k;
  }
  EXPECT_GT(a.force[0].norm(), 0.0);  // the floor carries the bed: not vacuous
  if (straight.rank() == 0)
    std::printf(
        "[ checkpoint ] %d ranks: %zu bytes (save %.2f ms, load %.2f ms on rank 0), %lld "
        "migrations; resumed bit for bit\n",
        straight.ranks(), bytes.size(), 1e3 * save_seconds, 1e3 * load_seconds,
        static_cast<long long>(straight.migrations()));
}

// Saved on s ranks, resumed on r != s (every pair of 1 .. world size): the clumps are cut
// anew and each engine rebuilt from the global state, as at a migration, so the
// continuation differs from the straight run by the summation order of each sphere's
// contact forces, amplified by the collisions over 150 steps: the tolerances of the
// settling test (centres 1e-9 m, velocities 1e-6 m/s; one contact missed or doubled for
// one step moves its clumps by F dt^2 / m ~ 1e-6 m), the walls' reactions 1e-8 of the
// floor's.
TEST(SlabCheckpoint, ResumedOnAnotherRankCountFollowsTheStraightRun) {
  int world = 1, rank = 0;
  MPI_Comm_size(MPI_COMM_WORLD, &world);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  if (world == 1) GTEST_SKIP() << "needs 2 or more ranks";
  SlabEngine straight(MPI_COMM_WORLD, one_thread(), slabs());
  test::build_pack(straight, spec());
  straight.step(kSteps);
  const End a = end_of(straight);
  const double fscale = a.force[0].norm();
  for (int s = 1; s <= world; ++s) {
    std::string bytes;
    MPI_Comm cs = first_ranks(s);
    if (cs != MPI_COMM_NULL) {
      SlabEngine first(cs, one_thread(), slabs());
      test::build_pack(first, spec());
      first.step(kSteps / 2);
      std::ostringstream out(std::ios::binary);
      first.save(out);
      bytes = out.str();
      MPI_Comm_free(&cs);
    }
    share(MPI_COMM_WORLD, bytes);
    for (int r = 1; r <= world; ++r) {
      if (r == s) continue;
      MPI_Comm cr = first_ranks(r);
      if (cr == MPI_COMM_NULL) continue;
      SlabEngine resumed(cr, one_thread(), slabs());
      test::build_pack(resumed, spec());
      std::istringstream in(bytes, std::ios::binary);
      resumed.load(in);
      resumed.step(kSteps / 2);
      const End b = end_of(resumed);
      EXPECT_EQ(b.time, a.time) << s << " -> " << r << " ranks";
      double dx = 0.0, dv = 0.0, df = 0.0;
      for (std::size_t g = 0; g < a.motion.size(); ++g) {
        dx = std::max(dx, (a.motion[g].position - b.motion[g].position).norm());
        dv = std::max(dv, (a.motion[g].velocity - b.motion[g].velocity).norm());
      }
      for (std::size_t k = 0; k < a.force.size(); ++k)
        df = std::max(df, (a.force[k] - b.force[k]).norm());
      EXPECT_LT(dx, 1e-9) << s << " -> " << r << " ranks";
      EXPECT_LT(dv, 1e-6) << s << " -> " << r << " ranks";
      EXPECT_LT(df, 1e-8 * fscale) << s << " -> " << r << " ranks";
      if (rank == 0)
        std::printf(
            "[ checkpoint ] saved on %d, resumed on %d ranks: max |dx| = %.2e m, |dv| = %.2e "
            "m/s, walls off by %.2e of the floor's %.3f N\n",
            s, r, dx, dv, df / fscale, fscale);
      MPI_Comm_free(&cr);
    }
  }
}

// A checkpoint of another bed, or bytes that are none, are refused on every rank with
// what differs (no rank is left waiting in a collective).
TEST(SlabCheckpoint, RefusesAnotherBedOrNoCheckpoint) {
  SlabEngine first(MPI_COMM_WORLD, one_thread(), slabs());
  test::build_pack(first, spec());
  first.step(2);
  std::ostringstream out(std::ios::binary);
  first.save(out);
  test::PackSpec other = spec();
  other.nx = 14;
  SlabEngine smaller(MPI_COMM_WORLD, one_thread(), slabs());
  test::build_pack(smaller, other);
  std::istringstream in(out.str(), std::ios::binary);
  try {
    smaller.load(in);
    ADD_FAILURE() << "another bed's checkpoint was taken";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("300 clumps, this engine 280"), std::string::npos)
        << e.what();
  }
  std::istringstream junk(std::string("not a checkpoint"), std::ios::binary);
  EXPECT_THROW(smaller.load(junk), std::runtime_error);
  // Both engines are still usable (a collective completes).
  first.step(1);
  EXPECT_EQ(first.gather_motion().size(), 300u);
}

}  // namespace
}  // namespace trackbed::granular_mpi
