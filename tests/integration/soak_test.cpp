// Long runs hold (issue 18): a small coupled track model
// (tests/integration/soak_track.toml) run for over a million DEM steps with a
// checkpoint every 0.2 s of wall time. While it runs, a watcher samples the
// process's anonymous resident memory and the results folder. After the
// first load cycle it may not grow by 1 % or more: the median of the last
// tenth of the samples against that of the first tenth (medians, because a
// checkpoint or a frame being written is a transient, not growth). A leak of
// 50 bytes per DEM step would grow it by 50 MB; the driver's step history
// that this test found grew it by 5 MB. The folder never holds more than the
// one configured checkpoint. "Slow": skipped under the sanitizers.
#include "run_test_support.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

using namespace trackbed::app;
using namespace trackbed::app::testing;
namespace fs = std::filesystem;

namespace {

/// Resident memory of this process from /proc/self/status [bytes]: `key`
/// "VmRSS:" all of it, "RssAnon:" the anonymous part (heap, stacks: where a
/// leak shows; without the libraries' code, paged in as paths first run).
double resident_bytes(const std::string& key) {
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);) {
    if (line.rfind(key, 0) == 0) return 1024.0 * std::stod(line.substr(key.size()));  // kB
  }
  return 0.0;
}

/// The simulated time of the last complete row of the time series [s] (-1:
/// none yet); reads only the file's tail.
double last_csv_time(const fs::path& csv) {
  std::ifstream in(csv, std::ios::binary | std::ios::ate);
  if (!in) return -1.0;
  const std::streamoff size = in.tellg();
  if (size < 2) return -1.0;
  const std::streamoff from = std::max<std::streamoff>(0, size - 4096);
  in.seekg(from);
  std::string tail(static_cast<std::size_t>(size - from), '\0');
  in.read(tail.data(), static_cast<std::streamsize>(tail.size()));
  const auto end = tail.rfind('\n');
  if (end == std::string::npos || end == 0) return -1.0;
  const auto start = tail.rfind('\n', end - 1);
  if (start == std::string::npos) return -1.0;
  try {
    return std::stod(tail.substr(start + 1, end - start - 1));  // the first column is t [s]
  } catch (const std::exception&) {
    return -1.0;  // the header
  }
}

}  // namespace

TEST(Soak, SlowMillionStepsKeepMemoryFlatAndOneCheckpoint) {
  const auto dir = fresh_dir("soak");
  const std::string text =
      read_file(fs::path(TRACKBED_SOURCE_DIR) / "tests" / "integration" / "soak_track.toml");
  const Scenario s = write_scenario(dir, text);
  RunOptions o = test_options(dir / "out", 1);

  std::atomic<bool> done{false};
  // Resident bytes, sampled after the first cycle into storage touched now:
  // a vector that grew while sampling would itself grow the memory measured.
  const std::size_t capacity = 100000;  // 2,000 s at one sample per 20 ms
  std::vector<double> rss_samples(capacity, 0.0), anon_samples(capacity, 0.0);
  std::size_t taken = 0;
  int most_checkpoints = 0;
  std::thread watcher([&] {
    const fs::path csv = o.out_dir / "timeseries.csv";
    while (!done.load()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      int checkpoints = 0;
      std::error_code ec;
      for (fs::directory_iterator it(o.out_dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string n = it->path().filename().string();
        if (n.rfind("checkpoint", 0) == 0 && n.find(".tmp") == std::string::npos) ++checkpoints;
      }
      most_checkpoints = std::max(most_checkpoints, checkpoints);
      // After the first cycle (1 s of loading): the run's working set is built.
      if (last_csv_time(csv) < 1.0) continue;
      if (taken == capacity) continue;
      rss_samples[taken] = resident_bytes("VmRSS:");
      anon_samples[taken] = resident_bytes("RssAnon:");
      ++taken;
    }
  });
  RunSummary sum;
  const RunStatus status = run_scenario(s, o, sum);
  done.store(true);
  watcher.join();

  ASSERT_EQ(status, kRunCompleted) << sum.notes;
  EXPECT_GE(sum.dem_steps, 1000000u);
  const std::vector<double> rss(rss_samples.begin(), rss_samples.begin() + taken);
  const std::vector<double> anon(anon_samples.begin(), anon_samples.begin() + taken);
  ASSERT_GE(rss.size(), 100u) << "the watcher saw too little of the loaded stage";
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  // Medians of the first and the last tenth of the samples [bytes].
  auto growth = [&](const std::vector<double>& v) {
    const auto tenth = static_cast<std::ptrdiff_t>(v.size() / 10);
    return std::pair{median({v.begin(), v.begin() + tenth}), median({v.end() - tenth, v.end()})};
  };
  const auto [rss_first, rss_last] = growth(rss);
  const auto [anon_first, anon_last] = growth(anon);
  std::printf(
      "resident memory after the first cycle %.3f MB, at the end %.3f MB (%+.2f %%); its "
      "anonymous part %.3f -> %.3f MB (%+.2f %%); %zu samples, %llu DEM steps\n",
      rss_first / 1e6, rss_last / 1e6, 100.0 * (rss_last / rss_first - 1.0), anon_first / 1e6,
      anon_last / 1e6, 100.0 * (anon_last / anon_first - 1.0), rss.size(),
      static_cast<unsigned long long>(sum.dem_steps));
  EXPECT_LT(rss_last, 1.01 * rss_first);
  EXPECT_LT(anon_last, 1.01 * anon_first);
  EXPECT_EQ(most_checkpoints, 1);
  int left = 0;
  for (const auto& e : fs::directory_iterator(o.out_dir)) {
    const std::string n = e.path().filename().string();
    EXPECT_EQ(n.find(".tmp"), std::string::npos) << n;
    if (n.rfind("checkpoint", 0) == 0) ++left;
  }
  EXPECT_EQ(left, 1);
}
