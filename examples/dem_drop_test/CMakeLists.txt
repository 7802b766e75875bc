# dem_drop_test: a sphere dropped on a plane with a chosen contact law and material
# parameters; its measured restitution against the pair's (DEM only). An outside
# project that needs only the granular component of the installed package:
#   cmake -S examples/dem_drop_test -B build/dem_drop_test -DCMAKE_PREFIX_PATH=<prefix>
cmake_minimum_required(VERSION 3.25)
project(dem_drop_test LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(trackbed REQUIRED COMPONENTS granular)
add_executable(dem_drop_test main.cpp)
target_link_libraries(dem_drop_test PRIVATE trackbed::granular)
