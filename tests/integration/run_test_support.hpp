#pragma once
// Helpers of the end-to-end tests: scenario files in a temporary folder, CSV reading.

#include "trackbed/app/run_control.hpp"
#include "trackbed/app/runner.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace trackbed::app::testing {

/// A fresh folder under the system temp dir.
inline std::filesystem::path fresh_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / ("trackbed_it_" + name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

/// Reads a text file.
/// The summary's value `key` (a test failure and NaN if it has none).
inline double summary_value(const RunSummary& sum, const std::string& key) {
  for (const auto& [name, v] : sum.values)
    if (name == key) return v;
  ADD_FAILURE() << "summary has no value " << key;
  return NAN;
}

/// The summary's series `key` (a test failure and an empty one if it has none).
inline std::vector<double> summary_series(const RunSummary& sum, const std::string& key) {
  for (const auto& [name, v] : sum.series)
    if (name == key) return v;
  ADD_FAILURE() << "summary has no series " << key;
  return {};
}

inline std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// The example scenario text (examples/scenarios/NAME.toml).
inline std::string example(const std::string& name) {
  return read_file(std::filesystem::path(TRACKBED_SOURCE_DIR) / "examples" / "scenarios" /
                   (name + ".toml"));
}

/// Replaces the first occurrence of `from` (which must exist).
inline std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto p = s.find(from);
  EXPECT_NE(p, std::string::npos) << "missing: " << from;
  if (p == std::string::npos) return s;
  return s.replace(p, from.size(), to);
}

/// Writes `text` as dir/scenario.toml and loads it.
inline Scenario write_scenario(const std::filesystem::path& dir, const std::string& text) {
  const auto p = dir / "scenario.toml";
  std::ofstream(p) << text;
  return load_scenario(p);
}

/// Run options of a test: results in `out`, no console output, no figures,
/// `threads` OpenMP threads (0: the default).
inline RunOptions test_options(const std::filesystem::path& out, int threads = 0) {
  RunOptions o;
  o.out_dir = out;
  o.quiet = true;
  o.figures = false;
  o.threads = threads;
  return o;
}

/// Runs `s` with `o` into `out` twice over: stopped at simulated time `stop_at`
/// [s] (expects the interruption), then resumed to the end (expects completion).
inline void run_interrupted_then_resumed(const Scenario& s, RunOptions o,
                                         const std::filesystem::path& out, double stop_at) {
  RunSummary sum;
  o.out_dir = out;
  o.stop_at_time = stop_at;
  o.resume = false;
  ASSERT_EQ(run_scenario(s, o, sum), kRunInterrupted);
  EXPECT_EQ(sum.status, "interrupted");
  o.stop_at_time = -1.0;
  o.resume = true;
  ASSERT_EQ(run_scenario(s, o, sum), kRunCompleted);
}

/// summary.json or summary.txt without the lines of wall-time values (wall
/// time, per cycle, preparation, throughput, the loaded stage's split).
inline std::string without_wall_times(const std::string& text) {
  std::string out;
  std::stringstream ss(text);
  std::string line;
  while (std::getline(ss, line)) {
    bool wall = false;
    for (const char* key : {"\"wall_time_s\"", "\"wall_time_per_cycle_s\"", "\"prepare_time_s\"",
                            "\"sphere_steps_per_s\"", "\"time_split_s\"",
                            "wall time:", "throughput:", "loaded stage by part:"}) {
      wall = wall || line.find(key) != std::string::npos;
    }
    if (!wall) out += line + "\n";
  }
  return out;
}

/// Where two byte strings first differ ("" if equal), for a readable failure.
inline std::string first_difference(const std::string& a, const std::string& b) {
  if (a == b) return "";
  std::size_t i = 0;
  while (i < a.size() && i < b.size() && a[i] == b[i]) ++i;
  return "sizes " + std::to_string(a.size()) + " and " + std::to_string(b.size()) +
         ", first difference at byte " + std::to_string(i);
}

