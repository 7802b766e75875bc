#pragma once
/// \file
/// The run's progress on the console: on a terminal one status line rewritten
/// in place, with log lines printed above it (never appended to it); plain
/// lines every few seconds otherwise (a log file, a pipe).

#include <spdlog/sinks/sink.h>

#include <chrono>
#include <cstdio>
#include <functional>
#include <memory>
#include <mutex>
#include <string>

namespace trackbed::app {

/// The one status line at the bottom of a terminal. Whatever else writes to
/// the same stream goes through write_above(), which erases the line, writes,
/// and draws the line again below. Thread-safe.
class StatusLine {
 public:
  /// `out`: the stream (stderr by default); `width`: the line is padded to
  /// this many characters so that a shorter line erases a longer one [-].
  explicit StatusLine(std::FILE* out = stderr, int width = 100);
  /// Rewrites the line in place (carriage return, no newline).
  void show(const std::string& line);
  /// Erases the line, runs `write` (which writes whole lines to the stream),
  /// and draws the line again.
  void write_above(const std::function<void()>& write);
  /// Ends the line with a newline; the next show() starts a new one.
  void finish();

 private:
  void draw();   // "\r" + the line, padded; caller holds mutex_
  void erase();  // "\r" + blanks + "\r"; caller holds mutex_
  std::FILE* out_;
  int width_;
  std::mutex mutex_;
  std::string line_;
  bool shown_ = false;
};

/// A spdlog sink that writes through another sink (the console's) above a
/// StatusLine, so that log lines and the progress line do not mix.
class AboveStatusLineSink : public spdlog::sinks::sink {
 public:
  AboveStatusLineSink(std::shared_ptr<spdlog::sinks::sink> inner,
                      std::shared_ptr<StatusLine> status);
  void log(const spdlog::details::log_msg& msg) override;
  void flush() override;
  void set_pattern(const std::string& pattern) override;
  void set_formatter(std::unique_ptr<spdlog::formatter> formatter) override;

 private:
  std::shared_ptr<spdlog::sinks::sink> inner_;
  std::shared_ptr<StatusLine> status_;
};

/// One updating progress line on a terminal, plain lines (every few seconds) otherwise.
class ProgressLine {
 public:
  /// The wall clock the line reads (throttling, ETA).
  using Clock = std::function<std::chrono::steady_clock::time_point()>;
  /// `tty`: rewrite one line in place through `status` (a StatusLine on stderr
  /// when empty); `min_interval_s`: plain-line spacing [s]; `clock`: the wall
  /// clock, std::chrono::steady_clock::now when empty (tests pass their own).
  explicit ProgressLine(bool tty, double min_interval_s = 5.0, Clock clock = {},
                        std::shared_ptr<StatusLine> status = {});
  /// Reports progress; cheap when called often (prints at most ~5 times per second).
  /// `sim_time`, `end_time` [s]; `cycles` = 0 leaves the cycle out of the line;
  /// `steps_per_s`: sphere-steps per wall second of the stage. The ETA
  /// extrapolates the pace since the stage's first call; with `end_is_bound`
  /// the stage may end before `end_time` (a rest test), and the ETA reads
  /// "at most". `detail`, if any, ends the line.
  void update(const std::string& stage, double sim_time, double end_time, int cycle, int cycles,
              double steps_per_s, const std::string& detail = {}, bool end_is_bound = false);
  /// Ends the line (newline on a terminal).
  void finish();

 private:
  bool tty_;
  double min_interval_;
  Clock clock_;
  std::shared_ptr<StatusLine> status_;
  std::chrono::steady_clock::time_point start_, last_;  ///< stage start, last print
  std::string stage_;                                   ///< stage of the last print
  double stage_t0_ = 0.0;  ///< simulated time at the stage's first print [s]
  bool printed_ = false;
};

}  // namespace trackbed::app
