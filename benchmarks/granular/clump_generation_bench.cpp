// Time to generate clump templates (issue 5 benchmarks): random polyhedron,
// sphere growth and finite-segment mass properties per stone.
// Rerun: OMP_NUM_THREADS=1 (or 2) build/<dir>/benchmarks/bench_granular
//        --benchmark_filter=ClumpGeneration
#include <benchmark/benchmark.h>
#include <omp.h>

#include <cstdlib>

#include "trackbed/granular/template_library.hpp"

using namespace trackbed::granular;

namespace {

bool smoke() { return std::getenv("TRACKBED_BENCH_SMOKE") != nullptr; }

// 100 templates from the EN 13450 31.5/50 grading with the reference-model
// sizes (the slice's library), ~6 spheres each; the argument is the OpenMP
// thread count. CPU time is the process CPU time of all threads.
void BM_ClumpGeneration100Templates(benchmark::State& state) {
  const int count = smoke() ? 4 : 100;
  const int saved = omp_get_max_threads();
  omp_set_num_threads(static_cast<int>(state.range(0)));
  std::uint64_t seed = 1;
  for (auto _ : state) {
    const TemplateLibrary lib = generate_template_library(count, SieveGradation::en13450_31_5_50(),
                                                          ShapeStatistics::reference_model(),
                                                          ClumpGenerationParams{}, seed++);
    benchmark::DoNotOptimize(lib.shapes.data());
  }
  omp_set_num_threads(saved);
  state.counters["templates_per_s"] =
      benchmark::Counter(static_cast<double>(count) * static_cast<double>(state.iterations()),
                         benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ClumpGeneration100Templates)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime();

// Mass properties alone: one 20-sphere clump at the default resolution.
void BM_SphereUnionMassProperties(benchmark::State& state) {
  ShapeRandom rng(3);
  ClumpGenerationParams p;
  p.growth.target_spheres = 20;
  const ClumpShape s = generate_clump(Eigen::Vector3d(0.056, 0.04, 0.027), p, rng);
  const int saved = omp_get_max_threads();
  omp_set_num_threads(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    benchmark::DoNotOptimize(sphere_union_mass_properties(s.centre, s.radius, 2545.0).volume);
  }
  omp_set_num_threads(saved);
  state.counters["clumps_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SphereUnionMassProperties)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

}  // namespace
