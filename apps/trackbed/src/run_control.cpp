#include "trackbed/app/run_control.hpp"

#include "trackbed/app/output.hpp"

#include <fmt/format.h>

#include <array>
#include <atomic>
#include <cmath>
#include <csignal>
#include <fstream>
#include <sstream>
#include <utility>

namespace trackbed::app {

std::uint32_t crc32(const std::string& bytes) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  std::uint32_t c = 0xFFFFFFFFu;
  for (unsigned char b : bytes) c = table[(c ^ b) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

namespace {
constexpr char kMagic[8] = {'T', 'R', 'K', 'B', 'C', 'K', 'P', 'T'};
}

void Checkpoint::save(const std::filesystem::path& path) const {
  ByteWriter w;
  for (char c : kMagic) w.put(c);
  w.put<std::uint32_t>(kVersion);
  w.put<std::uint64_t>(sections.size());
  for (const auto& [name, bytes] : sections) {
    w.put_string(name);
    w.put_string(bytes);
  }
  const std::uint32_t crc = crc32(w.bytes());
  w.put(crc);
  write_file_atomic(path, w.bytes());
}

Checkpoint Checkpoint::load(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw std::runtime_error(fmt::format(
        "no checkpoint at '{}'; run without --resume to start from the beginning", path.string()));
  }
  std::stringstream ss;
  ss << in.rdbuf();
  std::string all = ss.str();
  if (all.size() < sizeof(kMagic) + 8 || all.compare(0, 8, std::string(kMagic, 8)) != 0) {
    throw std::runtime_error(fmt::format("'{}' is not a trackbed checkpoint", path.string()));
  }
  std::uint32_t stored = 0;
  std::memcpy(&stored, all.data() + all.size() - 4, 4);
  all.resize(all.size() - 4);
  if (crc32(all) != stored) {
    throw std::runtime_error(fmt::format(
        "checkpoint '{}' is corrupt (checksum mismatch); delete it and run without --resume",
        path.string()));
  }
  ByteReader r(all);
  for (std::size_t i = 0; i < 8; ++i) (void)r.get<char>();
  const auto version = r.get<std::uint32_t>();
  if (version != kVersion) {
    throw std::runtime_error(fmt::format(
        "checkpoint '{}' has format version {}, this trackbed reads version {}; rerun without "
        "--resume",
        path.string(), version, kVersion));
  }
  Checkpoint c;
  const auto n = r.get<std::uint64_t>();
  for (std::uint64_t i = 0; i < n; ++i) {
    std::string name = r.get_string();
    c.sections[name] = r.get_string();
  }
  return c;
}

const std::string& Checkpoint::section(const std::string& name) const {
  const auto it = sections.find(name);
  if (it == sections.end()) {
    throw std::runtime_error(fmt::format(
        "checkpoint has no section '{}' (written by another scenario kind?); run without --resume",
        name));
  }
  return it->second;
}

namespace {
std::atomic<int> g_stop{0};
extern "C" void on_stop_signal(int sig) {
  if (g_stop.fetch_add(1) > 0) {
    // Second signal: the user insists; fall back to the default action.
    std::signal(sig, SIG_DFL);
    std::raise(sig);
  }
}
}  // namespace

void install_stop_handlers() {
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGTERM, on_stop_signal);
}
bool stop_requested() { return g_stop.load() > 0; }

void BlowupGuard::check(double time, double kinetic_energy, double work_bound, double overlap_seen,
                        bool finite) const {
  if (!finite || !std::isfinite(kinetic_energy)) {
    throw BlowupError(fmt::format(
        "blow-up at t = {:.6g} s: NaN or infinite state. Likely cause: time step too large for "
        "the contact stiffness (lower {}{}) or an FE/DEM step ratio too large for the interface "
        "(lower time.fe_dem_ratio)",
        time, time_step_key, time_step_key == "time.dem_dt_factor" ? ", e.g. 0.1" : ""));
  }
  if (overlap_seen > max_overlap_ratio) {
    throw BlowupError(fmt::format(
        "blow-up at t = {:.6g} s: a sphere overlap reached {:.3g} of the smaller radius (limit "
        "{:.3g}). Likely cause: contact stiffness too low for the load (raise young_modulus / "
        "normal_stiffness), or the time step too large (lower {})",
        time, overlap_seen, max_overlap_ratio, time_step_key));
  }
  if (work_bound > 0 && kinetic_energy > energy_growth * work_bound) {
    throw BlowupError(fmt::format(
        "blow-up at t = {:.6g} s: kinetic energy {:.3g} J exceeds {:.0f}x the work put in "
        "({:.3g} J). Likely cause: the explicit time step is unstable (lower {}) or the FE/DEM "
        "subcycling feeds energy in (lower time.fe_dem_ratio)",
        time, kinetic_energy, energy_growth, work_bound, time_step_key));
  }
}

}  // namespace trackbed::app
