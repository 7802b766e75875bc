include(GoogleTest)

# One GoogleTest executable per library (tests/<lib>/*.cpp), plus the
# integration tests of the app. Test names containing "Slow" are skipped in the
# sanitizer pass of scripts/test (they still run in the Release pass).
function(trackbed_add_test_suite name)
  cmake_parse_arguments(ARG "" "LABEL" "DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cpp")
  if(NOT sources)
    return()
  endif()
  add_executable(test_${name} ${sources})
  target_link_libraries(test_${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gmock GTest::gtest_main)
  target_compile_definitions(test_${name} PRIVATE
    TRACKBED_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TRACKBED_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
  trackbed_configure_target(test_${name})
  gtest_discover_tests(test_${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS "${ARG_LABEL}" ENVIRONMENT "OMP_NUM_THREADS=2")
endfunction()

trackbed_add_test_suite(core LABEL unit DEPS trackbed::core)
trackbed_add_test_suite(granular LABEL unit DEPS trackbed::granular)
trackbed_add_test_suite(continuum LABEL unit DEPS trackbed::continuum)
# White-box tests of the solver protocol (libs/continuum/src/model_solver_access.hpp, not installed).
target_include_directories(test_continuum PRIVATE ${PROJECT_SOURCE_DIR}/libs/continuum/src)
trackbed_add_test_suite(coupling LABEL unit DEPS trackbed::coupling)
if(TRACKBED_BUILD_APPS AND TARGET trackbed_app)
  trackbed_add_test_suite(integration LABEL integration DEPS trackbed_app)
endif()
# The program's OpenMP wait policy, as libgomp reports it (issue 20). Label
# "program": it runs the trackbed executable, which the sanitizer stages of
# scripts/test (-L 'unit|integration') do not build.
if(TARGET trackbed AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_test(NAME wait_policy COMMAND ${CMAKE_COMMAND} -DTRACKBED=$<TARGET_FILE:trackbed>
           -DSCENARIO=${PROJECT_SOURCE_DIR}/examples/scenarios/sphere_impact.toml
           -DOUT=${CMAKE_CURRENT_BINARY_DIR}/wait_policy
           -P ${CMAKE_CURRENT_SOURCE_DIR}/check_wait_policy.cmake)
  set_tests_properties(wait_policy PROPERTIES LABELS program)
endif()

# Layering: core uses no other library, granular and continuum core alone (DESIGN.md §1).
add_test(NAME layering COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR}
         -P ${CMAKE_CURRENT_SOURCE_DIR}/check_layering.cmake)
set_tests_properties(layering PROPERTIES LABELS unit)

# The MPI decomposition's tests (TRACKBED_MPI=ON): one executable with its own main
# (MPI_Init), run under mpiexec on 1, 2 and 3 ranks (oversubscribed on a small
# machine; OpenMPI refuses root without its two opt-in variables, and its shared-memory
# transport's single-copy mode needs ptrace rights that containers often withhold, so
# it copies through the shared segment instead). Label "mpi".
if(TRACKBED_MPI AND TARGET trackbed_granular_mpi)
  file(GLOB granular_mpi_tests CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/granular_mpi/*.cpp")
  add_executable(test_granular_mpi ${granular_mpi_tests})
  target_link_libraries(test_granular_mpi PRIVATE trackbed::granular_mpi GTest::gtest)
  trackbed_configure_target(test_granular_mpi)
  foreach(n IN ITEMS 1 2 3)
    add_test(NAME granular_mpi_ranks${n}
             COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} ${n} --oversubscribe
                     ${MPIEXEC_PREFLAGS} $<TARGET_FILE:test_granular_mpi> ${MPIEXEC_POSTFLAGS})
    set_tests_properties(granular_mpi_ranks${n} PROPERTIES LABELS mpi PROCESSORS ${n} TIMEOUT 300
      ENVIRONMENT "OMP_NUM_THREADS=1;OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1;OMPI_MCA_btl_vader_single_copy_mechanism=none")
  endforeach()
endif()
# The coupled model over MPI (libs/coupling_mpi), on 1-3 ranks as above; the same
# GoogleTest main as the granular_mpi tests.
if(TRACKBED_MPI AND TARGET trackbed_coupling_mpi)
  file(GLOB coupling_mpi_tests CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/coupling_mpi/*.cpp")
  add_executable(test_coupling_mpi ${coupling_mpi_tests}
                                    ${CMAKE_CURRENT_SOURCE_DIR}/granular_mpi/main.cpp)
  target_link_libraries(test_coupling_mpi PRIVATE trackbed::coupling_mpi GTest::gtest)
  trackbed_configure_target(test_coupling_mpi)
  foreach(n IN ITEMS 1 2 3)
    add_test(NAME coupling_mpi_ranks${n}
             COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} ${n} --oversubscribe
                     ${MPIEXEC_PREFLAGS} $<TARGET_FILE:test_coupling_mpi> ${MPIEXEC_POSTFLAGS})
    set_tests_properties(coupling_mpi_ranks${n} PROPERTIES LABELS mpi PROCESSORS ${n} TIMEOUT 300
      ENVIRONMENT "OMP_NUM_THREADS=1;OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1;OMPI_MCA_btl_vader_single_copy_mechanism=none")
  endforeach()
endif()
