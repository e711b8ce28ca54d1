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

list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)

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
find_package(OpenVDB REQUIRED)
find_program(GLSLANG_VALIDATOR glslangValidator REQUIRED)

add_subdirectory(core)
add_subdirectory(shaders)
add_subdirectory(gpu)
add_subdirectory(io)
add_subdirectory(cli)
add_subdirectory(scripts/peers)

if(VOXELIZE_BUILD_TESTS)
    enable_testing()
    find_package(GTest REQUIRED)
    add_subdirectory(tests)
endif()
