# Every examples/<name>/ with a CMakeLists.txt is part of the build, except the outside
# projects: those whose CMakeLists.txt calls find_package(trackbed ...) are built
# against the installed package (custom_driver, dem_drop_test, abaqus_static,
# user_material; scripts/test installs the package and builds and runs each of them).
file(GLOB children LIST_DIRECTORIES true "${CMAKE_CURRENT_SOURCE_DIR}/*")
foreach(child IN LISTS children)
  get_filename_component(name "${child}" NAME)
  if(IS_DIRECTORY "${child}" AND EXISTS "${child}/CMakeLists.txt")
    file(STRINGS "${child}/CMakeLists.txt" outside REGEX "^[ \t]*find_package\\(trackbed[ \t)]")
    if(NOT outside)
      add_subdirectory(${name})
    endif()
  endif()
endforeach()
