// A failed run must not look like a success (issue 18): a run marks its folder
// as running and ends with its own status whatever happens, the failure's
// message in summary.json and run.log; a write that fails (a full disk: the
// file is a link to /dev/full; a folder in the file's place) names the file,
// keeps the last good checkpoint and says whether there is one, and leaves no
// temporary file behind.
#include "run_test_support.hpp"

#include "trackbed/app/output.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <string>

using namespace trackbed::app;
using namespace trackbed::app::testing;
namespace fs = std::filesystem;

namespace {

/// The DEM box of the restart test: 0.3 s, frames every 0.1 s, a checkpoint
/// only where the run stops (however slow the machine).
Scenario box(const fs::path& dir) {
  return write_scenario(
      dir, replace(replace(example("box_settle"), "duration = 3.0", "duration = 0.3"),
                   "csv_interval = 0.01", "csv_interval = 0.01\ncheckpoint_interval = 1.0e6"));
}

bool has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

/// Files of `dir` whose name ends in ".tmp".
std::vector<std::string> temporaries(const fs::path& dir) {
  std::vector<std::string> t;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.size() > 4 && n.compare(n.size() - 4, 4, ".tmp") == 0) t.push_back(n);
  }
  return t;
}

/// A full disk in place of `path`: writes to it fail with ENOSPC.
void full_disk_at(const fs::path& path) { fs::create_symlink("/dev/full", path); }

}  // namespace

// A run refused after it started (here: --resume with the checkpoint of
// another scenario) in a folder that holds a completed run: the folder's
// summary says failed, with the reason, and run.log holds the reason too.
TEST(RunFailure, FailedRunIntoAUsedFolderReplacesTheCompletedSummary) {
  const auto dir = fresh_dir("failure_used_folder");
  const Scenario s = box(dir);
  RunOptions o = test_options(dir / "out", 1);
  RunSummary sum;
  ASSERT_EQ(run_scenario(s, o, sum), kRunCompleted);
  ASSERT_TRUE(has(read_file(o.out_dir / "summary.json"), "\"status\": \"completed\""));
  const Scenario other =
      write_scenario(dir, replace(example("box_settle"), "duration = 3.0", "duration = 0.2"));
  o.resume = true;
  EXPECT_THROW((void)run_scenario(other, o, sum), std::runtime_error);
  EXPECT_EQ(sum.status, "failed");
  const std::string json = read_file(o.out_dir / "summary.json");
  EXPECT_TRUE(has(json, "\"status\": \"failed\"")) << json;
  EXPECT_FALSE(has(json, "completed")) << json;
  EXPECT_TRUE(has(json, "was written for another scenario file")) << json;
  EXPECT_TRUE(has(read_file(o.out_dir / "summary.txt"), "status: failed"));
  const std::string log = read_file(o.out_dir / "run.log");
  EXPECT_TRUE(has(log, "[error] resume: the checkpoint in")) << log;
  // The earlier run's checkpoint was not the failed run's to remove.
  EXPECT_TRUE(fs::exists(o.out_dir / "checkpoint.bin"));
}

// The time series on a full disk: the run fails before its first stage, naming
// the file and the reason, instead of ending "completed" with a 0-byte CSV.
TEST(RunFailure, TimeSeriesOnAFullDiskFailsNamingTheFile) {
  const auto dir = fresh_dir("failure_csv");
  const Scenario s = box(dir);
  RunOptions o = test_options(dir / "out", 1);
  fs::create_directories(o.out_dir);
  full_disk_at(o.out_dir / "timeseries.csv");
  RunSummary sum;
  try {
    (void)run_scenario(s, o, sum);
    FAIL() << "a run whose time series cannot be written ended without an error";
  } catch (const WriteError& e) {
    EXPECT_TRUE(has(e.what(), (o.out_dir / "timeseries.csv").string())) << e.what();
    EXPECT_TRUE(has(e.what(), "No space left on device")) << e.what();
  }
  EXPECT_EQ(sum.status, "failed");
  const std::string json = read_file(o.out_dir / "summary.json");
  EXPECT_TRUE(has(json, "\"status\": \"failed\"")) << json;
  EXPECT_TRUE(has(json, "timeseries.csv")) << json;
  EXPECT_TRUE(has(read_file(o.out_dir / "run.log"), "No space left on device"));
  EXPECT_FALSE(fs::exists(o.out_dir / "checkpoint.bin"));
}

