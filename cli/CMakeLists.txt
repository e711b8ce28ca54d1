add_library(voxcli STATIC cli.cpp)
target_link_libraries(voxcli PUBLIC voxcore PRIVATE voxbake voxio voxgpu CLI11::CLI11 spdlog::spdlog fmt::fmt)
add_executable(voxelize main.cpp)
target_link_libraries(voxelize PRIVATE voxcli)
# jemalloc with transparent huge pages for the whole process (allocator.cpp says why). Off for sanitizer builds,
# which bring their own allocator.
option(VOXELIZE_JEMALLOC "Link the voxelize executable against jemalloc (huge-page backed arenas)" ON)
if(VOXELIZE_JEMALLOC)
    find_library(VOXELIZE_JEMALLOC_LIBRARY NAMES jemalloc REQUIRED)
    target_sources(voxelize PRIVATE allocator.cpp)
    target_link_libraries(voxelize PRIVATE ${VOXELIZE_JEMALLOC_LIBRARY})
endif()
install(TARGETS voxelize)
