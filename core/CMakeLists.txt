# Plain C++: mesh, grid placement, settings, the exact CPU voxelizer. No Vulkan, no file formats.
file(GLOB CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(voxcore STATIC ${CORE_SOURCES})
target_include_directories(voxcore PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(voxcore PUBLIC TBB::tbb)
target_compile_definitions(voxcore PUBLIC VOXELIZE_VERSION="${PROJECT_VERSION}")
