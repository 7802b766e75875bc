// The closest-point kernel of the FE face set's narrow phase (DESIGN.md §5,
// eqs (19)-(22); issue 6) alone: Newton on a curved 8-node face, as the
// reference slice's resting bed calls it each DEM step (warm-started from the
// last step's solution, the sphere centre moved by ~1e-8 m), and cold (from
// the affine map at the face centre, a sphere arriving on a face). The figure
// is ns per solve; the interface's share of the DEM step is in
// BM_ReferenceSliceInterface.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <random>
#include <vector>

#include "trackbed/coupling/quad8_face.hpp"

namespace {

namespace cp = trackbed::coupling;

bool smoke() { return std::getenv("TRACKBED_BENCH_SMOKE") != nullptr; }

/// A 0.5 m x 0.23 m top face, its corners and mid-sides moved by a few mm as
/// an FE top under load moves them (curved and a little distorted).
cp::Quad8Nodes loaded_face() {
  const double a = 0.25, b = 0.115;
  cp::Quad8Nodes x{Eigen::Vector3d(-a, -b, 0.0),       Eigen::Vector3d(a, -b, -0.001),
                   Eigen::Vector3d(a, b, -0.002),      Eigen::Vector3d(-a, b, 0.0005),
                   Eigen::Vector3d(0.003, -b, -0.003), Eigen::Vector3d(a, 0.002, -0.0025),
                   Eigen::Vector3d(0.0, b, -0.004),    Eigen::Vector3d(-a + 0.002, 0.0, -0.002)};
  return x;
}

struct Probe {
  Eigen::Vector3d centre;
  Eigen::Vector2d warm;  // the solution for the centre before it moved
};

/// Sphere centres 12.5 mm above random points of the face, each with the
/// solution for its centre 1e-8 m away (a resting sphere's last step).
std::vector<Probe> resting_spheres(const cp::Quad8Polynomial& face, int n) {
  std::mt19937_64 rng(20261217);
  std::uniform_real_distribution<double> u(-0.95, 0.95), dir(-1.0, 1.0);
  cp::Quad8NewtonOptions options;
  options.interior_only = true;
  std::vector<Probe> probes;
  for (int k = 0; k < n; ++k) {
    const double s = u(rng), t = u(rng);
    const Eigen::Vector3d before =
        cp::quad8_point(face.nodes, s, t) + 0.0125 * cp::quad8_normal(face.nodes, s, t);
    const cp::Quad8ClosestPoint cp0 = cp::quad8_closest_point(face, before, options, std::nullopt);
    const Eigen::Vector3d move(dir(rng), dir(rng), dir(rng));
    probes.push_back({before + 1e-8 * move, Eigen::Vector2d(cp0.s, cp0.t)});
  }
  return probes;
}

void BM_Quad8ClosestPoint(benchmark::State& state) {
  const bool warm = state.range(0) != 0;
  const cp::Quad8Polynomial face = cp::quad8_polynomial(loaded_face());
  const std::vector<Probe> probes = resting_spheres(face, smoke() ? 16 : 1024);
  cp::Quad8NewtonOptions options;
  options.interior_only = true;
  options.throw_on_failure = false;
  std::int64_t iterations = 0;
  for (auto _ : state) {
    for (const Probe& p : probes) {
      const cp::Quad8ClosestPoint r =
          warm ? cp::quad8_closest_point(face, p.centre, options, p.warm)
               : cp::quad8_closest_point(face, p.centre, options, std::nullopt);
      iterations += r.iterations;
      benchmark::DoNotOptimize(r);
    }
  }
  const auto solves = static_cast<double>(state.iterations() * probes.size());
  state.counters["ns_per_solve"] =
      benchmark::Counter(solves * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["newton_iterations"] = static_cast<double>(iterations) / solves;
}
BENCHMARK(BM_Quad8ClosestPoint)->ArgName("warm")->Arg(1)->Arg(0);

}  // namespace
