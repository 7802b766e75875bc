# The `trackbed` command-line program. Its code lives in the internal static
# library trackbed_app (so that tests/integration can drive it); main.cpp only
# parses the command line.
add_executable(trackbed trackbed/main.cpp)
target_link_libraries(trackbed PRIVATE trackbed::coupling CLI11::CLI11 tomlplusplus::tomlplusplus)
target_compile_definitions(trackbed PRIVATE TRACKBED_VERSION="${PROJECT_VERSION}")
trackbed_configure_target(trackbed)
install(TARGETS trackbed RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
