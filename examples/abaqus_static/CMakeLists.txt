# abaqus_static: a static FE solve of the Abaqus/CalculiX deck column.inp against the
# closed form of uniaxial stress (FE only). An outside project that needs only the
# continuum component of the installed package:
#   cmake -S examples/abaqus_static -B build/abaqus_static -DCMAKE_PREFIX_PATH=<prefix>
cmake_minimum_required(VERSION 3.25)
project(abaqus_static LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(trackbed REQUIRED COMPONENTS continuum)
add_executable(abaqus_static main.cpp)
target_link_libraries(abaqus_static PRIVATE trackbed::continuum)
# The deck next to this file (a path on the command line replaces it).
target_compile_definitions(abaqus_static PRIVATE
  ABAQUS_STATIC_DECK="${CMAKE_CURRENT_SOURCE_DIR}/column.inp")
