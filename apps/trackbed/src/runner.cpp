#include "trackbed/app/runner.hpp"

#include "trackbed/app/output.hpp"
#include "trackbed/app/progress_line.hpp"
#include "trackbed/app/run_control.hpp"
#include "trackbed/app/simulation.hpp"
#include "trackbed/app/wait_policy.hpp"

#include <fmt/format.h>
#include <omp.h>
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <sys/ioctl.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <sstream>

namespace trackbed::app {

Simulation::~Simulation() = default;

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

/// Routes spdlog (ours and the libraries') to the console, above the
/// progress line, and to run.log while a run lasts.
class RunLogging {
 public:
  RunLogging(const fs::path& dir, bool quiet, std::shared_ptr<StatusLine> status)
      : previous_(spdlog::default_logger()) {
    auto console = std::make_shared<AboveStatusLineSink>(
        std::make_shared<spdlog::sinks::stderr_color_sink_mt>(), std::move(status));
    console->set_level(quiet ? spdlog::level::warn : spdlog::level::info);
    auto file =
        std::make_shared<spdlog::sinks::basic_file_sink_mt>((dir / "run.log").string(), false);
    file->set_level(spdlog::level::debug);
    auto logger =
        std::make_shared<spdlog::logger>("trackbed", spdlog::sinks_init_list{console, file});
    logger->set_level(spdlog::level::debug);
    logger->flush_on(spdlog::level::info);
    spdlog::set_default_logger(logger);
    file_ = std::make_shared<spdlog::logger>("trackbed", file);
    // A failed write of run.log (spdlog reports it to this handler, not to
    // the caller) is recorded, said once on the console, and fails the run
    // at its end (run_scenario).
    auto on_error = [failure = failure_](const std::string& message) {
      const std::lock_guard lock(failure->mutex);
      if (!failure->message.empty()) return;
      failure->message = message;
      std::fprintf(stderr, "\ntrackbed: a write of run.log failed: %s\n", message.c_str());
    };
    logger->set_error_handler(on_error);
    file_->set_error_handler(on_error);
  }
  /// The first failed write of run.log ("" if none).
  [[nodiscard]] std::string failure() const {
    const std::lock_guard lock(failure_->mutex);
    return failure_->message;
  }
  /// Writes an error into run.log only (the caller prints it on the console).
  void file_error(const std::string& message) {
    file_->error("{}", message);
    file_->flush();
  }
  ~RunLogging() {
    spdlog::default_logger()->flush();
    spdlog::set_default_logger(previous_);
  }
  RunLogging(const RunLogging&) = delete;
  RunLogging& operator=(const RunLogging&) = delete;

