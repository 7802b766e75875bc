// The progress line (apps/trackbed progress_line.hpp) on an injected clock: exact
// lines, no wall-clock time. Regression: the loaded stage's ETA (and the runner's
// steps/s) used the wall time since the program start, so after a 27-minute pour
// the paper preset showed an ETA of hours that shrank as the run went on.
#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <spdlog/logger.h>
#include <spdlog/sinks/stdout_sinks.h>

#include "trackbed/app/progress_line.hpp"

namespace {

using namespace std::chrono_literals;
using trackbed::app::AboveStatusLineSink;
using trackbed::app::ProgressLine;
using trackbed::app::StatusLine;

/// A wall clock that moves only when the test says so.
struct FakeClock {
  std::chrono::steady_clock::time_point now{};  // the epoch of steady_clock
  [[nodiscard]] ProgressLine::Clock clock() {
    return [this] { return now; };
  }
};

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

}  // namespace

TEST(ProgressLine, EtaCountsOnlyTheCurrentStage) {
  FakeClock wall;
  ProgressLine progress(false, 0.0, wall.clock());  // plain lines, no throttling
  testing::internal::CaptureStderr();
  progress.update("pour", 0.0, 2.0, 0, 1, 0.0);  // the stage's first call: no pace yet
  wall.now += 1000s;                             // a long first stage: half of it in 1000 s
  progress.update("pour", 1.0, 2.0, 0, 1, 0.0);
  progress.update("cyclic load", 0.0, 100.0, 0, 1, 0.0);
  wall.now += 2s;
  progress.update("cyclic load", 1.0, 100.0, 0, 1, 5e5);
  const std::vector<std::string> lines = lines_of(testing::internal::GetCapturedStderr());
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[0], "[pour] t = 0.0000 / 2.0000 s  cycle 0/1  0 steps/s  ETA -");
  // Half the pour in 1000 s: 1000 s to go.
  EXPECT_EQ(lines[1], "[pour] t = 1.0000 / 2.0000 s  cycle 0/1  0 steps/s  ETA 00:16:40");
  EXPECT_EQ(lines[2], "[cyclic load] t = 0.0000 / 100.0000 s  cycle 0/1  0 steps/s  ETA -");
  // 1 % of the load stage in 2 s: 99 x 2 s = 198 s. Counting the pour too would
  // give 99 x 1002 s = 27:33:18.
  EXPECT_EQ(lines[3],
            "[cyclic load] t = 1.0000 / 100.0000 s  cycle 0/1  5e+05 steps/s  ETA 00:03:18");
}

TEST(ProgressLine, EtaOfMoreThanADayAndAStageThatRestarts) {
  FakeClock wall;
  ProgressLine progress(false, 0.0, wall.clock());
  testing::internal::CaptureStderr();
  progress.update("load", 10.0, 1000.0, 1, 3, 0.0);
  wall.now += 100s;
  progress.update("load", 11.0, 1000.0, 1, 3, 0.0);  // 989 x 100 s = 98900 s = 27:28:20
  // The same stage again from before its start (a restart from an earlier
  // checkpoint): the pace is measured afresh.
  progress.update("load", 5.0, 1000.0, 2, 3, 0.0);
  wall.now += 10s;
  progress.update("load", 6.0, 1000.0, 2, 3, 0.0);  // 994 x 10 s = 9940 s = 02:45:40
  const std::vector<std::string> lines = lines_of(testing::internal::GetCapturedStderr());
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[1], "[load] t = 11.0000 / 1000.0000 s  cycle 1/3  0 steps/s  ETA 27:28:20");
  EXPECT_EQ(lines[2], "[load] t = 5.0000 / 1000.0000 s  cycle 2/3  0 steps/s  ETA -");
  EXPECT_EQ(lines[3], "[load] t = 6.0000 / 1000.0000 s  cycle 2/3  0 steps/s  ETA 02:45:40");
}

