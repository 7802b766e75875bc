# bench_<lib> from benchmarks/<lib>/*.cpp. Each gets a smoke run in ctest with
# TRACKBED_BENCH_SMOKE=1 (benchmarks shrink their problems when it is set) and
# a minimal measuring time, so that they never rot.
function(trackbed_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cpp")
  if(NOT sources)
    return()
  endif()
  add_executable(bench_${name} ${sources})
  target_link_libraries(bench_${name} PRIVATE ${ARG_DEPS} benchmark::benchmark benchmark::benchmark_main)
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
