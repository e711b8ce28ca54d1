#!/usr/bin/env bash
# Packs .bundle/voxelize-bundle.tar.xz for a machine with an NVIDIA GPU (Ubuntu 24.04 + driver, no Vulkan
# loader): the voxelize binary (and gpu_tests when built; BASELINE=PATH adds another voxelize build as
# voxelize-baseline for before/after timings; cuda_voxelizer from ../shared/peers when present) plus the shared libraries they link that such a
# machine lacks (OpenVDB, TBB, Blosc, Imath, spdlog, fmt, boost, ...), and the Khronos validation layer.
# glibc, libstdc++/libgcc and the Vulkan loader stay the target's own (the NVIDIA driver needs its newer
# libstdc++); the loader comes from .gl/ (README, "Running on an NVIDIA GPU"). Compressed, because
# libopenvdb alone is 56 MB and a device call carries at most 64 MiB. On the device:
#   tar -xJf .bundle/voxelize-bundle.tar.xz -C /tmp && LD_LIBRARY_PATH=/tmp/vox/lib /tmp/vox/voxelize ...
set -euo pipefail
build=${1:-build}
stage=$(mktemp -d)/vox
mkdir -p "$stage/lib" "$stage/layers"
bins=("$build/cli/voxelize")
for extra in tests/gpu_tests scripts/peers/vdb_udf scripts/peers/vdb_sdf; do [ -x "$build/$extra" ] && bins+=("$build/$extra"); done
[ -n "${BASELINE:-}" ] && bins+=("$BASELINE")
peer=$(dirname "$0")/../../shared/peers/cuda_voxelizer
[ -x "$peer/cuda_voxelizer" ] && cp "$peer/cuda_voxelizer" "$peer/libcudart.so.13" "$stage/"
for b in "${bins[@]}"; do
    name=$(basename "$b")
    [ "$b" = "${BASELINE:-}" ] && name=voxelize-baseline
    cp "$b" "$stage/$name"
    strip "$stage/$name"
    ldd "$b" | awk '/=> \//{print $3}' | while read -r lib; do
        case "$(basename "$lib")" in
        libc.so* | libm.so* | libdl.so* | libpthread.so* | librt.so* | ld-linux* | libstdc++* | libgcc_s* | libvulkan*) ;;
        *) cp -L "$lib" "$stage/lib/" && strip --strip-unneeded "$stage/lib/$(basename "$lib")" ;;
        esac
    done
done
layer=/usr/lib/x86_64-linux-gnu/libVkLayer_khronos_validation.so
if [ -f "$layer" ]; then
    cp "$layer" "$stage/layers/"
    sed 's|"library_path": *"[^"]*"|"library_path": "./libVkLayer_khronos_validation.so"|' \
        /usr/share/vulkan/explicit_layer.d/VkLayer_khronos_validation.json >"$stage/layers/VkLayer_khronos_validation.json"
fi
mkdir -p .bundle
tar -cJf .bundle/voxelize-bundle.tar.xz -C "$(dirname "$stage")" vox
rm -rf "$(dirname "$stage")"
echo "bundle: .bundle/voxelize-bundle.tar.xz $(du -h .bundle/voxelize-bundle.tar.xz | cut -f1)"
