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
add_subdirectory(bake)
add_subdirectory(cli)
add_subdirectory(scripts/peers)

if(VOXELIZE_BUILD_TESTS)
    enable_testing()
    find_package(GTest REQUIRED)
    add_subdirectory(tests)
endif()
