#!/usr/bin/env bash
# Run on a borrowed NVIDIA machine (Ubuntu 24.04 + driver, no Vulkan loader) from the repository root,
# with .gl/ (the loader's .deb files) and .bundle/ (scripts/bundle-device.sh) carried along:
#   bash scripts/device-session.sh [bench meshes...]
# Prints the device, runs the GPU tests (validation layer on), the fidelity report and a timing sweep.
set -u
for f in .gl/*.deb; do dpkg -x "$f" /; done
ldconfig
rm -rf /tmp/vox && tar -xJf .bundle/voxelize-bundle.tar.xz -C /tmp
export LD_LIBRARY_PATH=/tmp/vox/lib VK_LAYER_PATH=/tmp/vox/layers
if ! /tmp/vox/voxelize --list-devices | grep -qi nvidia; then
    export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
fi
out=${OUT:-/tmp/out}
mkdir -p "$out"
V=/tmp/vox/voxelize
echo "== devices"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
$V --list-devices
echo "== gpu_tests"
/tmp/vox/gpu_tests --gtest_brief=1 2>&1 | grep -vE "^\[[0-9-]+ [0-9:.]+\] \[info\]" | tail -25
echo "== fidelity"
meshes=(examples/torus_knot.obj)
for m in .bundle/models/*; do [ -f "$m" ] && meshes+=("$m"); done
scripts/fidelity.sh --bin $V --res "${FIDELITY_RES:-64 256 1024}" "${meshes[@]}" | tee "$out/fidelity.md"
echo "== timing sweep"
bunny=.bundle/models/stanford-bunny.obj
echo "| N | mode | occupied | startup ms | upload ms | gpu ms | voxelize ms | readback ms | write ms | total ms | tiles |"
echo "|---|---|---|---|---|---|---|---|---|---|---|"
for n in ${SWEEP_RES:-256 512 1024 2048 4096}; do
    for mode in edge hw; do
        for rep in 1 2; do
            timeout 240 $V "$bunny" -r "$n" --conservative $mode -q -o /tmp/b.vdb --stats json >/tmp/s.json || { echo "| $n | $mode | failed rc=$? |"; continue; }
            [ $rep = 1 ] && continue # first run warms the driver's shader cache
            python3 -c "
import json; j=json.load(open('/tmp/s.json')); m=j['ms']
print('| %d | %s | %d | %.1f | %.1f | %.2f | %.1f | %.1f | %.1f | %.1f | %d/%d |' % ($n, '$mode', j['occupied'], m['startup'], m['upload'], m['gpu'], m['voxelize'], m['readback'], m['write'], m['total'], j['tiles_drawn'], j['tiles']))"
        done
    done
done | tee "$out/sweep.md"
echo "== large grids (hw, .vdb)"
for n in ${LARGE_RES:-8192 16384}; do
    if [ "$SECONDS" -gt "${LARGE_DEADLINE:-330}" ]; then
        echo "| $n | skipped: session at ${SECONDS}s |"
        continue
    fi
    python3 -c "import resource,subprocess,sys; r=subprocess.run(sys.argv[1:]).returncode; open('/tmp/time.txt','w').write('Maximum resident %d\n' % resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); sys.exit(r)" \
        timeout 240 $V "$bunny" -r "$n" -q -o /tmp/big.vdb --stats json >/tmp/s.json 2>>/tmp/time.txt || {
        echo "| $n | failed rc=$? $(tail -c 300 /tmp/time.txt | tr '\n' ' ') |"
        continue
    }
    python3 -c "
import json; j=json.load(open('/tmp/s.json')); m=j['ms']
rss=[l for l in open('/tmp/time.txt') if 'Maximum resident' in l]
print('| %d | %s | %d | %d | startup %.0f | gpu %.1f | voxelize %.0f | readback %.0f | write %.0f | total %.0f | tiles %d/%d | RSS %s KiB |' % ($n, j['mode'], j['occupied'], j['bricks'], m['startup'], m['gpu'], m['voxelize'], m['readback'], m['write'], m['total'], j['tiles_drawn'], j['tiles'], rss[0].split()[-1] if rss else '?'))"
done | tee "$out/large.md"
