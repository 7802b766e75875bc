// Dense-pack DEM benchmarks of issue 3: BM_DensePackSpheres/<threads>,
// BM_DensePackClumps/<threads> (counter sphere_steps_per_s), kernel passes on a
// 10,000-sphere pack, cost-per-step scaling in N, and memory per sphere.
// TRACKBED_BENCH_SMOKE=1 shrinks every problem so that a smoke run takes seconds.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/spatial_order.hpp"
#include "trackbed/granular/walls.hpp"

using namespace trackbed::granular;

namespace {

// Process CPU time [s] (all threads): on a shared, oversubscribed box the wall time
// overstates the cost, so the CPU-time throughput is reported beside it.
double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

bool smoke() {
  const char* s = std::getenv("TRACKBED_BENCH_SMOKE");
  return s != nullptr && std::string(s) != "0";
}

constexpr double kRadius = 0.0175, kPitch = 0.037, kBoxX = 0.23, kBoxY = 2.0, kDt = 1.343e-5;

Material ballast_material() {
  Material m;
  m.density = 2545.0;
  m.youngs_modulus = 5e9;
  m.poisson_ratio = 0.22;
  m.friction = 0.5;
  m.restitution = 0.5;
  return m;
}

EngineSettings pack_settings(int threads) {
  EngineSettings s;
  s.threads = threads;
  s.time_step = kDt;
  s.skin = 0.1 * 2.0 * kRadius;
  // Hertz, mass-velocity damping calibrated to e = 0.5 (speed-independent, the
  // coefficientRestitution form of LIGGGHTS' hertz model), Mindlin history friction.
  s.contact.normal = NormalModel::Hertz;
  s.contact.damping = DampingModel::MassVelocity;
  s.contact.tangential = TangentialModel::CoulombHistory;
  s.track_energy = false;
  return s;
}

void add_box(Engine& eng) {
  eng.add_boundary(
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 0));
  eng.add_boundary(
      std::make_shared<PlaneWall>("x0", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), 0));
  eng.add_boundary(std::make_shared<PlaneWall>("x1", Eigen::Vector3d(kBoxX, 0, 0),
                                               -Eigen::Vector3d::UnitX(), 0));
  eng.add_boundary(
      std::make_shared<PlaneWall>("y0", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitY(), 0));
  eng.add_boundary(std::make_shared<PlaneWall>("y1", Eigen::Vector3d(0, kBoxY, 0),
                                               -Eigen::Vector3d::UnitY(), 0));
}

// The clump: 6 spheres of R at (+-0.0125,0,0), (0,+-0.009,0), (0,0,+-0.006);
// principal moments of the union by a voxel count (overlaps counted once).
ClumpTemplate six_sphere_clump(double density) {
  std::vector<Eigen::Vector3d> p{{0.0125, 0, 0}, {-0.0125, 0, 0}, {0, 0.009, 0},
                                 {0, -0.009, 0}, {0, 0, 0.006},   {0, 0, -0.006}};
  std::vector<double> r(6, kRadius);
  const int n = 80;
  const double lo = -0.0125 - kRadius, h = 2 * (0.0125 + kRadius) / n;
  double vol = 0.0;
  Eigen::Vector3d second = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const Eigen::Vector3d x(lo + (i + 0.5) * h, lo + (j + 0.5) * h, lo + (k + 0.5) * h);
        bool inside = false;
        for (const auto& c : p) inside = inside || (x - c).squaredNorm() < kRadius * kRadius;
        if (!inside) continue;
        vol += h * h * h;
        second += x.cwiseProduct(x) * h * h * h;
      }
  const double m = vol * density;
  // Symmetric shape: principal axes are the coordinate axes, centre of mass at 0.
  const Eigen::Vector3d moments(density * (second[1] + second[2]),
                                density * (second[0] + second[2]),
                                density * (second[0] + second[1]));
  return ClumpTemplate::from_principal(p, r, m, moments);
}

