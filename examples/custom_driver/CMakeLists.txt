# custom_driver: a coupled DEM-FEM driver written outside the trackbed tree: a bed of
# clumps poured onto an FE block, coupled (coupling::CoupledModel), loaded by a plate;
# prints the plate's settlement and checks the FE support against the weight carried;
# writes one ParaView frame of the bed (spheres and force chains, .vtp).
# Built against the installed package (all three components):
#   cmake -S examples/custom_driver -B build/custom_driver -DCMAKE_PREFIX_PATH=<prefix>
cmake_minimum_required(VERSION 3.25)
project(custom_driver LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(trackbed REQUIRED COMPONENTS coupling)
add_executable(custom_driver main.cpp)
target_link_libraries(custom_driver PRIVATE trackbed::coupling)
