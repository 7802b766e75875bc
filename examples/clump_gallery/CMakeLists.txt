# clump_gallery: generates ballast stones, writes ParaView files, prints their quality.
add_executable(clump_gallery main.cpp)
target_link_libraries(clump_gallery PRIVATE trackbed::granular)
trackbed_configure_target(clump_gallery)
