# The pipeline every front end calls (bake.h): load -> grid -> voxelize -> write, with the option rules.
add_library(voxbake STATIC bake.cpp)
target_link_libraries(voxbake PUBLIC voxcore PRIVATE voxio voxgpu spdlog::spdlog fmt::fmt)