// A time series that lost bytes behind the writer's back (a file system that
// accepted the writes but kept none) does not close silently.
TEST(RunFailure, TimeSeriesShorterThanWrittenIsAnError) {
  const auto dir = fresh_dir("failure_csv_short");
  const fs::path p = dir / "t.csv";
  TimeSeriesCsv csv(p, {"time_s", "x"});
  const std::vector<double> row{1.0, 2.0};
  csv.row(row);
  csv.flush();
  fs::resize_file(p, 0);
  try {
    csv.close();
    FAIL() << "a 0-byte time series closed without an error";
  } catch (const WriteError& e) {
    EXPECT_TRUE(has(e.what(), "'" + p.string() + "' holds 0 bytes after closing, 13 were written"))
        << e.what();
  }
}

// The atomic writer on a full disk and with a folder in the file's place:
// the error names the file and the reason, the old content stays, and no
// temporary file is left.
TEST(RunFailure, AtomicWriteFailureKeepsTheOldFileAndRemovesTheTemporary) {
  const auto dir = fresh_dir("failure_atomic");
  const fs::path p = dir / "a.txt";
  write_file_atomic(p, "old");
  full_disk_at(dir / "a.txt.tmp");
  try {
    write_file_atomic(p, std::string(100000, 'x'));
    FAIL() << "a write to a full disk succeeded";
  } catch (const WriteError& e) {
    EXPECT_TRUE(has(e.what(), "cannot write '" + p.string() + "'")) << e.what();
    EXPECT_TRUE(has(e.what(), "No space left on device")) << e.what();
  }
  EXPECT_EQ(read_file(p), "old");
  EXPECT_TRUE(temporaries(dir).empty());
  // A folder where the file goes: the rename fails, the temporary goes.
  fs::create_directories(dir / "b.txt");
  EXPECT_THROW(write_file_atomic(dir / "b.txt", "new"), WriteError);
  EXPECT_TRUE(fs::is_directory(dir / "b.txt"));
  EXPECT_TRUE(temporaries(dir).empty());
}

// The checkpoint on a full disk in a fresh folder: the run fails (not
// "completed"), names the file, and says that it wrote no checkpoint; the
// time series is complete and no temporary file stays.
TEST(RunFailure, CheckpointOnAFullDiskSaysThatThereIsNone) {
  const auto dir = fresh_dir("failure_ckpt_none");
  const Scenario s = box(dir);
  RunOptions o = test_options(dir / "out", 1);
  fs::create_directories(o.out_dir);
  full_disk_at(o.out_dir / "checkpoint.bin.tmp");
  RunSummary sum;
  EXPECT_EQ(run_scenario(s, o, sum), kRunFailed);
  EXPECT_EQ(sum.status, "failed");
  EXPECT_TRUE(has(sum.notes, "checkpoint.bin.tmp")) << sum.notes;
  EXPECT_TRUE(has(sum.notes, "No space left on device")) << sum.notes;
  EXPECT_TRUE(has(sum.notes, "this run wrote no checkpoint")) << sum.notes;
  EXPECT_FALSE(has(sum.notes, "last good checkpoint")) << sum.notes;
  EXPECT_FALSE(fs::exists(o.out_dir / "checkpoint.bin"));
  EXPECT_TRUE(temporaries(o.out_dir).empty());
  EXPECT_TRUE(has(read_file(o.out_dir / "summary.json"), "\"status\": \"failed\""));
  EXPECT_TRUE(has(read_file(o.out_dir / "run.log"), "this run wrote no checkpoint"));
  EXPECT_EQ(read_csv(o.out_dir / "timeseries.csv").rows.size(), 31u);  // 0 .. 0.3 s every 0.01 s
}

// A resumed run whose final checkpoint hits a full disk: the last good
// checkpoint (the one it resumed from) is kept untouched and named, and a
// second resume from it, with the disk free again, ends equal to an
// uninterrupted run file by file.
TEST(RunFailure, CheckpointOnAFullDiskKeepsTheLastGoodOne) {
  const auto dir = fresh_dir("failure_ckpt_kept");
  const Scenario s = box(dir);
  RunOptions o = test_options(dir / "split", 2);
  RunSummary sum;
  o.stop_at_time = 0.13;
  ASSERT_EQ(run_scenario(s, o, sum), kRunInterrupted);
  const std::string good = read_file(o.out_dir / "checkpoint.bin");
  full_disk_at(o.out_dir / "checkpoint.bin.tmp");
  o.stop_at_time = -1.0;
  o.resume = true;
  EXPECT_EQ(run_scenario(s, o, sum), kRunFailed);
  EXPECT_EQ(sum.status, "failed");
  EXPECT_TRUE(has(sum.notes, "No space left on device")) << sum.notes;
  EXPECT_TRUE(has(sum.notes, "the last good checkpoint (" +
                                 (o.out_dir / "checkpoint.bin").string() + ", t = 0.13 s)"))
      << sum.notes;
  EXPECT_EQ(read_file(o.out_dir / "checkpoint.bin"), good);
  EXPECT_TRUE(temporaries(o.out_dir).empty());
  ASSERT_EQ(run_scenario(s, o, sum), kRunCompleted);
  RunOptions straight = test_options(dir / "straight", 2);
  ASSERT_EQ(run_scenario(s, straight, sum), kRunCompleted);
  expect_same_outputs(dir / "straight", dir / "split");
}

