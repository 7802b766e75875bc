// DEM kernel benchmarks (issue 3): neighbour-list build, one contact-force pass and
// one integration pass on a dense pack of 10,000 spheres; cost per step against N
// (1e3 .. 1e6 spheres) and memory per sphere. TRACKBED_BENCH_SMOKE=1 shrinks them.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdlib>
#include <ctime>
#include <random>
#include <string>

#include "trackbed/granular/engine.hpp"

using namespace trackbed::granular;

namespace {

// Process CPU time [s] (all threads): on a shared box the wall time overstates the cost.
double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

bool smoke() {
  const char* s = std::getenv("TRACKBED_BENCH_SMOKE");
  return s != nullptr && std::string(s) != "0";
}

constexpr double kRadius = 0.0175;

// n^3-ish spheres on a simple-cubic lattice of pitch 0.0348 m (< 2R: every sphere
// touches its 6 lattice neighbours, about 3 contacts per sphere in a half list) in a
// fully periodic box, slightly jittered, no gravity: a dense pack that stays dense.
Engine lattice_pack(std::int64_t target, int threads, double pitch = 0.0348) {
  const int n = std::max(3, static_cast<int>(std::round(std::cbrt(static_cast<double>(target)))));
  EngineSettings s;
  s.threads = threads;
  s.gravity.setZero();
  s.time_step = 1.343e-5;
  s.skin = 0.1 * 2 * kRadius;
  s.contact.damping = DampingModel::MassVelocity;
  s.track_energy = false;
  s.periodic.periodic = {true, true, true};
  s.periodic.lower = Eigen::Vector3d::Zero();
  s.periodic.upper = Eigen::Vector3d::Constant(n * pitch);
  Engine eng(s);
  Material m;
  m.restitution = 0.5;
  eng.add_material(m);
  const int t = eng.add_template(ClumpTemplate::sphere(kRadius, m.density));
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        ClumpInit init;
        init.position = Eigen::Vector3d((i + 0.5) * pitch, (j + 0.5) * pitch, (k + 0.5) * pitch) +
                        1e-4 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        init.velocity = 0.01 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        eng.add_clump(t, init);
      }
  return eng;
}

std::int64_t kernel_size() { return smoke() ? 1000 : 10000; }

void BM_NeighborListBuild(benchmark::State& state) {
  Engine eng = lattice_pack(kernel_size(), static_cast<int>(state.range(0)));
  eng.step(1);
  NeighborList nl;
  for (auto _ : state) {
    nl.build(eng.sphere_positions(), eng.sphere_radii(), eng.sphere_clumps(),
             eng.neighbor_stats().skin, eng.settings().periodic, static_cast<int>(state.range(0)));
    benchmark::DoNotOptimize(nl.entries().data());
  }
  state.counters["spheres"] = static_cast<double>(eng.sphere_count());
  state.counters["pairs_per_sphere"] =
      static_cast<double>(nl.entries().size()) / static_cast<double>(eng.sphere_count());
  state.counters["spheres_per_s"] = benchmark::Counter(
      static_cast<double>(eng.sphere_count()), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_ContactForcePass(benchmark::State& state) {
  Engine eng = lattice_pack(kernel_size(), static_cast<int>(state.range(0)));
  eng.step(1);
  for (auto _ : state) eng.evaluate_contact_forces();
  state.counters["spheres"] = static_cast<double>(eng.sphere_count());
  state.counters["contacts_per_sphere"] =
      static_cast<double>(eng.contacts().size()) / static_cast<double>(eng.sphere_count());
  state.counters["spheres_per_s"] = benchmark::Counter(
      static_cast<double>(eng.sphere_count()), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_IntegrationPass(benchmark::State& state) {
  // Same lattice, spread so that nothing touches: a step is the integration pass plus
  // the empty neighbour-list sweep and the rebuild check.
  Engine eng = lattice_pack(kernel_size(), static_cast<int>(state.range(0)), 0.05);
  eng.step(1);
  for (auto _ : state) eng.step(1);
  state.counters["spheres"] = static_cast<double>(eng.sphere_count());
  state.counters["spheres_per_s"] = benchmark::Counter(
      static_cast<double>(eng.sphere_count()), benchmark::Counter::kIsIterationInvariantRate);
}

// Cost per step of the dense periodic pack against N: linear scaling shows as a
// constant ns_per_sphere_step. Arguments: spheres, threads.
void BM_DenseStepScaling(benchmark::State& state) {
  const std::int64_t n = state.range(0);
  Engine eng = lattice_pack(n, static_cast<int>(state.range(1)));
  eng.step(2);
  const std::int64_t steps = smoke() ? 2 : std::max<std::int64_t>(5, 2000000 / n);
  double seconds = 0.0, cpu = 0.0;
  std::int64_t iters = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = process_cpu_seconds();
    eng.step(steps);
    cpu += process_cpu_seconds() - c0;
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.SetIterationTime(dt);
    seconds += dt;
    ++iters;
  }
  const double sphere_steps = static_cast<double>(eng.sphere_count()) * static_cast<double>(steps) *
                              static_cast<double>(iters);
  state.counters["spheres"] = static_cast<double>(eng.sphere_count());
  state.counters["ns_per_sphere_step"] = 1e9 * seconds / sphere_steps;
  // CPU ns of all threads per sphere-step (= the wall figure x threads on an idle box).
  state.counters["cpu_ns_per_sphere_step"] = 1e9 * cpu / sphere_steps;
  state.counters["sphere_steps_per_s"] = sphere_steps / seconds;
  state.counters["bytes_per_sphere"] =
      static_cast<double>(eng.memory_bytes()) / static_cast<double>(eng.sphere_count());
}

BENCHMARK(BM_NeighborListBuild)->Arg(1)->Arg(2)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_ContactForcePass)->Arg(1)->Arg(2)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_IntegrationPass)->Arg(1)->Arg(2)->Unit(benchmark::kMicrosecond)->UseRealTime();

void scaling_args(benchmark::internal::Benchmark* b) {
  if (smoke()) {
    b->Args({1000, 1});
    return;
  }
  for (std::int64_t n : {1000, 10000, 100000, 1000000}) b->Args({n, 1});
  for (std::int64_t n : {10000, 1000000}) b->Args({n, 2});
}
BENCHMARK(BM_DenseStepScaling)
    ->Apply(scaling_args)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->Iterations(1);

}  // namespace
