# Installation and the CMake package: find_package(trackbed [COMPONENTS ...]) gives
# trackbed::core (header-only; loaded with every other component), trackbed::granular,
# trackbed::continuum and trackbed::coupling. Each library is a
# component with its own export set (cmake/TrackbedLibrary.cmake), and the config file
# (cmake/trackbedConfig.cmake.in) finds only the packages of the components asked for.
include(CMakePackageConfigHelpers)
set(TRACKBED_CMAKE_DIR "${CMAKE_INSTALL_LIBDIR}/cmake/trackbed")
set(TRACKBED_PACKAGE_COMPONENTS core granular continuum coupling)

# What each component needs: the components it links, directly or through another
# component (loaded before it; the config file does not follow them further) and the
# packages whose targets its link interface names. A static library's interface holds
# its private link needs too ($<LINK_ONLY:...>), so granular needs OpenMP, fmt, spdlog
# and Qhull although its public headers include Eigen only; continuum needs CHOLMOD
# and no Qhull. Checked below against the targets' INTERFACE_LINK_LIBRARIES.
set(TRACKBED_core_COMPONENTS "")
set(TRACKBED_core_PACKAGES "")
set(TRACKBED_granular_COMPONENTS core)
set(TRACKBED_granular_PACKAGES Eigen3 OpenMP fmt spdlog Qhull)
set(TRACKBED_continuum_COMPONENTS core)
set(TRACKBED_continuum_PACKAGES Eigen3 CHOLMOD OpenMP fmt spdlog)
set(TRACKBED_coupling_COMPONENTS core granular continuum)
set(TRACKBED_coupling_PACKAGES "")
# The package that defines an imported target's namespace.
set(TRACKBED_PACKAGE_OF_Eigen3 Eigen3)
set(TRACKBED_PACKAGE_OF_SuiteSparse CHOLMOD)
set(TRACKBED_PACKAGE_OF_OpenMP OpenMP)
set(TRACKBED_PACKAGE_OF_fmt fmt)
set(TRACKBED_PACKAGE_OF_spdlog spdlog)
set(TRACKBED_PACKAGE_OF_Qhull Qhull)
foreach(component IN LISTS TRACKBED_PACKAGE_COMPONENTS)
  # Everything the component's link interface names must be found by the config file
  # (directly, or by a component it loads first).
  set(covered ${TRACKBED_${component}_PACKAGES})
  foreach(dep IN LISTS TRACKBED_${component}_COMPONENTS)
    list(APPEND covered ${TRACKBED_${dep}_PACKAGES})
    foreach(indirect IN LISTS TRACKBED_${dep}_COMPONENTS)
      if(NOT indirect IN_LIST TRACKBED_${component}_COMPONENTS)
        message(FATAL_ERROR "cmake/TrackbedPackage.cmake: trackbed::${component} loads ${dep}, "
                            "which needs ${indirect}; add ${indirect} to TRACKBED_${component}_COMPONENTS")
      endif()
    endforeach()
  endforeach()
  get_target_property(links trackbed_${component} INTERFACE_LINK_LIBRARIES)
  foreach(link IN LISTS links)
    string(REGEX REPLACE "^\\$<LINK_ONLY:(.*)>$" "\\1" link "${link}")
    if(link MATCHES "^trackbed::(.+)$")
      if(NOT CMAKE_MATCH_1 IN_LIST TRACKBED_${component}_COMPONENTS)
        message(FATAL_ERROR "cmake/TrackbedPackage.cmake: trackbed::${component} links ${link}; "
                            "add ${CMAKE_MATCH_1} to TRACKBED_${component}_COMPONENTS")
      endif()
    elseif(link MATCHES "^([A-Za-z0-9_]+)::")
      set(package "${TRACKBED_PACKAGE_OF_${CMAKE_MATCH_1}}")
      if(NOT package OR NOT package IN_LIST covered)
        message(FATAL_ERROR "cmake/TrackbedPackage.cmake: trackbed::${component} links ${link}, "
                            "which the installed package would not find; add its package to "
                            "TRACKBED_${component}_PACKAGES (and TRACKBED_PACKAGE_OF_${CMAKE_MATCH_1})")
      endif()
    endif()
  endforeach()
  install(EXPORT trackbed_${component}Targets NAMESPACE trackbed::
          DESTINATION "${TRACKBED_CMAKE_DIR}")
endforeach()

# Recorded in the config file: whether trackbed::granular was built with -march=native
# (only installed with TRACKBED_INSTALL_NATIVE=ON; cmake/TrackbedNativeArch.cmake).
set(TRACKBED_PACKAGE_NATIVE_ARCH OFF)
if(TRACKBED_NATIVE_ARCH AND TRACKBED_HAVE_MARCH_NATIVE)
  set(TRACKBED_PACKAGE_NATIVE_ARCH ON)
endif()
configure_package_config_file(cmake/trackbedConfig.cmake.in
  "${CMAKE_CURRENT_BINARY_DIR}/trackbedConfig.cmake" INSTALL_DESTINATION "${TRACKBED_CMAKE_DIR}")
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/trackbedConfigVersion.cmake"
  COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/trackbedConfig.cmake"
              "${CMAKE_CURRENT_BINARY_DIR}/trackbedConfigVersion.cmake"
              cmake/FindCHOLMOD.cmake
        DESTINATION "${TRACKBED_CMAKE_DIR}")