/// Restart equivalence, file by file: the folders hold the same files, and
/// each is equal byte for byte, except the wall-time values of summary.json
/// and summary.txt, the wall time in the checkpoint's "runner" section (its
/// bytes 28..35) and run.log (the log of two run segments, with timestamps).
inline void expect_same_outputs(const std::filesystem::path& straight,
                                const std::filesystem::path& split) {
  namespace fs = std::filesystem;
  auto names = [](const fs::path& dir) {
    std::vector<std::string> n;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_regular_file()) n.push_back(e.path().filename().string());
    std::sort(n.begin(), n.end());
    return n;
  };
  const auto files = names(straight);
  ASSERT_EQ(files, names(split));
  int compared = 0;
  for (const auto& f : files) {
    if (f == "run.log") continue;
    const std::string a = read_file(straight / f), b = read_file(split / f);
    if (f == "summary.json" || f == "summary.txt") {
      EXPECT_EQ(without_wall_times(a), without_wall_times(b)) << f;
    } else if (f == "checkpoint.bin") {
      const Checkpoint ca = Checkpoint::load(straight / f), cb = Checkpoint::load(split / f);
      ASSERT_EQ(ca.sections.size(), cb.sections.size());
      for (const auto& [name, bytes] : ca.sections) {
        std::string x = bytes, y = cb.section(name);
        if (name == "runner") {
          ASSERT_GE(x.size(), 36u);
          ASSERT_EQ(x.size(), y.size());
          std::memset(x.data() + 28, 0, 8);  // the wall time of the earlier segments [s]
          std::memset(y.data() + 28, 0, 8);
        }
        EXPECT_EQ(first_difference(x, y), "") << f << ", section " << name;
      }
    } else {
      EXPECT_EQ(first_difference(a, b), "") << f;
    }
    ++compared;
  }
  EXPECT_GE(compared, 5);
}

/// A CSV file as columns by header name.
struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;
  [[nodiscard]] std::size_t col(const std::string& name) const {
    for (std::size_t i = 0; i < header.size(); ++i) {
      if (header[i] == name) return i;
    }
    ADD_FAILURE() << "no column " << name;
    return 0;
  }
  [[nodiscard]] double last(const std::string& name) const { return rows.back()[col(name)]; }
};

inline Csv read_csv(const std::filesystem::path& p) {
  Csv c;
  std::ifstream in(p);
  std::string line;
  bool first = true;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (first) {
      c.header = cells;
      first = false;
      continue;
    }
    std::vector<double> row;
    for (const auto& x : cells) row.push_back(std::stod(x));
    EXPECT_EQ(row.size(), c.header.size());
    c.rows.push_back(std::move(row));
  }
  return c;
}

/// Checks a binary appended .vtp/.vtu: XML header, declared sizes consistent with the data.
inline void expect_valid_vtk(const std::filesystem::path& p) {
  const std::string s = read_file(p);
  ASSERT_GT(s.size(), 100u) << p;
  EXPECT_EQ(s.rfind("<?xml", 0), 0u) << p;
  const auto a = s.find("<AppendedData encoding=\"raw\">");
  ASSERT_NE(a, std::string::npos) << p;
  std::size_t pos = s.find('_', a) + 1;
  // Walk the UInt64-prefixed blocks; only whitespace may follow the last one.
  const std::size_t end = s.rfind("</AppendedData>");
  ASSERT_NE(end, std::string::npos) << p;
  int blocks = 0;
  while (pos + 8 <= end) {
    std::uint64_t n = 0;
    std::memcpy(&n, s.data() + pos, 8);
    if (pos + 8 + n > end) break;
    pos += 8 + n;
    ++blocks;
  }
  EXPECT_EQ(s.substr(pos, end - pos).find_first_not_of(" \n\r\t"), std::string::npos) << p;
  EXPECT_GE(blocks, 3) << p;
  EXPECT_EQ(s.find("nan"), std::string::npos) << p;
}

}  // namespace trackbed::app::testing
