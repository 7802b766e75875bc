# embankment_capacity: static limit load of the reference embankment under a
# uniform pressure on its top (FE only), against the squeezed-layer estimate.
add_executable(embankment_capacity main.cpp)
target_link_libraries(embankment_capacity PRIVATE trackbed::continuum)
trackbed_configure_target(embankment_capacity)
