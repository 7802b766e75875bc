#include "trackbed/app/output.hpp"

#include "trackbed/core/atomic_file.hpp"
#include "trackbed/core/text_escape.hpp"

#include <fmt/format.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <stdexcept>

namespace trackbed::app {

namespace {

/// The system's reason for the last failed call ("No space left on device").
std::string last_error() { return errno != 0 ? std::strerror(errno) : "unknown error"; }

}  // namespace

TimeSeriesCsv::TimeSeriesCsv(const std::filesystem::path& path, std::vector<std::string> columns,
                             std::uintmax_t resume_offset)
    : path_(path), columns_(std::move(columns)) {
  if (resume_offset > 0) {
    std::error_code ec;
    const bool regular = std::filesystem::is_regular_file(path, ec);
    if (!regular || std::filesystem::file_size(path, ec) < resume_offset || ec) {
      throw std::runtime_error(fmt::format(
          "resume: '{}' is missing or shorter than at the checkpoint ({} bytes); the output "
          "folder does not belong to this checkpoint — run without --resume",
          path.string(), resume_offset));
    }
    std::filesystem::resize_file(path, resume_offset);
    errno = 0;
    out_.open(path, std::ios::binary | std::ios::app);
    if (!out_)
      throw WriteError(fmt::format("cannot open '{}' to append: {}", path.string(), last_error()));
    bytes_ = resume_offset;
  } else {
    errno = 0;
    out_.open(path, std::ios::binary | std::ios::trunc);
    if (!out_)
      throw WriteError(fmt::format("cannot create '{}': {} (check that its folder can be written)",
                                   path.string(), last_error()));
    std::string header;
    for (std::size_t i = 0; i < columns_.size(); ++i) header += (i ? "," : "") + columns_[i];
    header += '\n';
    out_ << header;
    bytes_ = header.size();
    // At once: a full disk shows before the run's first stage, not at its end.
    flush();
  }
}

void TimeSeriesCsv::fail(const char* what) const {
  throw WriteError(fmt::format(
      "{} of '{}' failed: {} (disk full?); the file holds fewer than the {} bytes written", what,
      path_.string(), last_error(), bytes_));
}

void TimeSeriesCsv::row(std::span<const double> values) {
  if (values.size() != columns_.size()) {
    throw std::logic_error(fmt::format("CSV '{}': row of {} values for {} columns", path_.string(),
                                       values.size(), columns_.size()));
  }
  if (closed_) throw std::logic_error(fmt::format("CSV '{}': row after close", path_.string()));
  std::string line;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i) line += ',';
    line += fmt::format("{:.17g}", values[i]);
  }
  line += '\n';
  errno = 0;
  out_ << line;
  bytes_ += line.size();
  if (!out_) fail("a write");
}

std::uintmax_t TimeSeriesCsv::flush() {
  if (closed_) return bytes_;
  errno = 0;
  out_.flush();
  if (!out_) fail("the flush");
  return bytes_;
}

void TimeSeriesCsv::close() {
  if (closed_) return;
  flush();
  closed_ = true;
  errno = 0;
  out_.close();
  if (!out_) fail("closing");
  // What reached the file: a file system that accepted the writes but kept
  // fewer bytes (or none) must not pass as a complete time series.
  std::error_code ec;
  if (std::filesystem::is_regular_file(path_, ec)) {
    const auto size = std::filesystem::file_size(path_, ec);
    if (ec || size != bytes_)
      throw WriteError(
          fmt::format("'{}' holds {} bytes after closing, {} were written (disk "
                      "full?); the time series is incomplete",
                      path_.string(), ec ? 0 : size, bytes_));
  }
}

void write_file_atomic(const std::filesystem::path& path, const std::string& bytes) {
  try {
    core::write_file_atomically(path, {bytes});
  } catch (const core::FileWriteError& e) {
    throw WriteError(e.what());
  }
}

namespace {

using core::json_escape;

std::string json_num(double v) { return std::isfinite(v) ? fmt::format("{:.10g}", v) : "null"; }

std::string json_array(const std::vector<double>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + json_num(v[i]);
  return s + "]";
}

}  // namespace

