#pragma once
/// \file
/// Running a scenario: the stages of each model kind, outputs, checkpoints,
/// progress and blow-up detection (issue 7 items 6–10).

#include "trackbed/app/output.hpp"
#include "trackbed/app/scenario.hpp"

#include <filesystem>
#include <string>

namespace trackbed::app {

/// Command-line options of `trackbed run`.
struct RunOptions {
  int threads = 0;                ///< OpenMP threads (0: OMP default)
  std::filesystem::path out_dir;  ///< results folder (default out/<scenario name>)
  bool resume = false;            ///< continue from out_dir/checkpoint.bin
  bool quiet = false;             ///< no console log below warnings (tests)
  /// Stop (as on SIGINT, with a checkpoint) once the loaded stage reaches this
  /// simulated time [s]; < 0: never. Used by the restart-equivalence test.
  double stop_at_time = -1.0;
  bool figures = true;  ///< allow the PNG step (also needs output.figures)
  /// Cache of the expensive stages (templates, settled packs); empty: out_dir/cache.
  /// Runs of the same model may share one.
  std::filesystem::path cache_dir;
};

/// Exit codes of a run.
enum RunStatus : int {
  kRunCompleted = 0,     ///< finished
  kRunFailed = 1,        ///< refused input or an error
  kRunBlowup = 2,        ///< stopped by blow-up detection
  kRunInterrupted = 130  ///< SIGINT/SIGTERM (or stop_at_time): checkpoint written
};

/// Runs a validated scenario; returns the status and fills `summary`.
/// Throws std::exception for input it cannot run (message says what and how to fix).
RunStatus run_scenario(const Scenario& scenario, const RunOptions& options, RunSummary& summary);

/// The number of processes an MPI launcher started this one among (mpiexec -n N
/// with OpenMPI sets OMPI_COMM_WORLD_SIZE, MPICH's Hydra PMI_SIZE), or 1 when it
/// was not started by one. `trackbed run` refuses N > 1: the app does not yet
/// decompose its model over ranks (issue 22), and N copies of one serial run would
/// write the same files at once.
[[nodiscard]] int mpi_launch_size();

/// `trackbed check`: the resolved model (counts, time step, estimated run time) as text.
[[nodiscard]] std::string describe_scenario(const Scenario& scenario);

}  // namespace trackbed::app
