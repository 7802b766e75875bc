# trackbed::continuum — hex20 FEM with Newmark dynamics (DESIGN.md §4).
# Must never depend on trackbed::granular (checked by tests/check_layering.cmake).
trackbed_add_library(continuum DEPS Eigen3::Eigen SuiteSparse::CHOLMOD OpenMP::OpenMP_CXX fmt::fmt spdlog::spdlog)
