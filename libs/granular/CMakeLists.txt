# trackbed::granular — DEM of rigid sphere clumps (DESIGN.md §3).
# Depends on trackbed::core alone of trackbed; never on trackbed::continuum (checked by
# tests/check_layering.cmake).
# Sources: src/*.cpp (globbed). The Engine is split along its jobs over src/engine*.cpp, which
# share the private header src/engine_impl.hpp (Engine::Impl).
trackbed_add_library(granular DEPS trackbed::core Eigen3::Eigen OpenMP::OpenMP_CXX fmt::fmt spdlog::spdlog Qhull::qhull_r)
# The contact kernels call std::sqrt per contact; without errno semantics it is a
# single instruction (no branch to libm). Nothing here reads errno.
target_compile_options(trackbed_granular PRIVATE -fno-math-errno)
