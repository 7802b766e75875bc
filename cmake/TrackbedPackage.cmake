# Installation and the CMake package: find_package(trackbed) gives
# trackbed::granular, trackbed::continuum and trackbed::coupling.
include(CMakePackageConfigHelpers)
set(TRACKBED_CMAKE_DIR "${CMAKE_INSTALL_LIBDIR}/cmake/trackbed")
install(EXPORT trackbedTargets NAMESPACE trackbed:: DESTINATION "${TRACKBED_CMAKE_DIR}")
configure_package_config_file(cmake/trackbedConfig.cmake.in
  "${CMAKE_CURRENT_BINARY_DIR}/trackbedConfig.cmake" INSTALL_DESTINATION "${TRACKBED_CMAKE_DIR}")
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/trackbedConfigVersion.cmake"
  COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/trackbedConfig.cmake"
              "${CMAKE_CURRENT_BINARY_DIR}/trackbedConfigVersion.cmake"
              cmake/FindCHOLMOD.cmake
        DESTINATION "${TRACKBED_CMAKE_DIR}")