// A frame that cannot be written (a folder where its temporary file goes):
// the run fails naming the file, with the checkpoint state said as it is.
TEST(RunFailure, FrameWriteFailureNamesTheFile) {
  const auto dir = fresh_dir("failure_frame");
  const Scenario s = box(dir);
  RunOptions o = test_options(dir / "out", 1);
  fs::create_directories(o.out_dir / "particles_000002.vtp.tmp");
  RunSummary sum;
  EXPECT_EQ(run_scenario(s, o, sum), kRunFailed);
  EXPECT_EQ(sum.status, "failed");
  EXPECT_TRUE(has(sum.notes, "cannot write '" + (o.out_dir / "particles_000002.vtp").string()))
      << sum.notes;
  EXPECT_TRUE(has(sum.notes, "Is a directory")) << sum.notes;
  EXPECT_TRUE(has(sum.notes, "this run wrote no checkpoint")) << sum.notes;
  // The collection lists the frames written before.
  EXPECT_TRUE(has(read_file(o.out_dir / "particles.pvd"), "particles_000001.vtp"));
  EXPECT_FALSE(has(read_file(o.out_dir / "particles.pvd"), "particles_000002.vtp"));
}

// run.log on a full disk: spdlog reports its failed writes to a handler, not
// to the run, so the run used to end "completed" with an empty log. Now the
// run ends failed, naming run.log and the reason, with its other outputs.
TEST(RunFailure, LogOnAFullDiskFailsTheRunNamingTheFile) {
  const auto dir = fresh_dir("failure_log");
  const Scenario s = box(dir);
  RunOptions o = test_options(dir / "out", 1);
  fs::create_directories(o.out_dir);
  full_disk_at(o.out_dir / "run.log");
  RunSummary sum;
  EXPECT_EQ(run_scenario(s, o, sum), kRunFailed);
  EXPECT_EQ(sum.status, "failed");
  EXPECT_TRUE(has(sum.notes, "cannot write '" + (o.out_dir / "run.log").string() + "'"))
      << sum.notes;
  EXPECT_TRUE(has(sum.notes, "No space left on device")) << sum.notes;
  EXPECT_TRUE(has(sum.notes, "the run ended 'completed'")) << sum.notes;
  const std::string json = read_file(o.out_dir / "summary.json");
  EXPECT_TRUE(has(json, "\"status\": \"failed\"")) << json;
  EXPECT_TRUE(has(read_file(o.out_dir / "timeseries.csv"), "\n"));
}

// While a run lasts its folder says so: a run killed outright (SIGKILL, no
// handler runs) leaves summary.json with status "running" and the note that
// says what that means, not an earlier run's "completed".
TEST(RunFailure, KilledRunLeavesItsFolderMarkedRunning) {
  const auto dir = fresh_dir("failure_killed");
  RunOptions o = test_options(dir / "out", 1);
  {
    const Scenario done = box(dir);
    RunSummary sum;
    ASSERT_EQ(run_scenario(done, o, sum), kRunCompleted);
  }
  // The same box for 300 s of simulated time: far longer than the wait below.
  const Scenario s =
      write_scenario(dir, replace(example("box_settle"), "duration = 3.0", "duration = 300.0"));
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    RunSummary sum;
    (void)run_scenario(s, o, sum);
    _exit(0);
  }
  std::string json;
  for (int i = 0; i < 3000 && !has(json, "\"status\": \"running\""); ++i) {
    usleep(10000);
    json = read_file(o.out_dir / "summary.json");
  }
  usleep(200000);  // let the run get into its loaded stage
  kill(child, SIGKILL);
  int wstatus = 0;
  waitpid(child, &wstatus, 0);
  ASSERT_TRUE(WIFSIGNALED(wstatus)) << "the run ended before it was killed";
  json = read_file(o.out_dir / "summary.json");
  EXPECT_TRUE(has(json, "\"status\": \"running\"")) << json;
  EXPECT_FALSE(has(json, "completed")) << json;
  EXPECT_TRUE(has(json, "if no trackbed is running on this folder, it was killed or crashed"))
      << json;
  EXPECT_TRUE(has(read_file(o.out_dir / "summary.txt"), "status: running"));
}