 private:
  struct Failure {
    std::mutex mutex;
    std::string message;
  };
  std::shared_ptr<spdlog::logger> previous_;
  std::shared_ptr<spdlog::logger> file_;  ///< run.log alone
  std::shared_ptr<Failure> failure_ = std::make_shared<Failure>();
};

/// Hands the allocator's free memory back to the system. A checkpoint builds
/// its file in memory (a few times the state's size) and frees it; glibc
/// keeps such blocks in its heap, so without this a long run's resident
/// memory climbed by a checkpoint's size every few checkpoints (the tiny
/// track: 17 to 22 MB over 20 cycles with a checkpoint every 0.2 s; issue 18).
void release_free_memory() {
#ifdef __GLIBC__
  malloc_trim(0);
#endif
}

/// The console's width in characters less one (a full-width line wraps on
/// some terminals), 100 when stderr is not a terminal.
int terminal_width() {
  winsize w{};
  if (isatty(STDERR_FILENO) != 0 && ioctl(STDERR_FILENO, TIOCGWINSZ, &w) == 0 && w.ws_col > 20)
    return w.ws_col - 1;
  return 100;
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Times within a cycle of the smallest and largest load (for frames at load extremes).
std::pair<double, double> load_extremes(const LoadHistory& load, double t0) {
  const double T = load.period();
  const int n = 4000;
  double tmin = t0, tmax = t0, fmin = load.force(t0), fmax = fmin;
  for (int i = 1; i < n; ++i) {
    const double t = t0 + T * i / n;
    const double f = load.force(t);
    if (f < fmin) {
      fmin = f;
      tmin = t;
    }
    if (f > fmax) {
      fmax = f;
      tmax = t;
    }
  }
  return {tmin - t0, tmax - t0};
}

/// State of the run loop itself, saved in the "runner" checkpoint section.
struct LoopState {
  std::int64_t csv_index = 0;    ///< rows written
  std::int64_t frame_index = 0;  ///< frames written (index into the frame schedule)
  std::int32_t cycle = 0;        ///< cycles completed
  std::uint64_t csv_bytes = 0;   ///< CSV size at the checkpoint
  double wall_before = 0.0;      ///< wall time of earlier run segments [s]
  double sphere_steps_before = 0.0;
};

}  // namespace

namespace {

/// The run in its folder (logging set up, the folder marked as running);
/// returns the status it ended with after writing its summary, or throws for
/// what it cannot run (run_scenario records that).
RunStatus run_in_folder(const Scenario& s, const RunOptions& o, const fs::path& out,
                        Clock::time_point start, RunSummary& summary,
                        std::shared_ptr<StatusLine> status) {
  const int threads = summary.threads;
  spdlog::info("trackbed {}: scenario '{}' ({}) from {}, {} thread(s), results in {}",
               TRACKBED_VERSION, s.name, s.kind, s.file.string(), threads, out.string());
  spdlog::info("OpenMP wait policy: {}", wait_policy_description());
  if (s.load) spdlog::info("load: {}", s.load->describe());

  SimulationContext ctx{out, o.cache_dir.empty() ? out / "cache" : o.cache_dir, threads};
  fs::create_directories(ctx.cache_dir);
  std::unique_ptr<Simulation> sim = make_simulation(s, ctx);
  ProgressLine progress(isatty(STDERR_FILENO) != 0 && !o.quiet, 5.0, {}, std::move(status));

  const fs::path ckpt_path = out / "checkpoint.bin";
  const std::string scenario_id =
      fmt::format("{:08x}", crc32(read_text(s.file) + s.kind + std::to_string(threads)));
  LoopState loop;
  std::optional<Checkpoint> resume_from;
  if (o.resume) {
    resume_from = Checkpoint::load(ckpt_path);
    if (resume_from->section("scenario") != scenario_id) {
      throw std::runtime_error(fmt::format(
          "resume: the checkpoint in '{}' was written for another scenario file or thread count; "
          "run with the same scenario and --threads, or without --resume",
          ckpt_path.string()));
    }
  }

  try {
    if (resume_from) {
      sim->prepare_to_resume(progress, *resume_from);
    } else {
      sim->prepare(progress);
    }
  } catch (const std::exception& e) {
    // A preparation stage refused to go on (e.g. a bed not at rest): the run
    // ends as failed, with the reason in the summary and the log.
    progress.finish();
    spdlog::error("{}", e.what());
    summary.status = "failed";
    summary.notes = e.what();
    summary.wall_time_s = std::chrono::duration<double>(Clock::now() - start).count();
    summary.prepare_time_s = summary.wall_time_s;
    summary.files.emplace_back("log", "run.log");
    write_summary_json(out, summary);
    write_summary_text(out, summary);
    return kRunFailed;
  }
  if (resume_from) {
    sim->load(*resume_from);
    ByteReader r(resume_from->section("runner"));
    loop.csv_index = r.get<std::int64_t>();
    loop.frame_index = r.get<std::int64_t>();
    loop.cycle = r.get<std::int32_t>();
    loop.csv_bytes = r.get<std::uint64_t>();
    loop.wall_before = r.get<double>();
    loop.sphere_steps_before = r.get<double>();
    sim->restore_frames(loop.frame_index);
    spdlog::info("resumed from {} at t = {:.6g} s (cycle {})", ckpt_path.string(), sim->time(),
                 loop.cycle);
  }
  // The last good checkpoint of this run (its simulated time [s]): what a
  // failure can honestly say is kept.
  std::optional<double> good_checkpoint;
  if (resume_from) good_checkpoint = sim->time();
  const auto loaded_start = Clock::now();
  const double sphere_steps_at_start = sim->sphere_steps();  // of this process's loaded stage
  const double time_at_start = sim->time();
  // The progress line's pace: sphere-steps/s where there are spheres, else
  // (an FE-only model) FE steps/s.
  auto steps_per_s = [&] {
    const double wall =
        std::max(1e-9, std::chrono::duration<double>(Clock::now() - loaded_start).count());
    const double spheres = sim->sphere_steps() - sphere_steps_at_start;
    if (spheres > 0.0) return spheres / wall;
    return (sim->time() - time_at_start) / std::max(1e-300, sim->time_step()) / wall;
  };
  const int first_cycle = loop.cycle;
  summary.prepare_time_s = std::chrono::duration<double>(loaded_start - start).count();

  const double end = s.time.duration;
  const double dt_csv = s.output.csv_interval;
  const double period = s.load ? s.load->period() : end;
  const int cycles = s.load ? s.time.cycles : 0;
  // Frame schedule: every vtk_interval, or the load minimum and maximum of each cycle.
  std::vector<double> frames;
  if (s.output.vtk_interval > 0.0) {
    for (std::int64_t k = 0; k * s.output.vtk_interval <= end + 1e-12; ++k) {
      frames.push_back(static_cast<double>(k) * s.output.vtk_interval);
    }
  } else if (s.load) {
    for (int c = 0; c < std::max(cycles, 1); ++c) {
      const auto [tmin, tmax] = load_extremes(*s.load, c * period);
      frames.push_back(c * period + tmin);
      frames.push_back(c * period + tmax);
    }
    frames.push_back(end);  // and one after the last cycle
    std::sort(frames.begin(), frames.end());
    frames.erase(std::unique(frames.begin(), frames.end(),
                             [](double a, double b) { return std::abs(a - b) < 1e-12; }),
                 frames.end());
  } else {
    frames = {0.0, end};
  }
  frames.erase(
      std::remove_if(frames.begin(), frames.end(), [&](double t) { return t > end + 1e-12; }),
      frames.end());

  if (!resume_from && fs::exists(ckpt_path)) {
    // An earlier run's checkpoint no longer matches the outputs this run
    // replaces (a resume from it would splice two runs).
    fs::remove(ckpt_path);
    spdlog::info("removed the earlier run's checkpoint {}: this run replaces its outputs",
                 ckpt_path.string());
  }
  TimeSeriesCsv csv(out / "timeseries.csv", sim->columns(), resume_from ? loop.csv_bytes : 0);
  std::vector<double> row;
  // The run loop's own share of the loaded stage's wall time [s] (the summary's
  // time split, after the model's parts): samples, frames and cycle records;
  // health checks; checkpoints.
  double outputs_s = 0.0, health_s = 0.0, checkpoints_s = 0.0;
  auto seconds_since = [](Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
  };
  auto save_checkpoint = [&] {
    const auto t0 = Clock::now();
    Checkpoint c;
    c.sections["scenario"] = scenario_id;
    sim->save(c);
    ByteWriter w;
    w.put<std::int64_t>(loop.csv_index);
    w.put<std::int64_t>(loop.frame_index);
    w.put<std::int32_t>(loop.cycle);
    w.put<std::uint64_t>(csv.flush());
    w.put<double>(loop.wall_before + std::chrono::duration<double>(Clock::now() - start).count());
    w.put<double>(sim->sphere_steps());
    c.sections["runner"] = w.bytes();
    c.save(ckpt_path);  // atomic: on failure the previous one is untouched
    good_checkpoint = sim->time();
    spdlog::debug("checkpoint at t = {:.6g} s", sim->time());
    release_free_memory();
    checkpoints_s += seconds_since(t0);
  };
  // What a failed run leaves to continue from, said as it is.
  auto kept = [&] {
    return good_checkpoint
               ? fmt::format(
                     "the outputs so far and the last good checkpoint ({}, t = {:.5g} s) "
                     "are kept: continue with --resume once the cause is fixed",
                     ckpt_path.string(), *good_checkpoint)
               : fmt::format(
                     "the outputs so far are kept, but this run wrote no checkpoint "
                     "({} does not exist): rerun without --resume",
                     ckpt_path.string());
  };
  auto finish = [&](const std::string& status) {
    progress.finish();
    const double wall =
        loop.wall_before + std::chrono::duration<double>(Clock::now() - start).count();
    summary.status = status;
    summary.cycles = loop.cycle;
    summary.load_period_s = s.load ? s.load->period() : 0.0;
    summary.wall_time_s = wall;
    const double loaded = std::chrono::duration<double>(Clock::now() - loaded_start).count();
    summary.wall_time_per_cycle_s =
        loop.cycle > first_cycle ? loaded / (loop.cycle - first_cycle) : 0.0;
    // The loaded stage's pace (this process's part of it): the preparation's
    // pour and seating step other engines, at other steps.
    summary.sphere_steps_per_s =
        loaded > 0 ? (sim->sphere_steps() - sphere_steps_at_start) / loaded : 0.0;
    summary.files.emplace_back("time series", "timeseries.csv");
    summary.files.emplace_back("log", "run.log");
    sim->summarize(summary);
    summary.time_split_s.insert(summary.time_split_s.end(),
                                {{"outputs (samples, frames, cycle records)", outputs_s},
                                 {"health checks", health_s},
                                 {"checkpoints", checkpoints_s}});
    write_summary_json(out, summary);
    const std::string text = write_summary_text(out, summary);
    spdlog::info("summary ({}):\n{}", (out / "summary.txt").string(), text);
  };

  /// A failure of the loaded stage: its status, message and exit code.
  struct Failure {
    std::string status, message;
    RunStatus code;
  };
  std::optional<Failure> failure;
  auto last_ckpt = Clock::now();
  bool first_row = !resume_from;
  try {
    if (first_row) {
      sim->sample(row);
      csv.row(row);
      loop.csv_index = 1;
    }
    while (true) {
      const double t_csv = static_cast<double>(loop.csv_index) * dt_csv;
      const double t_frame = loop.frame_index < static_cast<std::int64_t>(frames.size())
                                 ? frames[static_cast<std::size_t>(loop.frame_index)]
                                 : INFINITY;
      const double t_cycle = loop.cycle < cycles ? (loop.cycle + 1) * period : INFINITY;
      const double eps = 0.5 * sim->time_step() + 1e-12;
      if (t_frame <= sim->time() + eps) {
        const auto t0 = Clock::now();
        sim->write_frame(static_cast<int>(loop.frame_index));
        outputs_s += seconds_since(t0);
        ++loop.frame_index;
        continue;
      }
      const double target = std::min({t_csv, t_frame, t_cycle, end});
      if (sim->time() >= end - eps && t_frame > end + 1e-12) break;
      if (target > sim->time() + eps) sim->advance_to(target);
      auto t0 = Clock::now();
      sim->check_health();
      health_s += seconds_since(t0);
      const double now = sim->time();
      if (now >= t_cycle - eps) {
        t0 = Clock::now();
        ++loop.cycle;
        sim->end_cycle(loop.cycle);
        spdlog::info("cycle {}/{} done at t = {:.4f} s", loop.cycle, cycles, now);
        outputs_s += seconds_since(t0);
      }
      if (now >= t_csv - eps || now >= end - eps) {
        t0 = Clock::now();
        sim->sample(row);
        csv.row(row);
        outputs_s += seconds_since(t0);
        ++loop.csv_index;
        if (!std::all_of(row.begin(), row.end(), [](double v) { return std::isfinite(v); })) {
          throw BlowupError(fmt::format(
              "blow-up at t = {:.6g} s: a time-series value is not finite. Likely cause: the time "
              "step is too large (lower time.dem_dt_factor) or the FE/DEM ratio too large (lower "
              "time.fe_dem_ratio)",
              now));
        }
        const double wall_since = std::chrono::duration<double>(Clock::now() - last_ckpt).count();
        const bool stop_here = o.stop_at_time >= 0.0 && now >= o.stop_at_time - eps;
        if (stop_requested() || stop_here) {
          save_checkpoint();
          csv.close();
          spdlog::warn("stopped at t = {:.6g} s: checkpoint {} written; continue with --resume",
                       now, ckpt_path.string());
          finish("interrupted");
          return kRunInterrupted;
        }
        if (wall_since >= s.output.checkpoint_interval) {
          save_checkpoint();
          last_ckpt = Clock::now();
        }
      }
      progress.update(sim->stage(), now, end, loop.cycle, cycles, steps_per_s());
    }
    save_checkpoint();
    csv.close();
  } catch (const ModelFailure& e) {
    failure = {e.status(), e.what(), kRunFailed};
  } catch (const BlowupError& e) {
    failure = {"blow-up", e.what(), kRunBlowup};
  } catch (const std::exception& e) {
    // A solver failure mid-run (e.g. the FE Newton did not converge) or a
    // write that failed (disk full): keep what was computed and say so.
    failure = {"failed", e.what(), kRunFailed};
  }
  if (failure) {
    // The time series as far as it got (its own failure is added to the
    // message, not thrown over the first one).
    try {
      csv.close();
    } catch (const std::exception& e) {
      failure->message += fmt::format("; also: {}", e.what());
    }
    spdlog::error("{}{}", failure->status == "failed" ? "" : failure->status + ": ",
                  failure->message);
    spdlog::error("the run stopped at t = {:.6g} s; {}", sim->time(), kept());
    summary.notes = failure->message + "; " + kept();
    finish(failure->status);
    return failure->code;
  }
  finish("completed");
  // Figures (issue 7 item 7) with Debian's matplotlib.
  if (o.figures && s.output.figures) {
    const fs::path script = fs::path(TRACKBED_SOURCE_DIR_APP) / "tools" / "plot_results.py";
    if (fs::exists(script) && fs::exists("/usr/bin/python3")) {
      const std::string cmd = fmt::format("/usr/bin/python3 '{}' '{}' > '{}' 2>&1", script.string(),
                                          out.string(), (out / "figures.log").string());
      if (std::system(cmd.c_str()) != 0) {
        spdlog::warn("figures: tools/plot_results.py failed; see {}",
                     (out / "figures.log").string());
      } else {
        spdlog::info("figures written to {}", (out / "figures").string());
      }
    }
  }
  return kRunCompleted;
}

}  // namespace

int mpi_launch_size() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"}) {
    const char* v = std::getenv(name);
    if (!v) continue;
    char* end = nullptr;
    const long n = std::strtol(v, &end, 10);
    if (end != v && *end == '\0' && n > 0) return static_cast<int>(n);
  }
  return 1;
}

