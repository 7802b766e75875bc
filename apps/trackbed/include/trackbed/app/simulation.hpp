#pragma once
/// \file
/// The model behind a run: one interface for the DEM-only, FEM-only and
/// coupled track models, so that the run loop (outputs, checkpoints, progress,
/// blow-up detection) is written once (runner.cpp).

#include "trackbed/app/output.hpp"
#include "trackbed/app/progress_line.hpp"
#include "trackbed/app/run_control.hpp"
#include "trackbed/app/scenario.hpp"

#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace trackbed::app {

/// Where a model writes and what it may reuse.
struct SimulationContext {
  std::filesystem::path out_dir;    ///< results folder
  std::filesystem::path cache_dir;  ///< cache of expensive stages (templates, settled packs)
  int threads = 1;                  ///< OpenMP threads
};

/// A physical failure the model diagnosed (e.g. the embankment squeezing out
/// under a load above its bearing capacity): the run ends with `status()` in
/// its summary and the message, not as a blow-up or a solver error.
class ModelFailure : public std::runtime_error {
 public:
  /// `status` goes into summary.json ("bearing failure"); `message` says what
  /// was seen, why, and what to change.
  ModelFailure(std::string status, const std::string& message)
      : std::runtime_error(message), status_(std::move(status)) {}
  /// The run status this failure ends the run with.
  [[nodiscard]] const std::string& status() const { return status_; }

 private:
  std::string status_;
};

/// A model that advances in time and reports results.
class Simulation {
 public:
  virtual ~Simulation();
  /// Runs the preparation stages (mesh, geostatic, pour and settle, seating);
  /// afterwards time() is the start of the loaded stage (0).
  virtual void prepare(ProgressLine& progress) = 0;
  /// Runs the preparation stages that a resume from `checkpoint` needs: those
  /// whose results the checkpoint does not hold (load() follows). The default
  /// runs them all (prepare()); a model whose checkpoint holds the results of a
  /// costly stage (the track model's seating) skips that stage.
  virtual void prepare_to_resume(ProgressLine& progress, const Checkpoint& checkpoint) {
    (void)checkpoint;
    prepare(progress);
  }
  /// Advances to simulated time `t` [s] of the loaded stage (t > time()).
  virtual void advance_to(double t) = 0;
  /// Current simulated time of the loaded stage [s].
  [[nodiscard]] virtual double time() const = 0;
  /// Granularity of advance_to [s]: afterwards time() is within half of it of the target.
  [[nodiscard]] virtual double time_step() const = 0;
  /// Names of the time-series columns (the first is "time_s").
  [[nodiscard]] virtual std::vector<std::string> columns() const = 0;
  /// Current values of those columns.
  virtual void sample(std::vector<double>& row) const = 0;
  /// Writes the ParaView frames of index `frame` into the out folder and
  /// registers them in the model's PVD collections.
  virtual void write_frame(int frame) = 0;
  /// Throws BlowupError if the state is unphysical.
  virtual void check_health() const = 0;
  /// Saves the dynamic state into checkpoint sections.
  virtual void save(Checkpoint& checkpoint) const = 0;
  /// Restores the dynamic state (the model was built and prepared identically).
  virtual void load(const Checkpoint& checkpoint) = 0;
  /// Resume: keeps the first `frames` entries of each ParaView collection the
  /// earlier run segment wrote (the frames before its checkpoint), so that the
  /// collections list every frame of the whole run. Throws std::runtime_error
  /// naming the .pvd when the folder holds fewer.
  virtual void restore_frames(std::int64_t frames) = 0;
  /// Called at the end of every load cycle `cycle` (1-based).
  virtual void end_cycle(int cycle) = 0;
  /// Fills the model-specific parts of the summary.
  virtual void summarize(RunSummary& summary) const = 0;
  /// Sphere-steps taken so far (for throughput).
  [[nodiscard]] virtual double sphere_steps() const { return 0.0; }
  /// True if the preparation stages ran from a checkpoint-compatible state
  /// (load() may be called after prepare()).
  [[nodiscard]] virtual std::string stage() const { return "load"; }
};

/// Builds the model of a scenario kind; throws std::runtime_error naming what
/// is missing when a kind cannot be built.
[[nodiscard]] std::unique_ptr<Simulation> make_simulation(const Scenario& scenario,
                                                          const SimulationContext& context);

}  // namespace trackbed::app
