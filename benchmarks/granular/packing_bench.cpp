// Pour and settle of the reference ballast slice (DESIGN.md §6; issue 5
// benchmarks). Full mode: the 2.0/1.5 m x 0.3 m trapezoid, 0.23 m periodic
// slice, 100 templates, stone softened to E = 2e7 Pa (eq. (7): a 16x larger
// time step than E = 5e9 Pa, so a pour fits a benchmark run; the step count
// at the real stiffness is 16x larger). Smoke mode
// (TRACKBED_BENCH_SMOKE set): a 0.1 m periodic box of soft stones.
// Rerun: OMP_NUM_THREADS=2 build/<dir>/benchmarks/bench_granular --benchmark_filter=Pack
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
  const TemplateLibrary lib =
      generate_template_library(tiny ? 6 : 100, SieveGradation::en13450_31_5_50(),
                                ShapeStatistics{}, ClumpGenerationParams{}, 1);
  PackRegion region =
      tiny ? PackRegion::box({0, 0, 0}, {0.1, 0.1, 0.05}) : PackRegion::reference_slice();
  BallastPackParams p;
  if (tiny) {
    region.periodic_x = true;
    p.trim = false;
    p.overfill = 1.0;
    p.max_settle_time = 0.3;
  }
  p.stone.youngs_modulus = 2e7;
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
BENCHMARK(BM_PackReferenceSlice)->Arg(1)->Arg(2)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace
