// main() of every benchmark program, in place of benchmark::benchmark_main: it
// runs the benchmarks as Google Benchmark's own main does and exits non-zero when
// a benchmark reported an error (State::SkipWithError, e.g. a failed sanity check
// of the problem it measures) or when no benchmark ran, so that the ctest smoke
// runs (benchmarks/CMakeLists.txt) fail on either. The console and file reporters
// are Google Benchmark's defaults: the display reporter is wrapped, not replaced.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <string>
#include <vector>

namespace {

/// Forwards everything to the default display reporter and records the runs that
/// reported an error.
class ErrorRecordingReporter : public benchmark::BenchmarkReporter {
 public:
  explicit ErrorRecordingReporter(benchmark::BenchmarkReporter* display) : display_(display) {}

  bool ReportContext(const Context& context) override { return display_->ReportContext(context); }
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs)
      if (r.error_occurred) errors_.push_back(r.benchmark_name() + ": " + r.error_message);
    display_->ReportRuns(runs);
  }
  void Finalize() override { display_->Finalize(); }

  [[nodiscard]] const std::vector<std::string>& errors() const { return errors_; }

 private:
  benchmark::BenchmarkReporter* display_;  // owned by Google Benchmark
  std::vector<std::string> errors_;
};

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  ErrorRecordingReporter reporter(benchmark::CreateDefaultDisplayReporter());
  const std::size_t ran = benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  if (!reporter.errors().empty()) {
    std::fprintf(stderr, "%zu benchmark(s) reported an error:\n", reporter.errors().size());
    for (const std::string& e : reporter.errors()) std::fprintf(stderr, "  %s\n", e.c_str());
    return 1;
  }
  if (ran == 0) {
    std::fprintf(stderr, "no benchmark matched the filter: nothing was run\n");
    return 1;
  }
  return 0;
}
