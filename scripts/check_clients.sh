#!/usr/bin/env bash
# Opens voxelize's outputs in the client programs users open them in and checks, with numbers, what each reads
# (issues 9, 10, 12; README "Which programs open each output"). Not a ctest: Blender is hundreds of MB.
#
#   scripts/check_clients.sh [VOXELIZE]        (default build/cli/voxelize; CLIENTS_KEEP=1 keeps the folder)
#   CLIENTS_DOCS_PNG=docs/attributes_blender.png scripts/check_clients.sh     (also renders the README's picture)
#
# Needs Debian 12's blender (3.4), python3-open3d (0.16), meshlab (2020.09, meshlabserver) and xvfb (meshlabserver
# needs an OpenGL context even to convert: GLEW fails without a display, also with QT_QPA_PLATFORM=offscreen).
# A missing program is a FAIL row, not a skip. Bakes small cases into a temporary folder, prints a table
# (client, file, what was checked, result; PASS, FAIL, or info for a figure shown for comparison) and exits 1 when
# any check fails. Renders are 160x120, 8 samples.
set -euo pipefail

VOXELIZE=$(realpath "${1:-build/cli/voxelize}")
ROOT=$(cd "$(dirname "$0")/.." && pwd)
MODELS=/usr/share/assimp/models
WORK=$(mktemp -d -t voxelize-clients.XXXXXX)
[ -n "${CLIENTS_KEEP:-}" ] && echo "check_clients: keeping $WORK" >&2 || trap 'rm -rf "$WORK"' EXIT
ROWS="$WORK/rows.tsv"
: > "$ROWS"

fail_row() { printf 'ROW\t%s\t%s\t%s\t%s\tFAIL\n' "$1" "$2" "$3" "$4" >> "$ROWS"; }

bake() {  # bake NAME.EXT INPUT ARGS...: the bake and its info digest (NAME.EXT.json)
    local out="$WORK/$1" in="$2"
    shift 2
    "$VOXELIZE" "$in" "$@" -o "$out" -q
    "$VOXELIZE" info "$out" --json > "$out.json"
}

cp "$ROOT/examples/torus_knot.obj" "$MODELS/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb" \
    "$MODELS/glTF2/BoxTextured-glTF-Binary/BoxTextured.glb" "$WORK/"
bake torus_knot.vdb "$WORK/torus_knot.obj" -r 32
bake engine.vdb "$WORK/2CylinderEngine.glb" -r 64
bake box_color.vdb "$WORK/BoxTextured.glb" -r 64 --attributes color
bake torus_solid.vdb "$WORK/torus_knot.obj" -r 48 --fill solid
bake torus_sdf.vdb "$WORK/torus_knot.obj" -r 48 --sdf 3
bake box_attrs.ply "$WORK/BoxTextured.glb" -r 64 --attributes color,normal,material

if command -v blender > /dev/null; then
    version=$(blender --version 2> /dev/null | head -1)
    echo "check_clients: $version" >&2
    CLIENTS_DOCS_PNG=${CLIENTS_DOCS_PNG:+$(realpath "$CLIENTS_DOCS_PNG")} \
        blender -b --factory-startup --python-exit-code 1 --python "$ROOT/scripts/clients/blender_check.py" -- "$WORK" \
        > "$WORK/blender.log" 2>&1 || fail_row blender - "blender_check.py ran" "exit $? (log: $WORK/blender.log)"
    grep '^ROW' "$WORK/blender.log" >> "$ROWS" || true
else
    fail_row blender - "blender installed" "not found"
fi

if command -v meshlabserver > /dev/null && command -v xvfb-run > /dev/null; then
    xvfb-run -a meshlabserver -i "$WORK/box_attrs.ply" -o "$WORK/box_attrs.meshlab.ply" -m vc vn \
        > "$WORK/meshlab.log" 2>&1 || true
    meshlab_out="$WORK/box_attrs.meshlab.ply"
else
    fail_row meshlab - "meshlabserver and xvfb-run installed" "not found"
    meshlab_out=-
fi
/usr/bin/python3 "$ROOT/scripts/clients/pointcloud_check.py" "$WORK/box_attrs.ply" "$WORK/box_attrs.ply.json" \
    "$meshlab_out" >> "$ROWS" 2> "$WORK/pointcloud.log" || fail_row open3d box_attrs.ply "pointcloud_check.py ran" \
    "$(tail -1 "$WORK/pointcloud.log")"

# The table: markdown, so it pastes into the README or a report as is.
echo "| client | file | checked | result | |"
echo "|---|---|---|---|---|"
cut -f2- "$ROWS" | awk -F'\t' '{ printf "| %s | %s | %s | %s | %s |\n", $1, $2, $3, $4, $5 }'
failed=$(grep -c 'FAIL$' "$ROWS" || true)
total=$(grep -c -v 'info$' "$ROWS" || true)
echo "check_clients: $((total - failed)) of $total checks passed (rows marked info are figures for comparison)"
[ "$failed" -eq 0 ]
