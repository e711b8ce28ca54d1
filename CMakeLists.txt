cmake_minimum_required(VERSION 3.25)
project(voxelize VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(VOXELIZE_BUILD_TESTS "Build the GoogleTest suites" ON)

# The exact voxel tests are evaluated identically on the CPU and in the shaders: no fused
# multiply-add contraction on the CPU side (the shaders mark the same expressions 'precise').
add_compile_options(-Wall -Wextra -Wno-missing-field-initializers -ffp-contract=off)

# x86-64: std::popcount as the POPCNT instruction (every x86-64 CPU since 2008) instead of the libgcc call the
# baseline ISA makes of it; brick counts run over every brick of a bake and of a .vdb write.
option(VOXELIZE_POPCNT "x86-64: use the POPCNT instruction" ON)
if(VOXELIZE_POPCNT AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
    include(CheckCXXCompilerFlag)
    check_cxx_compiler_flag(-mpopcnt VOXELIZE_HAS_MPOPCNT)
    if(VOXELIZE_HAS_MPOPCNT)
        add_compile_options(-mpopcnt)
    endif()
endif()

# OpenVDB on any architecture, or an OpenVDB of the user's own, in this order:
# - a FindOpenVDB.cmake already on the user's CMAKE_MODULE_PATH;
# - a config package (OpenVDBConfig.cmake: vcpkg, some source builds) through OpenVDB_DIR or CMAKE_PREFIX_PATH;
# - the FindOpenVDB.cmake OpenVDB installs beside its helper modules (FindTBB, FindBlosc, ...) under
#   <libdir>/cmake/OpenVDB: in OpenVDB_DIR itself, or under OpenVDB_ROOT or a prefix, in the multiarch libdir
#   (Debian: lib/<triplet>), lib64 or lib.
# That folder joins CMAKE_MODULE_PATH before TBB is looked for, as the fixed x86_64 path did, so TBB still comes
# through OpenVDB's FindTBB, the way OpenVDB itself finds it.
find_file(VOXELIZE_USER_FIND_OPENVDB FindOpenVDB.cmake PATHS ${CMAKE_MODULE_PATH} NO_DEFAULT_PATH NO_CACHE)
if(NOT VOXELIZE_USER_FIND_OPENVDB)
    # Read first: a config search that fails resets OpenVDB_DIR to OpenVDB_DIR-NOTFOUND.
    set(_openvdb_hints "")
    foreach(_hint IN ITEMS "${OpenVDB_DIR}" "${OpenVDB_ROOT}" "$ENV{OpenVDB_ROOT}")
        if(_hint)
            list(APPEND _openvdb_hints "${_hint}")
        endif()
    endforeach()
    find_package(OpenVDB CONFIG QUIET)
    if(NOT OpenVDB_FOUND)
        set(_openvdb_suffixes lib64/cmake/OpenVDB lib/cmake/OpenVDB)
        if(CMAKE_LIBRARY_ARCHITECTURE)
            list(PREPEND _openvdb_suffixes lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB)
        endif()
        # find_path would look under <prefix>/include for the prefixes it knows: name them with the lib suffixes.
        find_path(OpenVDB_MODULE_DIR FindOpenVDB.cmake
                  HINTS ${_openvdb_hints}
                  PATHS ${CMAKE_PREFIX_PATH} ${CMAKE_INSTALL_PREFIX} ${CMAKE_SYSTEM_PREFIX_PATH}
                  PATH_SUFFIXES ${_openvdb_suffixes}
                  DOC "Folder holding OpenVDB's FindOpenVDB.cmake")
        if(NOT OpenVDB_MODULE_DIR)
            list(JOIN _openvdb_suffixes ", " _openvdb_where)
            message(FATAL_ERROR
                "OpenVDB not found: no OpenVDBConfig.cmake, and no FindOpenVDB.cmake in ${_openvdb_where} under "
                "OpenVDB_ROOT, CMAKE_PREFIX_PATH or the system prefixes. Install libopenvdb-dev (Debian, Ubuntu) or "
                "your distribution's OpenVDB development package, or pass -DOpenVDB_DIR=<the folder holding "
                "FindOpenVDB.cmake or OpenVDBConfig.cmake> for an OpenVDB of your own (Houdini, Blender, a source "
                "build).")
        endif()
        list(APPEND CMAKE_MODULE_PATH "${OpenVDB_MODULE_DIR}")
    endif()
endif()

# libFuzzer targets for every reader (tests/fuzz/, run by scripts/fuzz.sh), in a build dir of their own:
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DVOXELIZE_FUZZ=ON
# Builds core, io and the targets only, all three instrumented with ASan + UBSan (any UB report aborts) and
# libFuzzer's coverage; no Vulkan, shaders, CLI or GoogleTest. Debian's OpenVDB, TBB and tinyobjloader stay as
# they are (gcc, libstdc++), uninstrumented; tests/fuzz/ compiles tinyobjloader's header instead (see there).
option(VOXELIZE_FUZZ "Build only core + io + the libFuzzer targets (clang, ASan + UBSan)" OFF)
if(VOXELIZE_FUZZ)
    if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
        message(FATAL_ERROR "VOXELIZE_FUZZ needs clang (libFuzzer): configure a separate build dir with "
                            "CC=clang CXX=clang++")
    endif()
    # -O1 -g as libFuzzer recommends (after Release's -O3, so it wins); frame pointers for fast stack traces.
    add_compile_options(-O1 -g -fno-omit-frame-pointer -fsanitize=fuzzer-no-link,address,undefined
                        -fno-sanitize-recover=all)
    add_link_options(-fsanitize=address,undefined)
    find_package(TBB REQUIRED)
    find_package(spdlog REQUIRED)
    find_package(fmt REQUIRED)
    find_package(tinyobjloader REQUIRED)
    find_package(OpenVDB REQUIRED)
    add_subdirectory(core)
    add_subdirectory(io)
    add_subdirectory(tests/fuzz)
    return()
endif()

find_package(Vulkan REQUIRED)
find_package(TBB REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tinyobjloader REQUIRED)
if(NOT OpenVDB_FOUND)
    find_package(OpenVDB MODULE REQUIRED)
endif()
if(NOT TARGET OpenVDB::openvdb)
    message(FATAL_ERROR "OpenVDB ${OpenVDB_VERSION} was found, but its CMake package defines no OpenVDB::openvdb "
                        "target. Point OpenVDB_DIR at the folder holding OpenVDB's own FindOpenVDB.cmake.")
endif()
find_program(GLSLANG_VALIDATOR glslangValidator REQUIRED)

add_subdirectory(core)
add_subdirectory(shaders)
add_subdirectory(gpu)
add_subdirectory(io)
add_subdirectory(bake)
add_subdirectory(cli)
add_subdirectory(scripts/peers)

if(VOXELIZE_BUILD_TESTS)
    enable_testing()
    find_package(GTest REQUIRED)
    add_subdirectory(tests)
endif()
