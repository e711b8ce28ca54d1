# The only place that includes tinygltf, tinyobjloader and OpenVDB headers.
file(GLOB IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(voxio STATIC ${IO_SOURCES})
target_link_libraries(voxio PUBLIC voxcore PRIVATE tinyobjloader::tinyobjloader OpenVDB::openvdb spdlog::spdlog fmt::fmt)