struct PackSize {
  int nx, ny, nz;
  std::int64_t settle, timed;
};

// TRACKBED_BENCH_SETTLE / TRACKBED_BENCH_TIMED override the step counts (quick looks).
std::int64_t env_steps(const char* name, std::int64_t fallback) {
  const char* s = std::getenv(name);
  return s != nullptr ? std::atoll(s) : fallback;
}
PackSize sphere_pack_size() {
  PackSize p = smoke() ? PackSize{3, 6, 4, 200, 50} : PackSize{6, 52, 32, 30000, 10000};
  p.settle = env_steps("TRACKBED_BENCH_SETTLE", p.settle);
  p.timed = env_steps("TRACKBED_BENCH_TIMED", p.timed);
  return p;
}
PackSize clump_pack_size() {
  // 1728 = 3 x 32 x 18 clumps, every one inside its own bounding-sphere cell (no
  // initial overlap with a neighbour or a wall, whatever its orientation).
  PackSize p = smoke() ? PackSize{2, 4, 3, 200, 50} : PackSize{3, 32, 18, 45000, 5000};
  p.settle = env_steps("TRACKBED_BENCH_SETTLE", p.settle);
  p.timed = env_steps("TRACKBED_BENCH_TIMED", p.timed);
  return p;
}

// Bounding radius of the clump: 0.0125 + R [m].
constexpr double kClumpReach = 0.0125 + kRadius;

// Builds the pack: spheres (or clumps) on a jittered lattice, small random velocities.
Engine build_pack(bool clumps, int threads) {
  Engine eng(pack_settings(threads));
  const Material m = ballast_material();
  eng.add_material(m);
  const PackSize ps = clumps ? clump_pack_size() : sphere_pack_size();
  const int tpl = eng.add_template(clumps ? six_sphere_clump(m.density)
                                          : ClumpTemplate::sphere(kRadius, m.density));
  std::mt19937_64 rng(2024);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  constexpr double kJitter = 0.0005;
  // Spheres: the pitch 0.037 m lattice, first layer 1 mm above the floor.
  // Clumps (randomly oriented): cells of 2 (reach + 1.25 mm) so that no two clumps and
  // no clump and wall overlap at the start (an initial overlap of a stiff E = 5e9 Pa
  // contact throws the clumps out of the open-topped box and the pack never settles);
  // along x the 3 clumps are spread over the box width.
  const double gap = kClumpReach + 0.001 + kJitter;  // clearance of a clump centre
  const double pitch_x = clumps ? (kBoxX - 2.0 * gap) / std::max(1, ps.nx - 1) : kPitch;
  const double pitch_y = clumps ? 2.0 * (kClumpReach + 0.00125) : kPitch;
  const double pitch_z = pitch_y;
  const double x0 = 0.5 * (kBoxX - (ps.nx - 1) * pitch_x),
               y0 = 0.5 * (kBoxY - (ps.ny - 1) * pitch_y);
  const double z0 = clumps ? gap : kRadius + 0.001;
  std::vector<ClumpInit> inits;
  std::vector<Eigen::Vector3d> centres;
  for (int k = 0; k < ps.nz; ++k)
    for (int j = 0; j < ps.ny; ++j)
      for (int i = 0; i < ps.nx; ++i) {
        ClumpInit init;
        init.position = Eigen::Vector3d(x0 + i * pitch_x, y0 + j * pitch_y, z0 + k * pitch_z) +
                        kJitter * Eigen::Vector3d(u(rng), u(rng), u(rng));
        init.velocity = 0.01 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        if (clumps)
          init.orientation = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized();
        inits.push_back(init);
        centres.push_back(init.position);
      }
  // Numbered along the box's long axis (y), as spatial_order() recommends: the cut
  // between the threads' index ranges is then a cross-section of the pack, not a
  // layer (the layer-by-layer numbering above gave 1.61x from 1 to 2 threads for the
  // clumps, this one 1.81x; docs/notes/dem.md, session 6).
  for (const std::int32_t c : spatial_order(centres, clumps ? pitch_y : kPitch))
    eng.add_clump(tpl, inits[static_cast<std::size_t>(c)]);
  add_box(eng);
  return eng;
}

