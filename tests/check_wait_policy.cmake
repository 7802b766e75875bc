# The program's OpenMP wait policy (issue 20, apps/trackbed/include/trackbed/app/wait_policy.hpp):
# without OMP_WAIT_POLICY the OpenMP runtime that runs the program waits passively,
# and the run log says so; a user's OMP_WAIT_POLICY is kept. What the runtime uses is
# read from libgomp's own report (OMP_DISPLAY_ENV=verbose: GOMP_SPINCOUNT is 0 when
# passive, 3e10 when active, 300000 by default), printed when it starts; with the
# passive default the program is started twice (the re-execution), so the last report
# is the one of the runtime that runs it.
#   cmake -DTRACKBED=<the trackbed program> -DSCENARIO=<a small DEM scenario> -DOUT=<folder>
#         -P check_wait_policy.cmake
cmake_minimum_required(VERSION 3.25)
set(bad "")
# Runs the program on the scenario; sets spincount (the last report's) and log (run.log).
function(run_case name)
  file(REMOVE_RECURSE "${OUT}/${name}")
  execute_process(COMMAND "${TRACKBED}" run "${SCENARIO}" --threads 2 --no-figures
                          --out "${OUT}/${name}"
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${name}: trackbed run failed with ${rc}:\n${out}\n${err}")
  endif()
  string(REGEX MATCHALL "GOMP_SPINCOUNT = '[0-9]+'" reports "${out}${err}")
  list(LENGTH reports n)
  list(POP_BACK reports last)
  file(READ "${OUT}/${name}/run.log" log)
  set(spincount "${last}" PARENT_SCOPE)
  set(reports ${n} PARENT_SCOPE)
  set(log "${log}" PARENT_SCOPE)
endfunction()

set(ENV{OMP_DISPLAY_ENV} verbose)
unset(ENV{OMP_WAIT_POLICY})
run_case(default)
if(NOT spincount STREQUAL "GOMP_SPINCOUNT = '0'")
  string(APPEND bad "  OMP_WAIT_POLICY unset: the runtime reports ${spincount}, expected 0 (passive)\n")
endif()
if(NOT log MATCHES "OpenMP wait policy: PASSIVE \\(trackbed's default")
  string(APPEND bad "  OMP_WAIT_POLICY unset: run.log does not say the passive default\n")
endif()

set(ENV{OMP_WAIT_POLICY} ACTIVE)
run_case(active)
if(NOT spincount STREQUAL "GOMP_SPINCOUNT = '30000000000'" OR NOT reports EQUAL 1)
  string(APPEND bad "  OMP_WAIT_POLICY=ACTIVE: ${reports} runtime report(s), the last ${spincount}; "
                    "expected one, 30000000000 (the user's setting, no re-execution)\n")
endif()
if(NOT log MATCHES "OpenMP wait policy: ACTIVE \\(from OMP_WAIT_POLICY\\)")
  string(APPEND bad "  OMP_WAIT_POLICY=ACTIVE: run.log does not name the user's setting\n")
endif()

if(bad)
  message(FATAL_ERROR "wait policy:\n${bad}")
endif()
message(STATUS "wait policy: passive by default, the user's setting kept")
