# An outside project that uses the installed trackbed package.
# Build: cmake -S examples/custom_driver -B build/consumer -DCMAKE_PREFIX_PATH=<install prefix>
cmake_minimum_required(VERSION 3.25)
project(custom_driver LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(trackbed REQUIRED)
add_executable(custom_driver main.cpp)
target_link_libraries(custom_driver PRIVATE trackbed::coupling trackbed::granular trackbed::continuum)
