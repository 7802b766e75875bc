# trackbed::coupling_mpi — the coupled DEM-FE model with the DEM in slabs over MPI ranks
# and the FE on rank 0 (issue 22, docs/notes/mpi.md). Built only with -DTRACKBED_MPI=ON;
# uses trackbed::coupling and trackbed::granular_mpi (and what lies below them) and MPI.
# Not installed yet (not a package component), as trackbed::granular_mpi.
file(GLOB coupling_mpi_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp")
add_library(trackbed_coupling_mpi STATIC ${coupling_mpi_sources})
add_library(trackbed::coupling_mpi ALIAS trackbed_coupling_mpi)
target_include_directories(trackbed_coupling_mpi PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_compile_features(trackbed_coupling_mpi PUBLIC cxx_std_20)
target_link_libraries(trackbed_coupling_mpi PUBLIC trackbed::coupling trackbed::granular_mpi
                                                   MPI::MPI_CXX)
trackbed_configure_target(trackbed_coupling_mpi)
