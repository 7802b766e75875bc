#include "trackbed/app/progress_line.hpp"

#include <fmt/format.h>

#include <cmath>
#include <utility>

namespace trackbed::app {

StatusLine::StatusLine(std::FILE* out, int width) : out_(out), width_(width > 1 ? width : 1) {}

void StatusLine::draw() {
  // Truncated to the width: a line that wraps cannot be rewritten with "\r".
  const std::string shown = line_.size() > static_cast<std::size_t>(width_)
                                ? line_.substr(0, static_cast<std::size_t>(width_))
                                : line_;
  std::fprintf(out_, "\r%-*s", width_, shown.c_str());
  std::fflush(out_);
}

void StatusLine::erase() { std::fprintf(out_, "\r%*s\r", width_, ""); }

void StatusLine::show(const std::string& line) {
  const std::lock_guard lock(mutex_);
  line_ = line;
  shown_ = true;
  draw();
}

void StatusLine::write_above(const std::function<void()>& write) {
  const std::lock_guard lock(mutex_);
  if (shown_) erase();
  write();
  if (shown_) draw();
  std::fflush(out_);
}

void StatusLine::finish() {
  const std::lock_guard lock(mutex_);
  if (shown_) std::fprintf(out_, "\n");
  std::fflush(out_);
  shown_ = false;
}

AboveStatusLineSink::AboveStatusLineSink(std::shared_ptr<spdlog::sinks::sink> inner,
                                         std::shared_ptr<StatusLine> status)
    : inner_(std::move(inner)), status_(std::move(status)) {}

void AboveStatusLineSink::log(const spdlog::details::log_msg& msg) {
  if (!inner_->should_log(msg.level)) return;
  status_->write_above([&] {
    inner_->log(msg);
    inner_->flush();
  });
}
void AboveStatusLineSink::flush() { inner_->flush(); }
void AboveStatusLineSink::set_pattern(const std::string& pattern) { inner_->set_pattern(pattern); }
void AboveStatusLineSink::set_formatter(std::unique_ptr<spdlog::formatter> formatter) {
  inner_->set_formatter(std::move(formatter));
}

ProgressLine::ProgressLine(bool tty, double min_interval_s, Clock clock,
                           std::shared_ptr<StatusLine> status)
    : tty_(tty),
      min_interval_(min_interval_s),
      clock_(clock ? std::move(clock) : Clock([] { return std::chrono::steady_clock::now(); })),
      status_(status ? std::move(status) : std::make_shared<StatusLine>()),
      start_(clock_()),
      last_(start_ - std::chrono::hours(1)) {}

void ProgressLine::update(const std::string& stage, double sim_time, double end_time, int cycle,
                          int cycles, double steps_per_s, const std::string& detail,
                          bool end_is_bound) {
  const auto now = clock_();
  // The ETA extrapolates the current stage's own pace: a new stage (or a
  // clock that went back) restarts the reference, so that a long pour does
  // not count against the loaded stage.
  if (stage != stage_ || sim_time < stage_t0_) {
    stage_ = stage;
    stage_t0_ = sim_time;
    start_ = now;
  }
  const double since = std::chrono::duration<double>(now - last_).count();
  if (since < (tty_ ? 0.2 : min_interval_)) return;
  last_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  std::string eta = "-";
  if (end_time > 0 && sim_time > stage_t0_ && sim_time < end_time && elapsed > 0) {
    const double rem = elapsed * (end_time - sim_time) / (sim_time - stage_t0_);
    eta = fmt::format("{}{:02d}:{:02d}:{:02d}", end_is_bound ? "at most " : "",
                      static_cast<int>(rem / 3600), static_cast<int>(std::fmod(rem / 60, 60)),
                      static_cast<int>(std::fmod(rem, 60)));
  }
  std::string line = fmt::format("[{}] t = {:.4f} / {:.4f} s  ", stage, sim_time, end_time);
  if (cycles > 0) line += fmt::format("cycle {}/{}  ", cycle, cycles);
  line += fmt::format("{:.3g} steps/s  ETA {}", steps_per_s, eta);
  if (!detail.empty()) line += "  " + detail;
  if (tty_) {
    status_->show(line);
  } else {
    status_->write_above([&] { std::fprintf(stderr, "%s\n", line.c_str()); });
  }
  printed_ = true;
}

void ProgressLine::finish() {
  if (tty_ && printed_) status_->finish();
  printed_ = false;
}

}  // namespace trackbed::app