void write_summary_json(const std::filesystem::path& dir, const RunSummary& s) {
  std::string j = "{\n";
  j += fmt::format("  \"scenario\": \"{}\",\n  \"kind\": \"{}\",\n  \"version\": \"{}\",\n",
                   json_escape(s.scenario), json_escape(s.kind), json_escape(s.version));
  j += fmt::format("  \"status\": \"{}\",\n  \"notes\": \"{}\",\n", json_escape(s.status),
                   json_escape(s.notes));
  j += fmt::format("  \"cycles\": {},\n", s.cycles);
  j += fmt::format("  \"load_period_s\": {},\n", json_num(s.load_period_s));
  j += fmt::format("  \"sleeper_settlement_m\": {},\n", json_array(s.sleeper_settlement_m));
  j += fmt::format("  \"embankment_settlement_m\": {},\n", json_array(s.embankment_settlement_m));
  j += fmt::format("  \"foundation_settlement_m\": {},\n", json_array(s.foundation_settlement_m));
  j += "  \"max_stress_pa\": {";
  for (std::size_t i = 0; i < s.max_stress_pa.size(); ++i) {
    j += fmt::format("{}\"{}\": {}", i ? ", " : "", json_escape(s.max_stress_pa[i].first),
                     json_num(s.max_stress_pa[i].second));
  }
  j += "},\n";
  j += fmt::format("  \"plastic_zone_depth_m\": {},\n", json_num(s.plastic_zone_depth_m));
  j += fmt::format("  \"plastic_zone_volume_m3\": {},\n", json_num(s.plastic_zone_volume_m3));
  j += fmt::format("  \"wall_time_s\": {},\n", json_num(s.wall_time_s));
  j += fmt::format("  \"wall_time_per_cycle_s\": {},\n", json_num(s.wall_time_per_cycle_s));
  j += fmt::format("  \"prepare_time_s\": {},\n", json_num(s.prepare_time_s));
  j += fmt::format("  \"sphere_steps_per_s\": {},\n", json_num(s.sphere_steps_per_s));
  j += fmt::format("  \"threads\": {},\n", s.threads);
  j += fmt::format("  \"spheres\": {},\n  \"clumps\": {},\n  \"elements\": {},\n", s.spheres,
                   s.clumps, s.elements);
  j += fmt::format("  \"dem_mass_kg\": {},\n", json_num(s.dem_mass_kg));
  j += fmt::format("  \"dem_steps\": {},\n  \"fe_steps\": {},\n  \"dem_dt_s\": {},\n", s.dem_steps,
                   s.fe_steps, json_num(s.dem_dt_s));
  j += "  \"time_split_s\": {";
  for (std::size_t i = 0; i < s.time_split_s.size(); ++i) {
    j += fmt::format("{}\"{}\": {}", i ? ", " : "", json_escape(s.time_split_s[i].first),
                     json_num(s.time_split_s[i].second));
  }
  j += "},\n";
  for (const auto& [k, v] : s.values)
    j += fmt::format("  \"{}\": {},\n", json_escape(k), json_num(v));
  for (const auto& [k, v] : s.series)
    j += fmt::format("  \"{}\": {},\n", json_escape(k), json_array(v));
  for (const auto& [k, v] : s.texts)
    j += fmt::format("  \"{}\": \"{}\",\n", json_escape(k), json_escape(v));
  j += "  \"files\": {";
  for (std::size_t i = 0; i < s.files.size(); ++i) {
    j += fmt::format("{}\"{}\": \"{}\"", i ? ", " : "", json_escape(s.files[i].first),
                     json_escape(s.files[i].second));
  }
  j += "}\n}\n";
  write_file_atomic(dir / "summary.json", j);
}

std::string write_summary_text(const std::filesystem::path& dir, const RunSummary& s) {
  std::string t = fmt::format("trackbed {} — scenario '{}' ({})\nstatus: {}\n", s.version,
                              s.scenario, s.kind, s.status);
  if (!s.notes.empty()) t += "notes: " + s.notes + "\n";
  t += fmt::format("model: {} spheres in {} clumps, {} FE elements; DEM dt {:.4g} s\n", s.spheres,
                   s.clumps, s.elements, s.dem_dt_s);
  t += fmt::format("cycles completed: {}\n", s.cycles);
  if (!s.sleeper_settlement_m.empty()) {
    t += fmt::format("final sleeper settlement: {:.4f} mm\n", s.sleeper_settlement_m.back() * 1e3);
    t += "per cycle (mm):  cycle  sleeper  embankment  foundation\n";
    for (std::size_t i = 0; i < s.sleeper_settlement_m.size(); ++i) {
      auto at = [&](const std::vector<double>& v) {
        return i < v.size() ? fmt::format("{:10.4f}", v[i] * 1e3) : std::string("         -");
      };
      t += fmt::format("               {:5d} {:8.4f} {} {}\n", i + 1,
                       s.sleeper_settlement_m[i] * 1e3, at(s.embankment_settlement_m),
                       at(s.foundation_settlement_m));
    }
  }
  for (const auto& [layer, v] : s.max_stress_pa) {
    t += fmt::format("largest stress in {}: {:.2f} kPa\n", layer, v / 1e3);
  }
  if (s.plastic_zone_volume_m3 > 0.0) {
    t += fmt::format("plastic zone: {:.4g} m^3, down to {:.3f} m below the embankment top\n",
                     s.plastic_zone_volume_m3, s.plastic_zone_depth_m);
  }
  t += fmt::format(
      "wall time: {:.1f} s on {} thread(s): preparation {:.1f} s, then {:.1f} s per load cycle\n",
      s.wall_time_s, s.threads, s.prepare_time_s, s.wall_time_per_cycle_s);
  t += fmt::format(
      "throughput: {:.3g} sphere-steps/s in the loaded stage ({} DEM steps, {} FE steps)\n",
      s.sphere_steps_per_s, s.dem_steps, s.fe_steps);
  if (!s.time_split_s.empty()) {
    t += "loaded stage by part:";
    for (const auto& [part, sec] : s.time_split_s) t += fmt::format(" {} {:.1f} s,", part, sec);
    t.back() = '\n';
  }
  for (const auto& [k, v] : s.texts) t += fmt::format("{}: {}\n", k, v);
  for (const auto& [k, v] : s.values) t += fmt::format("{}: {:.6g}\n", k, v);
  for (const auto& [what, file] : s.files) t += fmt::format("  {:<24} {}\n", what, file);
  write_file_atomic(dir / "summary.txt", t);
  return t;
}

}  // namespace trackbed::app
