# bench_<lib> from benchmarks/<lib>/*.cpp. Each gets a smoke run in ctest with
# TRACKBED_BENCH_SMOKE=1 (benchmarks shrink their problems when it is set) and
# a minimal measuring time, so that they never rot. Their main() is
# support/main.cpp: it exits non-zero when a benchmark reports an error
# (SkipWithError: a failed sanity check) or none ran, so the smoke run fails then.
add_library(trackbed_bench_main OBJECT support/main.cpp)
target_link_libraries(trackbed_bench_main PRIVATE benchmark::benchmark)
trackbed_configure_target(trackbed_bench_main)

function(trackbed_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cpp")
  if(NOT sources)
    return()
  endif()
  add_executable(bench_${name} ${sources})
  target_link_libraries(bench_${name} PRIVATE ${ARG_DEPS} trackbed_bench_main benchmark::benchmark)
  trackbed_configure_target(bench_${name})
  if(TRACKBED_BUILD_TESTS)
    add_test(NAME bench_${name}_smoke COMMAND bench_${name} --benchmark_min_time=0.000001)
    set_tests_properties(bench_${name}_smoke PROPERTIES LABELS benchmark
      ENVIRONMENT "TRACKBED_BENCH_SMOKE=1;OMP_NUM_THREADS=2")
  endif()
endfunction()

trackbed_add_benchmark(granular DEPS trackbed::granular)
trackbed_add_benchmark(continuum DEPS trackbed::continuum)
trackbed_add_benchmark(coupling DEPS trackbed::coupling)
# The job itself (issue 20): the track model of apps/trackbed, its internal
# TrackSimulation included (model_track.hpp); the pour cache of its default
# input is kept in the build folder between runs.
if(TARGET trackbed_app)
  trackbed_add_benchmark(track DEPS trackbed_app)
  target_include_directories(bench_track PRIVATE "${PROJECT_SOURCE_DIR}/apps/trackbed/src")
  target_compile_definitions(bench_track PRIVATE
    TRACKBED_BENCH_TRACK_CACHE_DIR="${CMAKE_CURRENT_BINARY_DIR}/bench_track_cache")
endif()

# The main's own check: a program with one failing sanity check must fail.
add_executable(bench_main_selftest support/error_selftest.cpp)
target_link_libraries(bench_main_selftest PRIVATE trackbed_bench_main benchmark::benchmark)
trackbed_configure_target(bench_main_selftest)
if(TRACKBED_BUILD_TESTS)
  add_test(NAME bench_main_fails_on_error COMMAND bench_main_selftest --benchmark_min_time=0.000001)
  set_tests_properties(bench_main_fails_on_error PROPERTIES LABELS benchmark WILL_FAIL TRUE)
  add_test(NAME bench_main_fails_when_nothing_ran
           COMMAND bench_main_selftest --benchmark_filter=NoSuchBenchmark)
  set_tests_properties(bench_main_fails_when_nothing_ran PROPERTIES LABELS benchmark WILL_FAIL TRUE)
  add_test(NAME bench_main_passes COMMAND bench_main_selftest --benchmark_min_time=0.000001
           --benchmark_filter=Passes)
  set_tests_properties(bench_main_passes PROPERTIES LABELS benchmark)
endif()

# The MPI decomposition's weak scaling (TRACKBED_MPI=ON; docs/notes/mpi.md): its own
# main (MPI_Init); a smoke run on 2 ranks, label mpi.
if(TRACKBED_MPI AND TARGET trackbed_granular_mpi)
  add_executable(bench_granular_mpi granular_mpi/bench_granular_mpi.cpp)
  target_link_libraries(bench_granular_mpi PRIVATE trackbed::granular_mpi benchmark::benchmark)
  trackbed_configure_target(bench_granular_mpi)
  if(TRACKBED_BUILD_TESTS)
    add_test(NAME bench_granular_mpi_smoke
             COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} 2 --oversubscribe
                     ${MPIEXEC_PREFLAGS} $<TARGET_FILE:bench_granular_mpi> ${MPIEXEC_POSTFLAGS})
    set_tests_properties(bench_granular_mpi_smoke PROPERTIES LABELS "mpi;benchmark" PROCESSORS 2
      ENVIRONMENT "TRACKBED_BENCH_SMOKE=1;OMP_NUM_THREADS=1;OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
  endif()
endif()
