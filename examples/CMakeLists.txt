# Every examples/<name>/ with a CMakeLists.txt is part of the build, except
# custom_driver, which is a separate project built against the installed package.
file(GLOB children LIST_DIRECTORIES true "${CMAKE_CURRENT_SOURCE_DIR}/*")
foreach(child IN LISTS children)
  get_filename_component(name "${child}" NAME)
  if(IS_DIRECTORY "${child}" AND EXISTS "${child}/CMakeLists.txt" AND NOT name STREQUAL "custom_driver")
    add_subdirectory(${name})
  endif()
endforeach()