// The settled pack, computed once per process and kept as a saved state. With
// TRACKBED_BENCH_STATE_DIR set, it is also kept in (and reused from) a file there.
const std::string& settled_state(bool clumps) {
  static std::map<bool, std::string> cache;
  auto it = cache.find(clumps);
  if (it != cache.end()) return it->second;
  const PackSize ps = clumps ? clump_pack_size() : sphere_pack_size();
  std::string file;
  if (const char* dir = std::getenv("TRACKBED_BENCH_STATE_DIR"); dir != nullptr && !smoke())
    file = std::string(dir) + "/dem_settled_v3_" + (clumps ? "clumps_" : "spheres_") +
           std::to_string(ps.settle) + ".bin";
  if (!file.empty()) {
    std::ifstream in(file, std::ios::binary);
    if (in) {
      std::ostringstream buf;
      buf << in.rdbuf();
      return cache[clumps] = buf.str();
    }
  }
  Engine eng = build_pack(clumps, 0);
  eng.step(ps.settle);
  std::ostringstream out;
  eng.save(out);
  if (!file.empty()) std::ofstream(file, std::ios::binary) << out.str();
  return cache[clumps] = out.str();
}

void dense_pack(benchmark::State& state, bool clumps) {
  const int threads = static_cast<int>(state.range(0));
  const std::string& saved = settled_state(clumps);
  const std::int64_t steps = clumps ? clump_pack_size().timed : sphere_pack_size().timed;
  double coordination = 0.0, kinetic = 0.0, seconds = 0.0, cpu_seconds = 0.0;
  std::size_t spheres = 0;
  std::int64_t iterations = 0;
  for (auto _ : state) {
    Engine eng = build_pack(clumps, threads);
    std::istringstream in(saved);
    eng.load(in);
    eng.step(1);  // warm caches and thread buffers outside the timing
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = process_cpu_seconds();
    eng.step(steps);
    cpu_seconds += process_cpu_seconds() - c0;
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.SetIterationTime(dt);
    seconds += dt;
    ++iterations;
    coordination =
        static_cast<double>(eng.contacts().size()) / static_cast<double>(eng.sphere_count());
    spheres = eng.sphere_count();
    const Energies e = eng.energies();
    kinetic = e.kinetic_translational + e.kinetic_rotational;
  }
  // Wall-clock throughput of the timed dense phase (not CPU time, which counts every thread).
  state.counters["sphere_steps_per_s"] = static_cast<double>(spheres) * static_cast<double>(steps) *
                                         static_cast<double>(iterations) / seconds;
  // Per CPU-second of all threads: equals the wall rate on an idle machine at 1 thread.
  state.counters["sphere_steps_per_cpu_s"] = static_cast<double>(spheres) *
                                             static_cast<double>(steps) *
                                             static_cast<double>(iterations) / cpu_seconds;
  state.counters["spheres"] = static_cast<double>(spheres);
  state.counters["contacts_per_sphere"] = coordination;
  state.counters["threads"] = threads;
  // Kinetic energy at the end of the timed phase [J]: small against the pack's
  // potential energy when the pack is settled.
  state.counters["kinetic_energy_J"] = kinetic;
}

void BM_DensePackSpheres(benchmark::State& state) { dense_pack(state, false); }
void BM_DensePackClumps(benchmark::State& state) { dense_pack(state, true); }

BENCHMARK(BM_DensePackSpheres)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->Iterations(1);
BENCHMARK(BM_DensePackClumps)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->Iterations(1);

}  // namespace
