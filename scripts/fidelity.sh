#!/usr/bin/env bash
# Fidelity report: for each mesh, resolution and mode, the voxels missed and the extra voxels against the
# exact CPU reference (--reference, same grid). Prints a Markdown table.
#   scripts/fidelity.sh [--bin PATH] [--res "64 128 256"] [MESH...]
# Defaults: build/cli/voxelize; the bundled example, two assimp-testmodels meshes and, when present, the
# Stanford bunny from ../shared/testdata. Modes the device lacks (hw on lavapipe) are reported as such.
set -euo pipefail
bin=build/cli/voxelize
res="64 128 256"
meshes=()
while [ $# -gt 0 ]; do
    case "$1" in
    --bin) bin=$2; shift 2 ;;
    --res) res=$2; shift 2 ;;
    *) meshes+=("$1"); shift ;;
    esac
done
if [ ${#meshes[@]} -eq 0 ]; then
    meshes=(examples/torus_knot.obj)
    for m in /usr/share/assimp/models/OBJ/spider.obj \
        /usr/share/assimp/models/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb \
        ../shared/testdata/stanford-bunny.obj; do
        [ -f "$m" ] && meshes+=("$m")
    done
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
device=$("$bin" --list-devices | head -1)
echo "device: $device"
echo
echo "| mesh | N | mode | reference voxels | missed | extra | exact |"
echo "|---|---|---|---|---|---|---|"
for mesh in "${meshes[@]}"; do
    name=$(basename "$mesh")
    for n in $res; do
        for surface in conservative thin; do
            "$bin" "$mesh" -r "$n" --surface $surface --reference -q -o "$work/ref.vdb"
            modes="none msaa edge hw"
            [ $surface = thin ] && modes="edge hw"
            for mode in $modes; do
                label=$mode
                [ $surface = thin ] && label="$mode thin"
                if ! "$bin" "$mesh" -r "$n" --surface $surface --conservative "$mode" -q -o "$work/m.vdb" 2>"$work/err"; then
                    echo "| $name | $n | $label | | | | not on this device |"
                    continue
                fi
                "$bin" compare "$work/ref.vdb" "$work/m.vdb" --json >"$work/c.json" || true
                python3 - "$work/c.json" "$name" "$n" "$label" "$("$bin" info "$work/m.vdb" | grep 'samples' | awk '{print $NF}')" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
name, n, label, samples = sys.argv[2:6]
if label.startswith("msaa"):
    label += f" ({samples}x)"
exact = "yes" if c["only_a"] == 0 and c["only_b"] == 0 else "no"
print(f"| {name} | {n} | {label} | {c['count_a']} | {c['only_a']} | {c['only_b']} | {exact} |")
PY
            done
        done
    done
done
