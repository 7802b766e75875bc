# trackbed::core — header-only layer below every library: raw-byte state I/O
# (binary_io.hpp), the atomic file write (atomic_file.hpp), XML/JSON text escaping
# (text_escape.hpp) and the raw appended data block of VTK XML files (vtk_appended.hpp,
# shared by continuum's .vtu and granular's .vtp writers). It depends on nothing of trackbed (checked by
# tests/check_layering.cmake), so that granular and continuum can share it without
# depending on each other. Installed as the package component `core`, which the
# other components load.
add_library(trackbed_core INTERFACE)
add_library(trackbed::core ALIAS trackbed_core)
set_target_properties(trackbed_core PROPERTIES EXPORT_NAME core)
target_include_directories(trackbed_core INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(trackbed_core INTERFACE cxx_std_20)
install(TARGETS trackbed_core EXPORT trackbed_coreTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
