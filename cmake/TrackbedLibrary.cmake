# trackbed_add_library(<name> DEPS <link deps...>): the static library
# trackbed_<name> (alias trackbed::<name>) from libs/<name>/src/*.cpp, with
# public headers under libs/<name>/include/trackbed/<name>/.
# Installed as the package component <name>: its own export set
# trackbed_<name>Targets (lib/cmake/trackbed/trackbed_<name>Targets.cmake), so that
# find_package(trackbed COMPONENTS <name>) loads that component alone
# (cmake/trackbedConfig.cmake.in, cmake/TrackbedPackage.cmake).
function(trackbed_add_library name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB_RECURSE sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp")
  add_library(trackbed_${name} STATIC ${sources})
  add_library(trackbed::${name} ALIAS trackbed_${name})
  set_target_properties(trackbed_${name} PROPERTIES EXPORT_NAME ${name} OUTPUT_NAME trackbed_${name})
  target_include_directories(trackbed_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_features(trackbed_${name} PUBLIC cxx_std_20)
  target_link_libraries(trackbed_${name} PUBLIC ${ARG_DEPS})
  trackbed_configure_target(trackbed_${name})
  install(TARGETS trackbed_${name} EXPORT trackbed_${name}Targets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endfunction()
