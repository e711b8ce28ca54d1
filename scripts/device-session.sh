#!/usr/bin/env bash
# One call on a borrowed NVIDIA machine (Ubuntu 24.04 + driver, no Vulkan loader), from the repository root,
# with .gl/ (the loader's .deb files, README "Running on an NVIDIA GPU") and .bundle/ (scripts/bundle-device.sh,
# plus copies of the bench meshes under .bundle/models/) carried along:
#   bash scripts/device-session.sh
# Sections, each optional through SECTIONS (default all): tests fidelity bench hybrid large startup attributes solid batch.
# Prints Markdown; the tables also land in $OUT when set.
set -u
if ! ldconfig -p | grep -q libvulkan.so.1; then
    for f in .gl/*.deb; do dpkg -x "$f" /; done
    ldconfig
fi
rm -rf /tmp/vox && tar -xJf .bundle/voxelize-bundle.tar.xz -C /tmp
export LD_LIBRARY_PATH=/tmp/vox/lib VK_LAYER_PATH=/tmp/vox/layers PYTHONUNBUFFERED=1
icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
if [ -f $icd ] && ! /tmp/vox/voxelize --list-devices | grep -qi nvidia; then
    export VK_DRIVER_FILES=$icd
fi
out=${OUT:-/tmp/out}
mkdir -p "$out"
V=/tmp/vox/voxelize
sections=${SECTIONS:-tests fidelity bench hybrid large startup attributes solid batch}
has() { [[ " $sections " == *" $1 "* ]]; }
models=.bundle/models
bunny=$models/stanford-bunny.obj
echo "== device"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
$V --list-devices | head -3

if has tests; then
    echo "== gpu_tests (validation layer on)"
    /tmp/vox/gpu_tests --gtest_brief=1 2>&1 | grep -vE "\[info\]" | tail -12
fi

if has fidelity; then
    echo "== fidelity"
    meshes=(examples/torus_knot.obj)
    for m in "$models"/*; do [ -f "$m" ] && meshes+=("$m"); done
    scripts/fidelity.sh --bin $V --res "${FIDELITY_RES:-64 256}" "${meshes[@]}" | tee "$out/fidelity.md"
fi

if has bench; then
    echo "== bench (with peers; the whole-process table alternates voxelize, the bundle's baseline build and"
    echo "   cuda_voxelizer's CUDA path when the bundle has them)"
    extra=()
    [ -x /tmp/vox/voxelize-baseline ] && extra+=(--baseline /tmp/vox/voxelize-baseline)
    [ -x /tmp/vox/cuda_voxelizer ] && extra+=(--cuda-voxelizer /tmp/vox/cuda_voxelizer --cuda-gpu)
    { timeout 240 python3 scripts/bench.py --bin $V --peer /tmp/vox/vdb_udf "${extra[@]}" --res "256 512 1024 2048" \
        --reps 3 "$bunny"
      timeout 120 python3 scripts/bench.py --bin $V --peer /tmp/vox/vdb_udf --no-process --res 1024 --reps 3 \
        @sphere-1m @huge "$models/2CylinderEngine.glb"; } 2>&1 | tee "$out/bench.md"
fi

if has hybrid; then
    echo "== hybrid threshold sweep: GPU ms by --small-triangles (hw; the compute pass is the same for edge), min of 2"
    timeout 150 python3 - "$V" "$bunny" "$models/2CylinderEngine.glb" <<'PY' | tee "$out/hybrid.md"
import json, os, statistics, subprocess, sys, tempfile
sys.path.insert(0, "scripts")
import bench
v, meshes = sys.argv[1], sys.argv[2:]
tmp = tempfile.mkdtemp()
meshes.append(os.path.join(tmp, "sphere-1m.obj")); bench.gen_sphere(meshes[-1], 1_000_000)
meshes.append(os.path.join(tmp, "huge.obj")); bench.gen_huge(meshes[-1])
areas = ["0", "64", "256", "1024", "4096"]
print("| mesh | N | mode | " + " | ".join("area " + a for a in areas) + " |")
print("|---" * (3 + len(areas)) + "|")
for m in meshes:
    for n in os.environ.get("HYBRID_RES", "1024 2048").split():
        for mode in ["hw"]:
            cells = []
            for a in areas:
                g = []
                for _ in range(2):
                    p = subprocess.run([v, m, "-r", n, "--conservative", mode, "--small-triangles", a, "-q",
                                        "-o", os.path.join(tmp, "o.ply"), "--stats", "json"], capture_output=True, text=True)
                    g.append(json.loads(p.stdout)["ms"]["gpu"] if p.returncode == 0 else float("nan"))
                cells.append("%.2f" % min(g))
            print("| %s | %s | %s | %s |" % (os.path.basename(m), n, mode, " | ".join(cells)), flush=True)
PY
fi

if has large; then
    echo "== large grid, bunny x100 (its own units give voxel sizes OpenVDB refuses), auto mode, .vdb"
    awk '/^v /{printf "v %.6f %.6f %.6f\n", $2*100, $3*100, $4*100; next} {print}' "$bunny" >/tmp/bunny100.obj
    for n in ${LARGE_RES:-8192}; do
        python3 -c "import resource,subprocess,sys; r=subprocess.run(sys.argv[1:]).returncode; print('RSS_KIB', resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr); sys.exit(r)" \
            timeout 240 $V /tmp/bunny100.obj -r "$n" -q -o /tmp/big.vdb --stats json >/tmp/s.json 2>/tmp/err.txt ||
            { echo "| $n | failed: $(tail -c 300 /tmp/err.txt | tr '\n' ' ') |"; continue; }
        python3 -c "
import json; j=json.load(open('/tmp/s.json')); m=j['ms']
rss=[l.split()[-1] for l in open('/tmp/err.txt') if l.startswith('RSS_KIB')]
print('| %d | %s | %d voxels | %d bricks | startup %.0f | upload %.0f | gpu %.1f | voxelize %.0f | readback %.0f | write %.0f | total %.0f | tiles %d/%d | RSS %s KiB |' % ($n, j['mode'], j['occupied'], j['bricks'], m['startup'], m['upload'], m['gpu'], m['voxelize'], m['readback'], m['write'], m['total'], j['tiles_drawn'], j['tiles'], rss[0] if rss else '?'))"
    done | tee "$out/large.md"
fi

if has startup; then
    echo "== start-up and stages, bunny at 1024^3, five runs (the first may fill the pipeline cache)"
    for i in 1 2 3 4 5; do
        $V "$bunny" -r 1024 -q -o /tmp/s.vdb --stats json | python3 -c "import json,sys; j=json.load(sys.stdin); print(' '.join('%s %.1f' % kv for kv in j['ms'].items()))"
    done | tee "$out/startup.txt"
    python3 -c "import time,subprocess; t=time.time(); subprocess.run(['$V','--list-devices'],capture_output=True); print('list-devices process: %.0f ms' % (1e3*(time.time()-t)))"
fi

if has attributes; then
    echo "== attributes: --attributes color against the occupancy-only bake (textured sphere, 2048^2 texture)"
    timeout 240 python3 scripts/bench.py --bin $V --peer /tmp/vox/vdb_udf --attributes --attr-res "${ATTR_RES:-512 1024}" \
        --reps 3 2>&1 | tee "$out/attributes.md"
    echo "== attributes: where the pass's time goes (-vv: each window's buffers, device work, host copy), 1024^3"
    python3 -c "import sys; sys.path.insert(0, 'scripts'); import bench; bench.gen_textured('/tmp/ts.gltf', 102400, 2048)"
    $V /tmp/ts.gltf -r 1024 -o /tmp/ts.vdb --attributes color --attributes-on gpu -vv 2>&1 | grep -E "attribute (window|pass)" |
        head -6 | tee -a "$out/attributes.md"
    echo "== attributes: the GPU attribute pass against --reference (compare at tolerance 0: the bound's evidence)"
    for m in examples/torus_knot.obj "$models"/*; do
        [ -f "$m" ] || continue
        a=(--attributes color,normal,material -r 512 -q)
        $V "$m" "${a[@]}" --stats json -o /tmp/pass.vdb | grep -E '"attributes_on"|"attributes": [0-9]' | tr -d '\n '
        $V "$m" "${a[@]}" --reference -o /tmp/ref.vdb
        echo " $(basename "$m"): $($V compare /tmp/pass.vdb /tmp/ref.vdb --color-tolerance 0 --normal-tolerance 0.0001 |
            grep -E 'only_|attributes_.*(differ|max)' | tr '\n' ' ')"
    done 2>&1 | tee -a "$out/attributes.md"
fi

if has solid; then
    # Issue 10: --fill solid against the surface bake (bound 1.5x) and --sdf 3 against meshToLevelSet on this
    # machine's CPU cores (bound 50x on an NVIDIA GPU). The interior runs on the CPU (fill_on); the distances on the
    # GPU distance pass under --sdf-on gpu (sdf_on), on the CPU under --sdf-on cpu (the default).
    echo "== solid: --sdf-on gpu against --sdf-on cpu (the .raw bits, max |difference|; the .vdb band's info hash)"
    for n in 128 512; do
        for on in gpu cpu; do
            $V "$bunny" -r $n -q --sdf 3 --sdf-on $on -o /tmp/s$on.nhdr && $V "$bunny" -r $n -q --sdf 3 --sdf-on $on \
                -o /tmp/s$on.vdb
        done
        python3 -c "
import numpy as np; a=np.fromfile('/tmp/sgpu.raw','<f4'); b=np.fromfile('/tmp/scpu.raw','<f4'); d=a.view('<u4')!=b.view('<u4')
print('sdf $n: %d of %d values differ in bits, max |diff| %.3g' % (d.sum(), a.size, np.abs(a-b).max()))"
        echo "  band hashes: gpu $($V info /tmp/sgpu.vdb | grep hash:) cpu $($V info /tmp/scpu.vdb | grep hash:)"
    done 2>&1 | tee "$out/solid.md"
    for n in 512 1024; do
        $V "$bunny" -r $n --sdf 3 --sdf-on gpu -o /tmp/sg.vdb -vv --stats json 2>/tmp/vv.txt >/tmp/st.json
        grep -E "distance pass" /tmp/vv.txt
        python3 -c "import json; m=json.load(open('/tmp/st.json'))['ms']
print('sdf-on gpu $n:', ' '.join('%s %.1f' % kv for kv in m.items()))"
    done 2>&1 | tee -a "$out/solid.md"
    echo "== solid: --fill solid and --sdf 3 (bunny; vdb_sdf = OpenVDB meshToLevelSet, same grid and half width)"
    timeout 400 python3 scripts/bench.py --bin $V --peer /tmp/vox/vdb_udf --sdf-peer /tmp/vox/vdb_sdf --solid \
        --solid-res "${SOLID_RES:-512 1024}" --reps 3 "$bunny" 2>&1 | tee -a "$out/solid.md"
fi

if has batch; then
    echo "== batch: ${BATCH_N:-100} bunnies at 256^3 through one device ('voxelize batch'), against a loop of single runs"
    rm -rf /tmp/vb && mkdir -p /tmp/vb/batch /tmp/vb/loop
    for i in $(seq 1 "${BATCH_N:-100}"); do
        echo "{\"input\": \"$bunny\", \"output\": \"/tmp/vb/batch/b$i.vdb\", \"resolution\": 256}"
    done >/tmp/vb/m.jsonl
    t0=$(date +%s.%N)
    $V batch /tmp/vb/m.jsonl -q --report /tmp/vb/report.jsonl
    t1=$(date +%s.%N)
    for i in $(seq 1 "${BATCH_N:-100}"); do $V "$bunny" -r 256 -q -o /tmp/vb/loop/b$i.vdb; done
    t2=$(date +%s.%N)
    same=$(cd /tmp/vb && for f in batch/*.vdb; do cmp -s "$f" "loop/${f#batch/}" || echo differ; done | wc -l)
    python3 -c "
import json, sys
b, l = $t1 - $t0, $t2 - $t1
s = json.loads(open('/tmp/vb/report.jsonl').readlines()[-1])['summary']
print('| assets | batch s | loop s | batch assets/s | loop/batch | ok | max in flight | pipeline sets | outputs differing |')
print('|---|---|---|---|---|---|---|---|---|')
print('| %d | %.2f | %.2f | %.1f | %.1f | %d | %d | %d | $same |' % (s['assets'], b, l, s['assets'] / b, l / b, s['ok'],
      s['max_in_flight'], s['pipeline_builds']))" | tee "$out/batch.md"
fi
