# Every dependency comes from a Debian 12 package (scripts/install-deps);
# nothing is downloaded at configure or build time.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(CHOLMOD REQUIRED)             # cmake/FindCHOLMOD.cmake
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(Qhull REQUIRED)
if(TRACKBED_BUILD_APPS)
  find_package(tomlplusplus REQUIRED)
  find_package(CLI11 REQUIRED)
endif()
if(TRACKBED_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(TRACKBED_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()