TEST(ProgressLine, PlainLinesAreSpacedByTheInterval) {
  FakeClock wall;
  ProgressLine progress(false, 5.0, wall.clock());
  testing::internal::CaptureStderr();
  progress.update("load", 0.0, 10.0, 0, 1, 0.0);  // printed (first line)
  wall.now += 4999ms;
  progress.update("load", 1.0, 10.0, 0, 1, 0.0);  // 4.999 s later: skipped
  wall.now += 1ms;
  progress.update("load", 2.0, 10.0, 0, 1, 0.0);  // 5 s after the last print: printed
  wall.now += 1s;
  progress.update("load", 3.0, 10.0, 0, 1, 0.0);  // skipped
  const std::vector<std::string> lines = lines_of(testing::internal::GetCapturedStderr());
  ASSERT_EQ(lines.size(), 2u);
  // 2 of 10 s simulated in 5 s: 8 / 2 x 5 s = 20 s.
  EXPECT_EQ(lines[1], "[load] t = 2.0000 / 10.0000 s  cycle 0/1  0 steps/s  ETA 00:00:20");
}

TEST(ProgressLine, TerminalLineIsRewrittenAtMostFiveTimesASecond) {
  FakeClock wall;
  ProgressLine progress(true, 5.0, wall.clock());
  testing::internal::CaptureStderr();
  progress.update("pour", 0.0, 1.0, 0, 1, 0.0);
  wall.now += 199ms;
  progress.update("pour", 0.1, 1.0, 0, 1, 0.0);  // skipped
  wall.now += 1ms;
  progress.update("pour", 0.5, 1.0, 0, 1, 0.0);  // 0.2 s: rewritten; 0.5 in 0.2 s: 0.2 s left
  progress.finish();
  const std::string text = testing::internal::GetCapturedStderr();
  const std::string first = "[pour] t = 0.0000 / 1.0000 s  cycle 0/1  0 steps/s  ETA -";
  const std::string second = "[pour] t = 0.5000 / 1.0000 s  cycle 0/1  0 steps/s  ETA 00:00:00";
  EXPECT_EQ(text, "\r" + first + std::string(100 - first.size(), ' ') + "\r" + second +
                      std::string(100 - second.size(), ' ') + "\n");
}

// The pour's line (issue 18: the pour shows progress and an estimate of its
// remaining time): no cycle, an ETA that is a bound, and what the rest test
// still lacks at the end.
TEST(ProgressLine, PourLineHasABoundedEtaAndItsDetail) {
  FakeClock wall;
  ProgressLine progress(false, 0.0, wall.clock());
  testing::internal::CaptureStderr();
  progress.update("pour", 0.0, 8.0, 0, 0, 0.0, "phase 1/2 pour", true);
  wall.now += 30s;
  // 0.5 of at most 8 s simulated in 30 s: at most 7.5 / 0.5 x 30 s = 7 min 30 s.
  progress.update("pour", 0.5, 8.0, 0, 0, 2e6, "phase 1/2 pour; rest: fastest clump 0.02 m/s",
                  true);
  const auto lines = lines_of(testing::internal::GetCapturedStderr());
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0], "[pour] t = 0.0000 / 8.0000 s  0 steps/s  ETA -  phase 1/2 pour");
  EXPECT_EQ(lines[1],
            "[pour] t = 0.5000 / 8.0000 s  2e+06 steps/s  ETA at most 00:07:30  phase 1/2 pour; "
            "rest: fastest clump 0.02 m/s");
}

// Regression (issue 18): on a terminal a log line was appended to the
// progress line ("[load] t = ... ETA 00:01:02[info] packed ..."). Now the
// line is erased, the log line written on its own line, and the progress line
// drawn again below it; a line longer than the terminal is cut to its width.
TEST(StatusLine, LogLinesArePrintedAboveTheProgressLine) {
  FakeClock wall;
  auto status = std::make_shared<StatusLine>(stderr, 40);
  ProgressLine progress(true, 5.0, wall.clock(), status);
  auto console = std::make_shared<spdlog::sinks::stderr_sink_st>();
  auto sink = std::make_shared<AboveStatusLineSink>(console, status);
  sink->set_pattern("%v");
  spdlog::logger log("test", sink);
  testing::internal::CaptureStderr();
  progress.update("pour", 0.0, 1.0, 0, 0, 0.0, "a detail that does not fit in forty columns");
  log.info("packed: 30 clumps");
  progress.finish();
  log.info("after the line");
  const std::string text = testing::internal::GetCapturedStderr();
  const std::string full = "[pour] t = 0.0000 / 1.0000 s  0 steps/s  ETA -  a detail that";
  const std::string line = "\r" + full.substr(0, 40);
  EXPECT_EQ(text, line + "\r" + std::string(40, ' ') + "\r" + "packed: 30 clumps\n" + line + "\n" +
                      "after the line\n");
}
