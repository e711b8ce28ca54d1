#!/usr/bin/env bash
# Second, shorter device pass: GPU tests one suite at a time with loader diagnostics (instance creation
# failed late in one long gpu_tests process on NVIDIA 580), then large grids on a bunny scaled x100 (the
# bunny's own units give voxel sizes OpenVDB refuses past 8192^3).
set -u
for f in .gl/*.deb; do dpkg -x "$f" /; done
ldconfig
rm -rf /tmp/vox && tar -xJf .bundle/voxelize-bundle.tar.xz -C /tmp
export LD_LIBRARY_PATH=/tmp/vox/lib VK_LAYER_PATH=/tmp/vox/layers
V=/tmp/vox/voxelize
echo "== failing tests alone"
VK_LOADER_DEBUG=error /tmp/vox/gpu_tests --gtest_brief=1 --gtest_filter='*TiledEqualsSinglePass*:*FullTile*:*TrianglesOnGridPlanes*' 2>&1 | grep -vE "\[info\]" | tail -8
echo "== whole suite, fd count after"
/tmp/vox/gpu_tests --gtest_brief=1 2>&1 | grep -E "PASSED|FAILED|Failure" | head -8
awk '/^v /{printf "v %.6f %.6f %.6f\n", $2*100, $3*100, $4*100; next} {print}' .bundle/models/stanford-bunny.obj >/tmp/bunny100.obj
echo "== large grids, bunny x100, hw, .vdb"
for n in 8192 16384; do
    [ "$SECONDS" -gt 200 ] && { echo "| $n | skipped at ${SECONDS}s |"; continue; }
    python3 -c "import resource,subprocess,sys; r=subprocess.run(sys.argv[1:]).returncode; print('RSS_KIB', resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr); sys.exit(r)" \
        timeout 200 $V /tmp/bunny100.obj -r "$n" -q -o /tmp/big.vdb --stats json >/tmp/s.json 2>/tmp/err.txt || { echo "| $n | failed: $(tail -c 300 /tmp/err.txt | tr '\n' ' ') |"; continue; }
    python3 -c "
import json; j=json.load(open('/tmp/s.json')); m=j['ms']
rss=[l.split()[-1] for l in open('/tmp/err.txt') if l.startswith('RSS_KIB')]
print('| %d | %s | %d | %d | startup %.0f | upload %.0f | gpu %.1f | voxelize %.0f | readback %.0f | write %.0f | total %.0f | tiles %d/%d | RSS %s KiB |' % ($n, j['mode'], j['occupied'], j['bricks'], m['startup'], m['upload'], m['gpu'], m['voxelize'], m['readback'], m['write'], m['total'], j['tiles_drawn'], j['tiles'], rss[0] if rss else '?'))"
done
