#pragma once
/// \file
/// Run control: versioned, checksummed, atomically written checkpoints;
/// SIGINT/SIGTERM handling; blow-up detection (the progress line: progress_line.hpp).

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace trackbed::app {

/// Appends plain values to a byte buffer (little-endian host layout).
class ByteWriter {
 public:
  /// Appends a trivially copyable value.
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    append(&v, sizeof(T));
  }
  /// Appends a vector of trivially copyable values, with its length.
  template <class T>
  void put_vector(const std::vector<T>& v) {
    put<std::uint64_t>(v.size());
    append(v.data(), v.size() * sizeof(T));
  }
  /// Appends a string with its length.
  void put_string(const std::string& s) {
    put<std::uint64_t>(s.size());
    append(s.data(), s.size());
  }
  /// The bytes so far.
  [[nodiscard]] const std::string& bytes() const { return bytes_; }

 private:
  void append(const void* p, std::size_t n) {
    if (n == 0) return;
    const std::size_t at = bytes_.size();
    bytes_.resize(at + n);
    std::memcpy(bytes_.data() + at, p, n);
  }
  std::string bytes_;
};

/// Reads what ByteWriter wrote; throws std::runtime_error when the data run out.
class ByteReader {
 public:
  /// Reads from `bytes` (not copied; must outlive the reader).
  explicit ByteReader(const std::string& bytes) : bytes_(bytes) {}
  /// Reads one value.
  template <class T>
  T get() {
    static_assert(std::is_trivially_copyable_v<T>);
    need(sizeof(T));
    T v;
    std::memcpy(&v, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  /// Reads a vector.
  template <class T>
  std::vector<T> get_vector() {
    const auto n = get<std::uint64_t>();
    need(n * sizeof(T));
    std::vector<T> v(n);
    if (n) std::memcpy(v.data(), bytes_.data() + pos_, n * sizeof(T));
    pos_ += n * sizeof(T);
    return v;
  }
  /// Reads a string.
  std::string get_string() {
    const auto n = get<std::uint64_t>();
    need(n);
    std::string s = bytes_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  /// True when every byte was read.
  [[nodiscard]] bool done() const { return pos_ == bytes_.size(); }

 private:
  void need(std::size_t n) const {
    if (pos_ + n > bytes_.size()) throw std::runtime_error("checkpoint section is truncated");
  }
  const std::string& bytes_;
  std::size_t pos_ = 0;
};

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
/// True once SIGINT or SIGTERM arrived (or request_stop was called).
[[nodiscard]] bool stop_requested();
/// Sets the stop flag (tests; a second signal restores the default action).
void request_stop();
/// Clears the stop flag (tests).
void clear_stop();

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
