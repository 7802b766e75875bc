# trackbed::granular_mpi — the DEM engine decomposed into slabs over MPI ranks (issue 22,
# docs/notes/mpi.md). Built only with -DTRACKBED_MPI=ON; uses trackbed::granular (and
# core below it) and MPI, nothing else of trackbed. Not installed yet (not a package
# component): its interface is the first part of issue 22 and still moves.
file(GLOB granular_mpi_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp")
add_library(trackbed_granular_mpi STATIC ${granular_mpi_sources})
add_library(trackbed::granular_mpi ALIAS trackbed_granular_mpi)
target_include_directories(trackbed_granular_mpi PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_compile_features(trackbed_granular_mpi PUBLIC cxx_std_20)
target_link_libraries(trackbed_granular_mpi PUBLIC trackbed::granular MPI::MPI_CXX)
trackbed_configure_target(trackbed_granular_mpi)
