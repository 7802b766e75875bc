#pragma once
/// \file
/// Result writers: CSV time series, summary.json and summary.txt. The ParaView
/// particle and force-chain files are trackbed::granular's (particle_vtk.hpp),
/// the PVD time collections trackbed::continuum::PvdCollection's. Every write
/// is checked: a failed one throws WriteError naming the file.

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace trackbed::app {

/// A CSV time series with a fixed header; every value printed with 17
/// significant digits so that restarts compare bit for bit.
class TimeSeriesCsv {
 public:
  /// Creates (truncates) `path` and writes the header, or, with `resume_offset` > 0,
  /// keeps the first `resume_offset` bytes (the state at the checkpoint) and appends.
  TimeSeriesCsv(const std::filesystem::path& path, std::vector<std::string> columns,
                std::uintmax_t resume_offset = 0);
  /// Appends one row; the size must match the header (std::logic_error
  /// otherwise). Throws WriteError naming the file when the stream failed.
  void row(std::span<const double> values);
  /// Flushes and returns the current file size [bytes] (recorded in
  /// checkpoints); throws WriteError naming the file when the flush failed.
  std::uintmax_t flush();
  /// Flushes and closes the file, then checks that it holds every byte
  /// written [bytes] (a full disk can leave it short or empty); throws
  /// WriteError naming the file otherwise. Later calls do nothing.
  void close();
  /// Bytes written so far (header and rows, those of an earlier segment included).
  [[nodiscard]] std::uintmax_t bytes() const { return bytes_; }
  /// Column names.
  [[nodiscard]] const std::vector<std::string>& columns() const { return columns_; }

 private:
  /// Throws WriteError for the failed `what` ("write", "flush", "close").
  [[noreturn]] void fail(const char* what) const;
  std::filesystem::path path_;
  std::vector<std::string> columns_;
  std::ofstream out_;
  std::uintmax_t bytes_ = 0;
  bool closed_ = false;
};

/// Numbers of a finished (or interrupted) run, written as summary.json and summary.txt.
struct RunSummary {
  std::string scenario;  ///< scenario name
  std::string kind;      ///< model kind
  std::string version;   ///< trackbed version
  /// "running" (written when a run starts: a folder that still says so after
  /// the run is gone belongs to a run that was killed or crashed), then how it
  /// ended: "completed", "interrupted" (checkpoint written), "blow-up",
  /// "failed" (the reason in notes), or a diagnosed model failure such as
  /// "bearing failure".
  std::string status = "completed";
  std::string notes;                            ///< what the run could and could not do
  int cycles = 0;                               ///< load cycles completed
  double load_period_s = 0.0;                   ///< duration of one load cycle [s] (0: no load)
  std::vector<double> sleeper_settlement_m;     ///< sleeper settlement at the end of each cycle [m]
  std::vector<double> embankment_settlement_m;  ///< mean embankment-top settlement per cycle [m]
  std::vector<double> foundation_settlement_m;  ///< mean foundation-top settlement per cycle [m]
  std::vector<std::pair<std::string, double>> max_stress_pa;  ///< largest stress per layer [Pa]
  double plastic_zone_depth_m = 0.0;    ///< depth below the embankment top of yielded points [m]
  double plastic_zone_volume_m3 = 0.0;  ///< volume of yielded Gauss points [m^3]
  double wall_time_s = 0.0;             ///< wall time of the run [s]
  double sphere_steps_per_s = 0.0;      ///< the loaded stage's DEM throughput [sphere-steps/s]
  /// Wall time per load cycle of the loaded stage, the preparation stages
  /// (templates, mesh, pour, seating) excluded [s]; a resumed run counts the
  /// cycles of its own segment.
  double wall_time_per_cycle_s = 0.0;
  /// Wall time of the preparation stages of this run segment (templates, FE
  /// mesh and geostatic state, pour and settle or its cache, seating) [s].
  double prepare_time_s = 0.0;
  int threads = 1;              ///< OpenMP threads
  std::uint64_t spheres = 0;    ///< spheres in the model
  std::uint64_t clumps = 0;     ///< clumps in the model
  double dem_mass_kg = 0.0;     ///< mass of the DEM particles (the ballast) [kg]
  std::uint64_t elements = 0;   ///< FE elements
  std::uint64_t dem_steps = 0;  ///< DEM steps taken
  std::uint64_t fe_steps = 0;   ///< FE steps taken
  double dem_dt_s = 0.0;        ///< DEM step [s]
  /// Wall time of the loaded stage by part (e.g. "dem" with its boundaries and
  /// the FE interface, "fe" the Newmark steps) [s]; a resumed run counts from
  /// its restart. Empty for models without such parts.
  std::vector<std::pair<std::string, double>> time_split_s;
  std::vector<std::pair<std::string, std::string>> files;  ///< (what, relative path) written
  /// Further named results of a model, each a top-level key of summary.json
  /// whose name ends in its unit (e.g. "bed_core_porosity", "stones_lost").
  std::vector<std::pair<std::string, double>> values;
  /// Further named series (e.g. per-cycle settlement of each observation
  /// point), each a top-level array of summary.json; unit in the name.
  std::vector<std::pair<std::string, std::vector<double>>> series;
  /// Further named texts (e.g. the bed's settling verdict).
  std::vector<std::pair<std::string, std::string>> texts;
};

/// Writes summary.json into `dir`.
void write_summary_json(const std::filesystem::path& dir, const RunSummary& s);
/// Writes the human-readable summary.txt into `dir` and returns its text.
std::string write_summary_text(const std::filesystem::path& dir, const RunSummary& s);

/// A result file that could not be written (disk full, no permission, a
/// folder in its place); what() names the file, the system's reason and what
/// was kept.
class WriteError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Writes `bytes` to `path` atomically: a temporary file `path`.tmp in the same
/// folder, written, flushed and closed with every step checked, then renamed
/// over `path`. On any failure the temporary file is removed, `path` keeps its
/// previous content, and WriteError names the file and the reason.
void write_file_atomic(const std::filesystem::path& path, const std::string& bytes);

}  // namespace trackbed::app
