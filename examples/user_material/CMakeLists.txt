# user_material: a material law written outside the library (linear elasticity by its
# Lame constants), run by the Model per block and checked against the built-in
# LinearElastic at a Gauss point and on a small hex20 block (FE only). An outside
# project that needs only the continuum component of the installed package:
#   cmake -S examples/user_material -B build/user_material -DCMAKE_PREFIX_PATH=<prefix>
cmake_minimum_required(VERSION 3.25)
project(user_material LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(trackbed REQUIRED COMPONENTS continuum)
add_executable(user_material main.cpp)
target_link_libraries(user_material PRIVATE trackbed::continuum)
