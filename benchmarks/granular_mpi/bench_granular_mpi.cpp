// Weak scaling of the slab-decomposed DEM (issue 22; docs/notes/mpi.md): a settling
// pack of 3-sphere clumps and spheres (tests/granular_mpi/test_pack.hpp) with a fixed
// number of clumps per rank, laid out along x, one slab per rank; one OpenMP thread
// per rank. Counters: sphere_steps_per_s (all ranks' spheres x steps / wall time of
// the slowest rank), and per rank the ghosts and the bytes each step's refresh sends.
// Efficiency at R ranks = time per step at 1 rank / time per step at R ranks. The
// serial granular::Engine on the 1-rank problem is the baseline (run at 1 rank only).
// Run: mpiexec -n R bench_granular_mpi [--benchmark_repetitions=3]; rank 0 reports.
// TRACKBED_BENCH_SMOKE=1 shrinks the problem.
#include <benchmark/benchmark.h>
#include <mpi.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "../../tests/granular_mpi/test_pack.hpp"
#include "trackbed/granular_mpi/slab_engine.hpp"

namespace {

using trackbed::granular::Engine;
using trackbed::granular::EngineSettings;
using trackbed::granular_mpi::SlabEngine;
namespace test = trackbed::granular_mpi::test;

bool smoke() { return std::getenv("TRACKBED_BENCH_SMOKE") != nullptr; }

int ranks() {
  int n = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &n);
  return n;
}

// nx x 6 x 8 clumps per rank (about 2.7 spheres each) on a 28 mm lattice, settling.
test::PackSpec spec_for(int slabs) {
  test::PackSpec p;
  p.nx = (smoke() ? 6 : 24) * slabs;
  p.ny = 6;
  p.nz = smoke() ? 3 : 8;
  p.spacing = 0.028;
  p.speed = 0.05;
  return p;
}

constexpr int kWarmSteps = 50;
constexpr int kStepsPerIteration = 40;

EngineSettings one_thread() {
  EngineSettings s;
  s.threads = 1;
  return s;
}

void BM_SerialEngine(benchmark::State& state) {
  Engine e(one_thread());
  test::build_pack(e, spec_for(1));
  e.step(kWarmSteps);
  for (auto _ : state) e.step(kStepsPerIteration);
  state.counters["sphere_steps_per_s"] =
      benchmark::Counter(static_cast<double>(e.sphere_count()) * kStepsPerIteration *
                             static_cast<double>(state.iterations()),
                         benchmark::Counter::kIsRate);
  state.counters["spheres"] = static_cast<double>(e.sphere_count());
}

void BM_SlabEngineWeak(benchmark::State& state) {
  const int r = ranks();
  // A 6 mm migration skin (about 3x the neighbour skin): a migration gathers the whole
  // state, so it should be rare; the halo grows to 2 r_max + 6 mm = 43 mm.
  trackbed::granular_mpi::SlabSettings slabs;
  slabs.migration_skin = 0.006;
  SlabEngine e(MPI_COMM_WORLD, one_thread(), slabs);
  test::build_pack(e, spec_for(r));
  e.step(kWarmSteps);
  double total = 0.0;
  const std::int64_t migrations0 = e.migrations();
  const trackbed::granular_mpi::SlabTimings tm0 = e.timings();
  for (auto _ : state) {
    MPI_Barrier(MPI_COMM_WORLD);
    const double t0 = MPI_Wtime();
    e.step(kStepsPerIteration);
    double dt = MPI_Wtime() - t0, slowest = 0.0;
    MPI_Allreduce(&dt, &slowest, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
    state.SetIterationTime(slowest);
    total += slowest;
  }
  long long spheres = static_cast<long long>(e.local_engine().sphere_count()), ghosts_sph = 0;
  // Spheres of all ranks' own clumps: the local engines hold ghosts too.
  long long own = 0;
  const auto sc = e.local_engine().sphere_clumps();
  const auto owners = e.owners();
  const auto ids = e.local_clumps();
  for (std::size_t s = 0; s < sc.size(); ++s)
    own +=
        owners[static_cast<std::size_t>(ids[static_cast<std::size_t>(sc[s])])] == e.rank() ? 1 : 0;
  ghosts_sph = spheres - own;
  long long all_own = 0, all_ghost_sph = 0, ghosts = static_cast<long long>(e.ghost_count()),
            all_ghosts = 0;
  MPI_Allreduce(&own, &all_own, 1, MPI_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
  MPI_Allreduce(&ghosts_sph, &all_ghost_sph, 1, MPI_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
  MPI_Allreduce(&ghosts, &all_ghosts, 1, MPI_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
  const double steps =
      static_cast<double>(kStepsPerIteration) * static_cast<double>(state.iterations());
  state.counters["sphere_steps_per_s"] = static_cast<double>(all_own) * steps / total;
  state.counters["spheres"] = static_cast<double>(all_own);
  state.counters["ranks"] = r;
  state.counters["ghost_spheres_share"] =
      static_cast<double>(all_ghost_sph) / static_cast<double>(all_own);
  state.counters["refresh_bytes_per_step"] = static_cast<double>(all_ghosts) * 22 * 8;
  // Per step, the slowest rank's time in each phase [s].
  const auto& tm = e.timings();
  double mine[4] = {tm.local_steps - tm0.local_steps, tm.ghost_refresh - tm0.ghost_refresh,
                    tm.migration_test - tm0.migration_test, tm.migrations - tm0.migrations};
  double worst[4];
  MPI_Allreduce(mine, worst, 4, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  state.counters["t_local_us"] = 1e6 * worst[0] / steps;
  state.counters["t_refresh_us"] = 1e6 * worst[1] / steps;
  state.counters["t_test_us"] = 1e6 * worst[2] / steps;
  state.counters["t_migrate_us"] = 1e6 * worst[3] / steps;
  state.counters["migrations_per_step"] = static_cast<double>(e.migrations() - migrations0) / steps;
}

// Discards everything (ranks other than 0).
class Silent : public benchmark::BenchmarkReporter {
 public:
  bool ReportContext(const Context&) override { return true; }
  void ReportRuns(const std::vector<Run>&) override {}
  void Finalize() override {}
};

}  // namespace

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  int rank = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  // Only rank 0 writes --benchmark_out files.
  std::vector<char*> args(argv, argv + argc);
  if (rank != 0)
    std::erase_if(args, [](const char* a) { return std::strncmp(a, "--benchmark_out", 15) == 0; });
  int n = static_cast<int>(args.size());
  benchmark::Initialize(&n, args.data());
  // Fixed iteration counts: every rank makes the same collective calls.
  const int iters = smoke() ? 1 : 5;
  if (ranks() == 1)
    benchmark::RegisterBenchmark("BM_SerialEngine", BM_SerialEngine)
        ->Iterations(iters)
        ->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("BM_SlabEngineWeak", BM_SlabEngineWeak)
      ->Iterations(iters)
      ->UseManualTime()
      ->Unit(benchmark::kMillisecond);
  Silent silent;
  const std::size_t ran =
      rank == 0 ? benchmark::RunSpecifiedBenchmarks() : benchmark::RunSpecifiedBenchmarks(&silent);
  benchmark::Shutdown();
  MPI_Finalize();
  return ran > 0 ? 0 : 1;
}
