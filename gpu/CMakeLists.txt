# Vulkan voxelization. Takes core types in, gives core types back.
file(GLOB GPU_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(voxgpu STATIC ${GPU_SOURCES})
target_link_libraries(voxgpu PUBLIC voxcore PRIVATE Vulkan::Vulkan voxshaders spdlog::spdlog fmt::fmt)
