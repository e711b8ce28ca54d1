# Plain C++: mesh, grid placement, settings, the exact CPU voxelizer. No Vulkan, no file formats.
file(GLOB CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(voxcore STATIC ${CORE_SOURCES})
target_include_directories(voxcore PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(voxcore PUBLIC TBB::tbb)
target_compile_definitions(voxcore PUBLIC VOXELIZE_VERSION="${PROJECT_VERSION}")
# The distance band's loops vectorize only where sqrt need not set errno (it never sees a negative there: squared
# distances) and compares may be if-converted (no trapping math: no program of ours enables FP exceptions). Neither
# changes a value (no reassociation, no contraction): the band's bytes stay the same on every CPU.
set_source_files_properties(distance.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math")