RunStatus run_scenario(const Scenario& s, const RunOptions& o, RunSummary& summary) {
  const fs::path out = o.out_dir.empty() ? fs::path("out") / s.name : o.out_dir;
  fs::create_directories(out);
  auto status = std::make_shared<StatusLine>(stderr, terminal_width());
  RunLogging logging(out, o.quiet, status);
  if (o.threads > 0) omp_set_num_threads(o.threads);
  install_stop_handlers();
  const auto start = Clock::now();

  summary = RunSummary{};
  summary.scenario = s.name;
  summary.kind = s.kind;
  summary.version = TRACKBED_VERSION;
  summary.threads = omp_get_max_threads();
  // The folder is marked first: whatever summary an earlier run left is
  // replaced, and a run that dies without ending (killed, crashed) says so.
  summary.status = "running";
  summary.notes = fmt::format(
      "{} started; if no trackbed is running on this folder, it was killed or crashed: see "
      "run.log",
      o.resume ? "a resumed run" : "a run");
  summary.files.emplace_back("log", "run.log");
  try {
    write_summary_json(out, summary);
    write_summary_text(out, summary);
    summary.notes.clear();
    summary.files.clear();
    const RunStatus ended = run_in_folder(s, o, out, start, summary, status);
    if (const std::string f = logging.failure(); !f.empty()) {
      // Its results may be whole, but a run whose log is lost is not a success.
      summary.notes = fmt::format(
          "cannot write '{}': {}; the run ended '{}' and its other outputs are as it wrote them, "
          "but its log is incomplete (free disk space, then rerun){}",
          (out / "run.log").string(), f, summary.status,
          summary.notes.empty() ? "" : "; " + summary.notes);
      summary.status = "failed";
      spdlog::error("{}", summary.notes);
      write_summary_json(out, summary);
      write_summary_text(out, summary);
      return kRunFailed;
    }
    return ended;
  } catch (const std::exception& e) {
    // What the run could not run (refused input, a checkpoint of another
    // scenario, a failed write of the summary itself): the folder says so, and
    // run.log holds the message (the caller prints it on the console, on a
    // line of its own).
    status->finish();
    logging.file_error(e.what());
    summary.status = "failed";
    summary.notes = e.what();
    summary.wall_time_s = std::chrono::duration<double>(Clock::now() - start).count();
    summary.files = {{"log", "run.log"}};
    try {
      write_summary_json(out, summary);
      write_summary_text(out, summary);
    } catch (const std::exception& w) {
      logging.file_error(
          fmt::format("the failure could not be recorded in the summary: {}", w.what()));
    }
    throw;
  }
}

}  // namespace trackbed::app
