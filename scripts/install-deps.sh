#!/usr/bin/env bash
# Installs every build, run and test dependency of voxelize from Debian 12 packages.
# 'install-deps.sh --clients' adds the client programs of scripts/check_clients.sh.
# Idempotent: apt-get skips what is already installed. Run as root (or through sudo).
set -euo pipefail

packages=(
    # toolchain
    build-essential cmake ninja-build pkg-config
    # Vulkan: loader + headers, Mesa's lavapipe (CPU driver), shader compiler, validation layers for tests
    libvulkan-dev mesa-vulkan-drivers glslang-tools vulkan-validationlayers vulkan-tools
    # mesh loaders
    libtinygltf-dev nlohmann-json3-dev libtinyobjloader-dev
    # compressed glTF geometry: KHR_draco_mesh_compression, EXT_/KHR_meshopt_compression (io/gltf_compression.cpp)
    libdraco-dev libmeshoptimizer-dev
    # texture decoding for --attributes (stb_image; libstb holds the compiled implementation)
    libstb-dev
    # OpenVDB and what its headers need
    libopenvdb-dev libboost-dev libboost-iostreams-dev libtbb-dev libblosc-dev libimath-dev zlib1g-dev
    # command line, logging, tests
    libcli11-dev libspdlog-dev libfmt-dev libgtest-dev
    # the executable's allocator (huge-page backed arenas, cli/allocator.cpp)
    libjemalloc-dev
    # real OBJ/glTF/STL/PLY/OFF models used by tests
    assimp-testmodels
    # NanoVDB (.nvdb output, header-only)
    libnanovdb-dev
    # client programs the tests open outputs with (tests/clients/, io_formats_test): VTK's vtkNrrdReader (ParaView's),
    # teem's unu, NanoVDB's nanovdb_convert / nanovdb_print
    python3-vtk9 teem-apps libnanovdb-tools
    # the Dask driver of 'voxelize batch' (scripts/voxelize_dask.py) and its test
    python3-distributed python3-numpy
    # fuzzing (scripts/fuzz.sh): clang 14; its libFuzzer and sanitizer runtimes are only a Recommends of clang-14,
    # which --no-install-recommends skips; llvm-symbolizer (llvm-14) for readable sanitizer stack traces
    clang libclang-rt-14-dev llvm-14
)
# --clients: the programs scripts/check_clients.sh opens outputs in (hundreds of MB, so not for CI): Blender 3.4,
# Open3D 0.16, MeshLab 2020.09 (meshlabserver) and the X server it needs for an OpenGL context
if [ "${1:-}" = "--clients" ]; then
    packages+=(blender python3-open3d meshlab xvfb xauth)
fi

missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
    echo "install-deps: all ${#packages[@]} packages already installed"
    exit 0
fi

SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO=sudo
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install-deps: installed ${missing[*]}"
