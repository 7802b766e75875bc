// Pour and settle of the reference ballast slice (DESIGN.md §6; issue 5
// benchmarks). Full mode: the 2.0/1.5 m x 0.3 m trapezoid, 0.23 m periodic
// slice, 100 templates of the reference-model stones
// (ShapeStatistics::reference_model()), the real stone E = 5e9 Pa; the same
// run as `clump_gallery --slice`. Smoke mode (TRACKBED_BENCH_SMOKE set): a
// 0.14 m periodic box of soft (E = 2e7 Pa) 31.5/50 stones. CPU time is the
// process CPU time of all threads (MeasureProcessCPUTime), wall time beside it.
// Rerun: build/<dir>/benchmarks/bench_granular --benchmark_filter=Pack
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <memory>

#include "trackbed/granular/ballast_pack.hpp"
#include "trackbed/granular/walls.hpp"

using namespace trackbed::granular;

namespace {

bool smoke() { return std::getenv("TRACKBED_BENCH_SMOKE") != nullptr; }

void BM_PackReferenceSlice(benchmark::State& state) {
  const bool tiny = smoke();
  const TemplateLibrary lib = generate_template_library(
      tiny ? 6 : 100, SieveGradation::en13450_31_5_50(),
      tiny ? ShapeStatistics{} : ShapeStatistics::reference_model(), ClumpGenerationParams{}, 1);
  PackRegion region =
      tiny ? PackRegion::box({0, 0, 0}, {0.14, 0.14, 0.05}) : PackRegion::reference_slice();
  BallastPackParams p;
  if (tiny) {
    region.periodic_x = true;
    p.trim = false;
    p.overfill = 1.0;
    p.max_settle_time = 0.3;
  }
  p.stone.youngs_modulus = tiny ? 2e7 : 5e9;
  p.boundary_material = p.stone;
  p.threads = static_cast<int>(state.range(0));
  BallastPackReport rep;
  for (auto _ : state) {
    auto floor =
        std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 1);
    rep = pack_ballast(lib, SieveGradation::en13450_31_5_50(), region, floor, p).report;
  }
  state.counters["clumps"] = rep.clumps;
  state.counters["spheres"] = rep.spheres;
  state.counters["porosity"] = rep.porosity;
  state.counters["steps"] = static_cast<double>(rep.steps);
  state.counters["sphere_steps_per_s"] = benchmark::Counter(
      static_cast<double>(rep.steps) * rep.spheres * static_cast<double>(state.iterations()),
      benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PackReferenceSlice)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kSecond)
    ->Iterations(1)
    ->MeasureProcessCPUTime()
    ->UseRealTime();

}  // namespace
