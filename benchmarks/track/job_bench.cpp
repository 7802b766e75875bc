// The job itself (issue 20): BM_TrackLoadedStep/<threads> times the reference
// track model's coupled step (K DEM sub-steps and one FE step) on a settled,
// seated bed under the cyclic load, and says where the step's time goes.
//
// The model is built as `trackbed run` builds it (apps/trackbed, its internal
// TrackSimulation); the preparation (templates, FE, pour from the cache, the
// seating) or a saved loaded-stage checkpoint stays outside the timed loop.
// Inputs, by environment:
//   TRACKBED_BENCH_TRACK_SCENARIO    scenario file (default tests/integration/tiny_track.toml)
//   TRACKBED_BENCH_TRACK_CACHE       pour cache folder (default bench_track_cache in the build)
//   TRACKBED_BENCH_TRACK_CHECKPOINT  a run folder's checkpoint.bin of that scenario, written
//                                    at the same thread count: resumed as `trackbed run --resume`
//                                    does (the seating is the checkpoint's, not run again)
//   TRACKBED_BENCH_TRACK_START       loaded-stage time [s] to run to before the timing (e.g.
//                                    the paper preset's first axle peak at 0.34-0.36 s)
//   TRACKBED_BENCH_TRACK_FE_STEPS    coupled steps per timed iteration (default 60)
// TRACKBED_BENCH_SMOKE=1 shortens the tiny track's pour and seating (an unsettled
// bed: the plumbing only) and times two coupled steps.
#include <benchmark/benchmark.h>
#include <omp.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "model_track.hpp"
#include "trackbed/app/run_control.hpp"
#include "trackbed/app/scenario.hpp"
#include "trackbed/app/simulation.hpp"

namespace fs = std::filesystem;
using namespace trackbed;
using app::detail::TrackSimulation;

