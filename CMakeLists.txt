cmake_minimum_required(VERSION 3.25)
project(trackbed VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Combined DEM-FEM simulation of ballasted railway track")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(TRACKBED_WERROR "Treat compiler warnings as errors" OFF)
option(TRACKBED_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(TRACKBED_BUILD_TESTS "Build the GoogleTest suites" ON)
option(TRACKBED_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(TRACKBED_BUILD_APPS "Build the trackbed command-line program" ON)
option(TRACKBED_BUILD_EXAMPLES "Build the examples" ON)
# The MPI domain decomposition of the DEM (libs/granular_mpi, issue 22): OFF by default;
# the serial libraries, the app and their results do not depend on it.
option(TRACKBED_MPI "Build trackbed::granular_mpi (the DEM over MPI ranks) and its tests" OFF)
# -march=native for the DEM library and the FE single-precision substitution
# (cmake/TrackbedNativeArch.cmake): ON by default for local builds (tests, benchmarks,
# the app run where it was built). Such a build is for this machine only: `cmake
# --install` refuses it (unless TRACKBED_INSTALL_NATIVE), so that no package needs the
# build CPU's instruction set. Packages: configure with OFF.
option(TRACKBED_NATIVE_ARCH
  "Compile trackbed::granular and continuum's single-precision substitution for the build machine's CPU (-march=native; local builds only: cmake --install refuses such a build unless TRACKBED_INSTALL_NATIVE=ON; OFF for packages that run on any x86-64)" ON)
option(TRACKBED_INSTALL_NATIVE
  "Let cmake --install install a TRACKBED_NATIVE_ARCH=ON build anyway (it runs only on CPUs with the build machine's instruction set)" OFF)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(TrackbedDependencies)
include(TrackbedWarnings)
include(TrackbedNativeArch)
include(GNUInstallDirs)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

add_subdirectory(libs/core)
add_subdirectory(libs/granular)
trackbed_native_arch(trackbed_granular)
add_subdirectory(libs/continuum)
add_subdirectory(libs/coupling)
if(TRACKBED_MPI)
  find_package(MPI 3.0 REQUIRED COMPONENTS CXX)
  add_subdirectory(libs/granular_mpi)
  add_subdirectory(libs/coupling_mpi)
endif()
if(TRACKBED_BUILD_APPS)
  add_subdirectory(apps)
endif()
if(TRACKBED_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(TRACKBED_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TRACKBED_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()

include(TrackbedPackage)
