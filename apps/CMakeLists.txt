# The `trackbed` command-line program. Its code lives in the internal static
# library trackbed_app (so that tests/integration can drive it); main.cpp only
# parses the command line.
file(GLOB_RECURSE trackbed_app_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/trackbed/src/*.cpp")
add_library(trackbed_app STATIC ${trackbed_app_sources})
target_include_directories(trackbed_app PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/trackbed/include")
target_link_libraries(trackbed_app PUBLIC trackbed::coupling trackbed::granular trackbed::continuum trackbed::core
  CLI11::CLI11 tomlplusplus::tomlplusplus fmt::fmt spdlog::spdlog OpenMP::OpenMP_CXX)
target_compile_definitions(trackbed_app PUBLIC TRACKBED_VERSION="${PROJECT_VERSION}"
  TRACKBED_SOURCE_DIR_APP="${PROJECT_SOURCE_DIR}")
trackbed_configure_target(trackbed_app)

add_executable(trackbed trackbed/main.cpp)
target_link_libraries(trackbed PRIVATE trackbed_app)
trackbed_configure_target(trackbed)
install(TARGETS trackbed RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
