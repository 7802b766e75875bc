// The progress line's ETA extrapolates the pace of the current stage only.
// Regression: the loaded stage's ETA (and the runner's steps/s) used the wall
// time since the program start, so after a 27-minute pour the paper preset
// showed an ETA of hours that shrank as the run went on.
#include <gtest/gtest.h>

#include <chrono>
#include <regex>
#include <string>
#include <thread>

#include "trackbed/app/run_control.hpp"

namespace {
/// Seconds of the last "ETA hh:mm:ss" in `text`, or -1.
int last_eta_seconds(const std::string& text) {
  const std::regex eta("ETA (\\d\\d):(\\d\\d):(\\d\\d)");
  int out = -1;
  for (auto it = std::sregex_iterator(text.begin(), text.end(), eta); it != std::sregex_iterator();
       ++it)
    out = std::stoi((*it)[1]) * 3600 + std::stoi((*it)[2]) * 60 + std::stoi((*it)[3]);
  return out;
}
}  // namespace

TEST(ProgressLine, EtaCountsOnlyTheCurrentStage) {
  using namespace std::chrono_literals;
  trackbed::app::ProgressLine progress(false, 0.0);  // plain lines, no throttling
  testing::internal::CaptureStderr();
  progress.update("pour", 0.0, 2.0, 0, 1, 0.0);
  std::this_thread::sleep_for(1000ms);  // a long first stage
  progress.update("pour", 1.0, 2.0, 0, 1, 0.0);
  progress.update("cyclic load", 0.0, 100.0, 0, 1, 0.0);
  std::this_thread::sleep_for(100ms);
  progress.update("cyclic load", 1.0, 100.0, 0, 1, 0.0);
  const std::string text = testing::internal::GetCapturedStderr();
  // 1 % of the load stage in >= 0.1 s: ETA = 99 x the stage's elapsed time,
  // >= 9.9 s. Counting the pour too would give >= 99 x 1.1 s = 108.9 s.
  const int eta = last_eta_seconds(text);
  EXPECT_GE(eta, 9) << text;
  EXPECT_LT(eta, 99) << text;
}
