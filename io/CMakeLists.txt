# The only place that includes tinygltf, tinyobjloader and OpenVDB headers.
file(GLOB IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(voxio STATIC ${IO_SOURCES})
# stb_image decodes textures (io/texture_decode.cpp): Debian's libstb-dev compiles the implementations into libstb.
# GLOBAL, so that the tests (stb_image_write for their PNGs) and the fuzz targets link it too.
find_path(STB_INCLUDE_DIR stb_image.h PATH_SUFFIXES stb)
find_library(STB_LIBRARY stb)
if(NOT STB_INCLUDE_DIR OR NOT STB_LIBRARY)
    message(FATAL_ERROR "stb (stb_image.h and libstb) not found: install libstb-dev (scripts/install-deps.sh), or pass "
                        "-DSTB_INCLUDE_DIR=<folder of stb_image.h> -DSTB_LIBRARY=<libstb>")
endif()
add_library(vox_stb INTERFACE IMPORTED GLOBAL)
target_include_directories(vox_stb INTERFACE ${STB_INCLUDE_DIR})
target_link_libraries(vox_stb INTERFACE ${STB_LIBRARY})

# Compressed glTF geometry (io/gltf_compression.cpp): Debian's libdraco-dev and libmeshoptimizer-dev ship CMake
# packages (draco::draco, meshoptimizer::meshoptimizer); libdraco-dev also a pkg-config file, which is the fallback.
find_package(draco CONFIG QUIET)
if(TARGET draco::draco)
    set(VOX_DRACO draco::draco)
else()
    find_package(PkgConfig QUIET)
    if(PkgConfig_FOUND)
        pkg_check_modules(VOX_DRACO_PC QUIET IMPORTED_TARGET draco)
    endif()
    if(NOT TARGET PkgConfig::VOX_DRACO_PC)
        message(FATAL_ERROR "draco not found: install libdraco-dev (scripts/install-deps.sh), or pass -Ddraco_DIR=")
    endif()
    set(VOX_DRACO PkgConfig::VOX_DRACO_PC)
endif()
find_package(meshoptimizer CONFIG QUIET)
if(NOT TARGET meshoptimizer::meshoptimizer)
    message(FATAL_ERROR "meshoptimizer not found: install libmeshoptimizer-dev (scripts/install-deps.sh), or pass "
                        "-Dmeshoptimizer_DIR=")
endif()
# GLOBAL, so that the tests (which encode their compressed files with these libraries) link them too.
add_library(vox_draco INTERFACE IMPORTED GLOBAL)
target_link_libraries(vox_draco INTERFACE ${VOX_DRACO})
add_library(vox_meshopt INTERFACE IMPORTED GLOBAL)
target_link_libraries(vox_meshopt INTERFACE meshoptimizer::meshoptimizer)
target_link_libraries(voxio PUBLIC voxcore PRIVATE tinyobjloader::tinyobjloader OpenVDB::openvdb spdlog::spdlog fmt::fmt
                      vox_stb vox_draco vox_meshopt)

# The tree-less .vdb writer (io/vdb_io.cpp) reproduces io::Archive's output byte for byte, which io_tests checks
# against the OpenVDB it is built with: it is on by default only for the major versions listed here, where that
# test passed (10.0.1, Debian 12). Elsewhere the portable writer, a FloatGrid written by io::Archive, is used; it is
# compiled in every build. To add a version: add it here and to the static_assert before writeVdbBricks, build
# against it and run io_tests (VdbIoTest.*: the byte comparisons must pass).
set(VOXELIZE_VDB_FAST_WRITER_VERIFIED 10)
string(REGEX MATCH "^[0-9]+" _openvdb_major "${OpenVDB_VERSION}")
set(_openvdb_found "OpenVDB ${OpenVDB_VERSION}")
if(NOT OpenVDB_VERSION)
    set(_openvdb_found "OpenVDB of unknown version")
endif()
if(_openvdb_major AND _openvdb_major IN_LIST VOXELIZE_VDB_FAST_WRITER_VERIFIED)
    set(_fast_default ON)
else()
    set(_fast_default OFF)
endif()
option(VOXELIZE_VDB_FAST_WRITER
       "Write .vdb without building an OpenVDB tree (verified against OpenVDB ${VOXELIZE_VDB_FAST_WRITER_VERIFIED}.x)"
       ${_fast_default})
if(VOXELIZE_VDB_FAST_WRITER AND NOT _fast_default)
    message(FATAL_ERROR
        "VOXELIZE_VDB_FAST_WRITER is ON, but the tree-less .vdb writer was verified only against OpenVDB "
        "${VOXELIZE_VDB_FAST_WRITER_VERIFIED}.x (it reproduces their io::Archive output), not the ${_openvdb_found} "
        "found. Configure with -DVOXELIZE_VDB_FAST_WRITER=OFF (the portable writer: same grid, slower, a "
        "FloatGrid's memory), or see io/CMakeLists.txt for how to verify this version.")
endif()
if(VOXELIZE_VDB_FAST_WRITER)
    message(STATUS "voxelize: .vdb writer: tree-less (${_openvdb_found})")
else()
    message(STATUS "voxelize: .vdb writer: portable, through a FloatGrid (${_openvdb_found})")
endif()
# 0 or 1, always defined: vdb_io.cpp refuses to compile without it.
target_compile_definitions(voxio PRIVATE VOXELIZE_VDB_FAST_WRITER=$<BOOL:${VOXELIZE_VDB_FAST_WRITER}>)
