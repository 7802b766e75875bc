#pragma once
/// \file
/// Run control: versioned, checksummed, atomically written checkpoints;
/// SIGINT/SIGTERM handling; blow-up detection (the progress line: progress_line.hpp).

#include <cstdint>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "trackbed/core/binary_io.hpp"

namespace trackbed::app {

/// The checkpoint sections' byte buffers (trackbed/core/binary_io.hpp).
using core::ByteReader;
using core::ByteWriter;

/// CRC-32 (IEEE 802.3 polynomial) of a byte string.
[[nodiscard]] std::uint32_t crc32(const std::string& bytes);

/// A checkpoint: named binary sections (one per stage or subsystem).
/// File layout: magic "TRKBCKPT", format version (u32), section count, then
/// per section name + bytes, then the CRC-32 of everything before it.
struct Checkpoint {
  /// Current file format version; older or newer files are refused.
  static constexpr std::uint32_t kVersion = 1;
  std::map<std::string, std::string> sections;  ///< section name -> bytes

  /// Writes atomically (path.tmp then rename), so a crash never leaves a torn file.
  void save(const std::filesystem::path& path) const;
  /// Reads and verifies magic, version and checksum; throws with the reason and the fix.
  static Checkpoint load(const std::filesystem::path& path);
  /// The section `name`; throws if absent.
  [[nodiscard]] const std::string& section(const std::string& name) const;
};

/// Installs SIGINT/SIGTERM handlers that only set a flag (async-signal-safe).
void install_stop_handlers();
/// True once SIGINT or SIGTERM arrived (a second signal restores the default action).
[[nodiscard]] bool stop_requested();

/// Thrown when the run goes unphysical; what() names the likely cause and fix.
class BlowupError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Watches NaN, runaway kinetic energy and sphere overlaps (issue 7 item 10).
struct BlowupGuard {
  double max_overlap_ratio = 0.1;  ///< largest allowed overlap / smaller radius [-]
  double energy_growth = 1e3;      ///< kinetic energy may not exceed this x the work bound [-]
  /// The scenario key that sets the DEM time step, named in the advice:
  /// time.dem_dt_factor (eq. 7-8), or time.dt where a DEM-only scenario gives the step.
  std::string time_step_key = "time.dem_dt_factor";
  /// Checks one state; `work_bound` [J] is an upper bound of the energy put in so far
  /// (gravity, loads); throws BlowupError with cause and fix.
  void check(double time, double kinetic_energy, double work_bound, double max_overlap_ratio_seen,
             bool finite) const;
};

}  // namespace trackbed::app
