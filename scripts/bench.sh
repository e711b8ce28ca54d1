#!/usr/bin/env bash
# Speed and memory benchmark: mesh x resolution x mode -> ms per stage, occupied voxels, voxels/s,
# triangles/s, peak RSS, side by side with the peers timed in the same run (--reference, and OpenVDB's
# meshToUnsignedDistanceField with a 1-voxel band on the same grid). Prints a Markdown table.
#   scripts/bench.sh [--build DIR] [--res "256 512 1024"] [--modes "auto"] [--reps 3] [--no-peers]
#                    [--process | --no-process] [--baseline OTHER_VOXELIZE] [--cuda-voxelizer PATH] [MESH...]
#   scripts/bench.sh --attributes [--attr-res "512 1024"] [--reps 3]   (the cost of --attributes color, issue 9)
#   scripts/bench.sh --solid [--solid-res "256 512 1024"] [--sdf-width 3] [--no-sdf] [--reps 3] [MESH]
#     (--fill solid against the surface bake, --sdf against OpenVDB meshToLevelSet in the same run, issue 10)
#   scripts/bench.sh --load [--reps 5] [MESH...]   (OBJ load time: our parser against tinyobjloader, issue 12)
#   scripts/bench.sh --batch [--assets 200] [--long 10000] [--jobs N] [MESH...]   (batch against a loop, issue 11:
#                    scripts/bench_batch.py)
# First a whole-process table: voxelize, the --baseline build and cuda_voxelizer's CPU path (from
# ../shared/peers, when present) run alternately as processes, medians and ratios, with our
# "triangles to voxels" stages beside the peer's voxelization loop. Then the stage table.
# A MESH of "@sphere-1m" or "@huge" stands for the generated mesh of that kind.
# Default meshes: the Stanford bunny from ../shared/testdata when present, a generated 1M-triangle mesh,
# a generated mesh of a few huge triangles spanning the grid, and a glTF scene from assimp-testmodels.
set -euo pipefail
build=build
args=()
batch=0
load=0
while [ $# -gt 0 ]; do
    case "$1" in
    --build) build=$2; shift 2 ;;
    --batch) batch=1; shift ;;
    --load) load=1; shift ;;
    *) args+=("$1"); shift ;;
    esac
done
if [ $batch = 1 ]; then
    cmake --build "$build" --target voxelize >/dev/null
    exec python3 "$(dirname "$0")/bench_batch.py" --bin "$build/cli/voxelize" "${args[@]+"${args[@]}"}"
fi
if [ $load = 1 ]; then
    cmake --build "$build" --target obj_load >/dev/null
    exec python3 "$(dirname "$0")/bench.py" --bin "$build/cli/voxelize" --peer "" --load \
        --load-peer "$build/scripts/peers/obj_load" "${args[@]+"${args[@]}"}"
fi
cmake --build "$build" --target voxelize vdb_udf vdb_sdf >/dev/null
exec python3 "$(dirname "$0")/bench.py" --bin "$build/cli/voxelize" --peer "$build/scripts/peers/vdb_udf" \
    --sdf-peer "$build/scripts/peers/vdb_sdf" "${args[@]+"${args[@]}"}"
