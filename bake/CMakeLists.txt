# The pipeline every front end calls (bake.h): load -> grid -> voxelize -> write, with the option rules; batch.h runs
# many assets through one device.
add_library(voxbake STATIC bake.cpp batch.cpp)
target_link_libraries(voxbake PUBLIC voxcore PRIVATE voxio voxgpu spdlog::spdlog fmt::fmt)
