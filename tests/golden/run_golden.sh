#!/usr/bin/env bash
# Golden command-line tests. Each line of cases.txt is one case:
#   name | expected exit code | expected stderr substring ('-' for none) | arguments
# Arguments may use @MODELS@ (assimp-testmodels), @GEN@ (meshes this script writes) and @OUT@ (output folder);
# they are split like a shell command line (quotes work). For exit 0, the output named by -o is digested with
# 'voxelize info' (grid, count, bbox, hash: no metadata, which holds versions and device names) and compared
# with expected/NAME.txt. For a failing case, no output file (nor temporary) may be left; a case named keep-*
# starts with an existing output file, which must survive byte for byte (and a path that existed before a failing
# case, such as an input or /dev/null, is not checked). A case named twice-* runs twice and
# the two outputs must be identical bytes.
#
# usage: run_golden.sh VOXELIZE GOLDEN_DIR WORK_DIR [--update]
set -u
bin=$1
dir=$2
work=$3
update=${4:-}
models=/usr/share/assimp/models
rm -rf "$work"
mkdir -p "$work/gen" "$work/out" "$dir/expected"
gen=$work/gen

# ---- generated meshes
cat >"$gen/cube.obj" <<'OBJ'
# grid-aligned box [0,4]^3, quads
v 0 0 0
v 4 0 0
v 4 4 0
v 0 4 0
v 0 0 4
v 4 0 4
v 4 4 4
v 0 4 4
f 1 4 3 2
f 5 6 7 8
f 1 2 6 5
f 2 3 7 6
f 3 4 8 7
f 4 1 5 8
OBJ
cat >"$gen/quad.obj" <<'OBJ'
# axis-aligned quad between voxel centres, off the grid planes
v 0.25 0.25 2.5
v 5.75 0.25 2.5
v 5.75 3.75 2.5
v 0.25 3.75 2.5
f -4 -3 -2 -1
OBJ
cat >"$gen/tetra groups.obj" <<'OBJ'
o first
v 0 0 0
v 3 0 0
v 0 3 0
v 0 0 3
g a
f 1 3 2
f 1 2 4
g b
f -4 -1 -2
f 2 3 4
OBJ
cat >"$gen/nan.obj" <<'OBJ'
v 0 0 0
v 1 0 0
v 0 1 0
v nan 0 0
f 1 2 3
f 1 2 4
f 1 1 2
OBJ
cat >"$gen/allnan.obj" <<'OBJ'
v nan 0 0
v 1 0 0
v 0 1 0
f 1 2 3
OBJ
: >"$gen/empty.obj"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n' >"$gen/oob.obj"
printf '{ "asset": {"version": "2.0"}, "meshes": [ ' >"$gen/badjson.gltf"
head -c 700 "$models/glTF2/BoxTextured-glTF-Binary/BoxTextured.glb" >"$gen/truncated.glb"

pass=0
fail=0
failures=()
while IFS= read -r line || [ -n "$line" ]; do
    [[ -z "${line// /}" || "$line" =~ ^[[:space:]]*# ]] && continue
    IFS='|' read -r name code errline args <<<"$line"
    name=$(echo "$name" | xargs)
    code=$(echo "$code" | xargs)
    errline=$(echo "$errline" | sed -e 's/^ *//' -e 's/ *$//')
    args=${args//@MODELS@/$models}
    args=${args//@GEN@/$gen}
    args=${args//@OUT@/$work/out}
    eval "set -- $args"
    out=""
    prev=""
    for a in "$@"; do
        [ "$prev" = "-o" ] && out=$a
        prev=$a
    done
    [[ "$name" == keep-* && -n "$out" ]] && printf 'precious\n' >"$out"
    existed=no
    [ -n "$out" ] && [ -e "$out" ] && existed=yes
    "$bin" "$@" >"$work/stdout" 2>"$work/stderr"
    rc=$?
    problem=""
    [ "$rc" = "$code" ] || problem="exit $rc, expected $code"
    if [ -z "$problem" ] && [ "$errline" != "-" ] && ! grep -qF -- "$errline" "$work/stderr"; then
        problem="stderr lacks '$errline'"
    fi
    if [ -z "$problem" ] && [ "$code" = 0 ] && [ -n "$out" ]; then
        if [[ "$name" == twice-* ]]; then
            cp "$out" "$work/first"
            "$bin" "$@" >/dev/null 2>&1
            cmp -s "$out" "$work/first" || problem="second run wrote different bytes"
        fi
        # Attribute lines only where there are attributes, so occupancy-only digests stay as they were.
        digest=$("$bin" info "$out" 2>&1 |
            grep -E '^(format|dims|origin|voxel_size|occupied|bbox|hash|attributes|color_hash|normal_zero|normal_hash|material_counts|material_hash):' |
            grep -vx 'attributes: none')
        if [ "$update" = "--update" ]; then
            printf '%s\n' "$digest" >"$dir/expected/$name.txt"
        elif [ ! -f "$dir/expected/$name.txt" ]; then
            problem="no expected/$name.txt (run with --update)"
        elif [ "$digest" != "$(cat "$dir/expected/$name.txt")" ]; then
            problem="digest differs: $(diff <(printf '%s\n' "$digest") "$dir/expected/$name.txt" | tr '\n' ' ')"
        fi
    elif [ -z "$problem" ] && [ "$code" != 0 ] && [ -n "$out" ]; then
        if [[ "$name" == keep-* ]]; then
            [ "$(cat "$out" 2>/dev/null)" = "precious" ] || problem="existing output was clobbered"
        elif [ "$existed" = no ] && [ -e "$out" ]; then
            problem="failed run left $out"
        fi
    fi
    if [ -z "$problem" ] && ls -A "$work/out" | grep -q '\.tmp'; then
        problem="temporary files left: $(ls -A "$work/out" | grep '\.tmp' | tr '\n' ' ')"
    fi
    if [ -z "$problem" ]; then
        pass=$((pass + 1))
    else
        fail=$((fail + 1))
        failures+=("$name: $problem ($(head -c 300 "$work/stderr" | tr '\n' ' '))")
    fi
done <"$dir/cases.txt"

for f in "${failures[@]+"${failures[@]}"}"; do
    echo "FAIL $f"
done
echo "golden: $pass passed, $fail failed"
[ "$fail" = 0 ]
