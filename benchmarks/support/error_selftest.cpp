// The benchmark main's own test (ctest bench_main_fails_on_error, WILL_FAIL): one
// benchmark passes, one fails its sanity check; the program must exit non-zero.
#include <benchmark/benchmark.h>

namespace {

void BM_SanityCheckPasses(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(state.iterations());
}
BENCHMARK(BM_SanityCheckPasses);

void BM_SanityCheckFails(benchmark::State& state) {
  state.SkipWithError("the sanity check failed (on purpose: the main must exit non-zero)");
  for (auto _ : state) benchmark::DoNotOptimize(state.iterations());
}
BENCHMARK(BM_SanityCheckFails);

}  // namespace