namespace {

bool smoke() {
  const char* s = std::getenv("TRACKBED_BENCH_SMOKE");
  return s != nullptr && std::string(s) != "0";
}

std::string env_or(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? std::string(v) : fallback;
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Replaces `from` (which must occur) by `to`; throws naming the scenario line otherwise.
std::string replace(std::string text, const std::string& from, const std::string& to) {
  const auto p = text.find(from);
  if (p == std::string::npos)
    throw std::runtime_error("bench_track smoke: tiny_track.toml no longer has '" + from +
                             "'; update the smoke overrides in benchmarks/track/job_bench.cpp");
  return text.replace(p, from.size(), to);
}

// The model, prepared (and resumed from the checkpoint, if one is given) once per
// thread count, kept for the benchmark's iterations.
struct PreparedTrack {
  app::Scenario scenario;
  std::unique_ptr<app::Simulation> sim;
  TrackSimulation* track = nullptr;
  fs::path out;
  double prepare_s = 0.0;
};

PreparedTrack& prepared(int threads) {
  static std::map<int, std::unique_ptr<PreparedTrack>> cache;
  auto& slot = cache[threads];
  if (slot) return *slot;
  slot = std::make_unique<PreparedTrack>();
  PreparedTrack& p = *slot;
  spdlog::set_level(spdlog::level::warn);
  omp_set_num_threads(threads);
  fs::path file = env_or("TRACKBED_BENCH_TRACK_SCENARIO", std::string(TRACKBED_SOURCE_DIR_APP) +
                                                              "/tests/integration/tiny_track.toml");
  const fs::path cache_dir = env_or("TRACKBED_BENCH_TRACK_CACHE", TRACKBED_BENCH_TRACK_CACHE_DIR);
  p.out = fs::temp_directory_path() / ("trackbed_bench_track_" + std::to_string(threads));
  fs::remove_all(p.out);
  fs::create_directories(p.out);
  fs::create_directories(cache_dir);
  if (smoke() && std::getenv("TRACKBED_BENCH_TRACK_SCENARIO") == nullptr) {
    // A short pour (no rest test) and seating: seconds, not the minutes of the real bed.
    std::string text = read_text(file);
    text = replace(text, "settle_duration = 0.4", "settle_duration = 0.05");
    text = replace(text, "seat_duration = 0.5", "seat_duration = 0.065");
    text += "\n[rest]\nrequire = false\n";
    file = p.out / "tiny_track_smoke.toml";
    std::ofstream(file) << text;
  }
  p.scenario = app::load_scenario(file);
  const app::SimulationContext ctx{p.out, cache_dir, threads};
  p.sim = app::make_simulation(p.scenario, ctx);
  p.track = dynamic_cast<TrackSimulation*>(p.sim.get());
  if (p.track == nullptr)
    throw std::runtime_error("bench_track: scenario '" + file.string() +
                             "' is not of kind \"track\"");
  app::ProgressLine progress(false);
  const auto t0 = std::chrono::steady_clock::now();
  const std::string ckpt = env_or("TRACKBED_BENCH_TRACK_CHECKPOINT", "");
  if (ckpt.empty()) {
    p.sim->prepare(progress);
  } else {
    // As `trackbed run --resume`: the checkpoint holds the seating's results.
    const app::Checkpoint checkpoint = app::Checkpoint::load(ckpt);
    p.sim->prepare_to_resume(progress, checkpoint);
    p.sim->load(checkpoint);
  }
  const double start = std::stod(env_or("TRACKBED_BENCH_TRACK_START", "0"));
  if (start > p.sim->time()) p.sim->advance_to(start);
  p.prepare_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return p;
}

// The coupled model's and the engine's running totals, read before and after the timed loop.
struct Totals {
  double dem_s = 0.0, fe_s = 0.0;
  std::int64_t dem_steps = 0;
  granular::StepTimings phases;
  static Totals of(const TrackSimulation& t) {
    return Totals{t.coupled_model().dem_seconds(), t.coupled_model().fe_seconds(),
                  t.engine().step_count(), t.engine().step_timings()};
  }
};

std::vector<double> minus(const std::vector<double>& a, const std::vector<double>& b) {
  std::vector<double> d(a);
  for (std::size_t i = 0; i < std::min(a.size(), b.size()); ++i) d[i] -= b[i];
  return d;
}

void BM_TrackLoadedStep(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  PreparedTrack* pp = nullptr;
  try {
    pp = &prepared(threads);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  PreparedTrack& p = *pp;
  TrackSimulation& track = *p.track;
  const std::int64_t fe_steps =
      smoke() ? 2 : std::stoll(env_or("TRACKBED_BENCH_TRACK_FE_STEPS", "60"));
  const double h = track.time_step();
  track.advance_to(track.time() + h);  // warm the caches and thread buffers outside the timing
  const Totals before = Totals::of(track);
  const double t_begin = track.time();
  double seconds = 0.0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    track.advance_to(track.time() + static_cast<double>(fe_steps) * h);
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.SetIterationTime(dt);
    seconds += dt;
  }
  const Totals after = Totals::of(track);
  const granular::Engine& eng = track.engine();
  const auto steps = static_cast<double>(after.dem_steps - before.dem_steps);
  const auto spheres = static_cast<double>(eng.sphere_count());
  if (!(steps > 0.0) || !(spheres > 0.0) || !(seconds > 0.0)) {
    state.SkipWithError("bench_track: no DEM step was timed");
    return;
  }
  const granular::StepTimings& a = after.phases;
  const granular::StepTimings& b = before.phases;
  const auto per_step_ms = [&](double s) { return 1e3 * s / steps; };
  auto& c = state.counters;
  c["threads"] = threads;
  c["spheres"] = spheres;
  c["dem_steps"] = steps;
  c["sphere_steps_per_s"] = spheres * steps / seconds;
  c["step_ms"] = per_step_ms(seconds);  // wall per DEM step, the FE step amortised
  c["dem_ms"] = per_step_ms(after.dem_s - before.dem_s);
  c["fe_ms"] = per_step_ms(after.fe_s - before.fe_s);
  // The DEM step's phases [ms per DEM step] (wall, unless "cpu": summed over the parts).
  c["integration_ms"] = per_step_ms(a.integration - b.integration);
  c["builds_ms"] = per_step_ms(a.neighbor_builds - b.neighbor_builds);
  c["force_pass_ms"] = per_step_ms(a.force_pass - b.force_pass);
  const std::vector<double> pair = minus(a.pair_loop, b.pair_loop);
  const std::vector<double> busy = minus(a.part_busy, b.part_busy);
  c["pair_loop_cpu_ms"] = per_step_ms(granular::StepTimings::total(pair));
  const std::vector<double> contacts = minus(a.boundary_contacts, b.boundary_contacts);
  const std::vector<double> reactions = minus(a.boundary_reactions, b.boundary_reactions);
  const std::vector<double> hooks = minus(a.boundary_hooks, b.boundary_hooks);
  const auto at = [](const std::vector<double>& v, int i) {
    return i >= 0 && static_cast<std::size_t>(i) < v.size() ? v[static_cast<std::size_t>(i)] : 0.0;
  };
  const int fi = track.coupled_model().interface_index(), si = track.sleeper_boundary();
  c["interface_narrow_cpu_ms"] = per_step_ms(at(contacts, fi));
  c["interface_nodal_cpu_ms"] = per_step_ms(at(reactions, fi));
  c["interface_motion_ms"] = per_step_ms(at(hooks, fi));
  c["sleeper_cpu_ms"] = per_step_ms(at(contacts, si) + at(reactions, si) + at(hooks, si));
  double walls = 0.0;
  for (int k = 0; k < static_cast<int>(hooks.size()); ++k)
    if (k != fi && k != si) walls += at(contacts, k) + at(reactions, k) + at(hooks, k);
  c["walls_cpu_ms"] = per_step_ms(walls);
  // Rebuilds and the balance of the force pass's parts (one per thread).
  const auto builds = static_cast<double>(a.builds - b.builds);
  c["builds"] = builds;
  c["steps_per_build"] = builds > 0.0 ? steps / builds : steps;
  double busy_max = 0.0, busy_sum = 0.0;
  for (const double x : busy) {
    busy_max = std::max(busy_max, x);
    busy_sum += x;
  }
  const double pass = a.force_pass - b.force_pass;
  c["part_imbalance"] =
      busy_sum > 0.0 ? busy_max * static_cast<double>(busy.size()) / busy_sum : 1.0;
  c["force_pass_wait_share"] = pass > 0.0 && !busy.empty()
                                   ? 1.0 - busy_sum / (static_cast<double>(busy.size()) * pass)
                                   : 0.0;
  // The bed against the dense pack: candidate pairs, cell size, contacts.
  const granular::NeighborStats ns = eng.neighbor_stats();
  double r_max = 0.0, r_min = 1e300;
  for (const double r : eng.sphere_radii()) {
    r_max = std::max(r_max, r);
    r_min = std::min(r_min, r);
  }
  c["pairs_per_sphere"] = ns.mean_neighbors;
  c["cell_size_m"] = 2.0 * r_max + ns.skin;
  c["skin_m"] = ns.skin;
  c["r_max_over_r_min"] = r_max / r_min;
  std::size_t sphere_contacts = 0, boundary_contacts = 0;
  for (const auto& ct : eng.contacts()) (ct.sphere_b >= 0 ? sphere_contacts : boundary_contacts)++;
  c["contacts_per_sphere"] = static_cast<double>(sphere_contacts) / spheres;
  c["boundary_contact_share"] =
      static_cast<double>(boundary_contacts) /
      static_cast<double>(std::max<std::size_t>(1, sphere_contacts + boundary_contacts));
  // Outputs and checkpoints, once each, amortised over their intervals: a time-series
  // row every output.csv_interval of simulated time; a checkpoint (saved in memory)
  // every output.checkpoint_interval of wall time.
  std::vector<double> row;
  auto t0 = std::chrono::steady_clock::now();
  track.sample(row);
  const double sample_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  app::Checkpoint ck;
  t0 = std::chrono::steady_clock::now();
  track.save(ck);
  const double save_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double csv_steps = p.scenario.output.csv_interval / eng.time_step();
  c["sample_ms"] = 1e3 * sample_s;
  c["outputs_share"] = sample_s / (csv_steps * seconds / steps);
  c["checkpoint_ms"] = 1e3 * save_s;
  c["prepare_s"] = p.prepare_s;
  // The timed window of the loaded stage [s] and the largest sleeper load in it [N].
  c["t_begin_s"] = t_begin;
  c["t_end_s"] = track.time();
  double peak = 0.0;
  if (p.scenario.load)
    for (int k = 0; k <= 200; ++k)
      peak = std::max(peak, p.scenario.load->force(t_begin + (track.time() - t_begin) * k / 200.0));
  c["peak_load_n"] = peak;
}

BENCHMARK(BM_TrackLoadedStep)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->Iterations(1);

}  // namespace
