#!/usr/bin/env bash
# Fuzzes every reader with libFuzzer under ASan + UBSan (tests/fuzz/, README "Fuzzing").
#
#   scripts/fuzz.sh [--time SECONDS] [--target NAME]... [--keep-going] [--replay-only] [--tolerate-open]
#
# Builds the fuzz build dir if needed (clang, -DVOXELIZE_FUZZ=ON), writes the seed corpora, replays
# tests/fuzz/regressions/NAME/* through each target (no fuzzing), then fuzzes each target for SECONDS (default 600),
# one process at a time under nice, and prints executions, exec/s, coverage (libFuzzer's cov/ft) and findings.
# Exits 1 if anything was found. Under $VOXELIZE_FUZZ_OUT (default BUILD/fuzz-out):
#   corpus/NAME/    inputs libFuzzer kept (grows across runs; seeds are read from seeds/NAME/)
#   findings/NAME/  this run's crash-*, oom-*, timeout-*, leak-* reproducers; BUILD/tests/fuzz/fuzz_NAME FILE
#                   replays one
#   logs/NAME.log   the run's output (the sanitizer report of a finding is there)
# --keep-going fuzzes on past a finding (libFuzzer -fork=1 with -ignore_crashes/-ignore_ooms/-ignore_timeouts: still
# one fuzzing process, its parent only waits), to see what else an open defect hides. --replay-only stops after the
# regressions. --tolerate-open (CI) reports but does not fail on what fuzzing finds in a target that has open defects
# (reproducers in tests/fuzz/open/NAME/, not fixed yet, which fuzzing keeps finding); its regressions still must pass.
# Environment: VOXELIZE_FUZZ_BUILD (default build-fuzz), JOBS (default 2), CMAKE_CXX_COMPILER_LAUNCHER
# (e.g. ccache, read by CMake when it configures), FUZZ_RSS_MB (default 1024), FUZZ_TIMEOUT (seconds per input,
# default 10), FUZZ_MAX_LEN (default 65536; seeds are at most 64 KiB, except nvdb's: a NanoVDB file of voxelize's
# holds a ~300 KB marker grid, so that target's seeds and inputs may reach 1 MiB).
set -euo pipefail
cd "$(dirname "$0")/.."

time_s=600
targets=()
keep_going=0
replay_only=0
tolerate_open=0
while [ $# -gt 0 ]; do
    case "$1" in
    --time) time_s=$2; shift 2 ;;
    --target) targets+=("$2"); shift 2 ;;
    --keep-going) keep_going=1; shift ;;
    --replay-only) replay_only=1; shift ;;
    --tolerate-open) tolerate_open=1; shift ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "fuzz.sh: unknown argument '$1'; see 'scripts/fuzz.sh --help'" >&2; exit 2 ;;
    esac
done
case "$time_s" in '' | *[!0-9]*) echo "fuzz.sh: --time needs whole seconds, not '$time_s'" >&2; exit 2 ;; esac

# The targets are the voxelize_fuzz_target(NAME) lines of tests/fuzz/CMakeLists.txt.
mapfile -t all < <(sed -n 's/^voxelize_fuzz_target(\([a-z0-9_]*\)).*/\1/p' tests/fuzz/CMakeLists.txt)
[ ${#targets[@]} -gt 0 ] || targets=("${all[@]}")
for t in "${targets[@]}"; do
    [[ " ${all[*]} " == *" $t "* ]] || { echo "fuzz.sh: no target '$t' (targets: ${all[*]})" >&2; exit 2; }
done

build=${VOXELIZE_FUZZ_BUILD:-build-fuzz}
out=${VOXELIZE_FUZZ_OUT:-$build/fuzz-out}
rss_mb=${FUZZ_RSS_MB:-1024}
timeout_s=${FUZZ_TIMEOUT:-10}
max_len=${FUZZ_MAX_LEN:-65536}

if [ ! -f "$build/CMakeCache.txt" ]; then
    CC=clang CXX=clang++ cmake -S . -B "$build" -G Ninja -DVOXELIZE_FUZZ=ON >/dev/null
fi
cmake --build "$build" -j"${JOBS:-2}"

mkdir -p "$out"
out=$(cd "$out" && pwd)
rm -rf "$out/seeds" "$out/tmp"
mkdir -p "$out/tmp" "$out/logs"
# The harness keeps each input's files in a folder of its own under here (fuzz_support.cpp); a finding leaves it.
export VOXELIZE_FUZZ_TMP="$out/tmp"
trap 'rm -rf "$out/tmp"' EXIT
models=()
[ -d /usr/share/assimp/models ] && models=(/usr/share/assimp/models)
"$build/tests/fuzz/fuzz_seeds" "$out/seeds" "${models[@]}"

for s in llvm-symbolizer llvm-symbolizer-14 /usr/lib/llvm-14/bin/llvm-symbolizer; do
    if command -v "$s" >/dev/null; then export ASAN_SYMBOLIZER_PATH=$(command -v "$s"); break; fi
done
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/tests/fuzz/lsan.supp:print_suppressions=0}
limits=(-rss_limit_mb="$rss_mb" -malloc_limit_mb="$rss_mb" -timeout="$timeout_s")

# The first line of the first report in a log, for the summary (the whole report stays in the log).
reason() {
    { grep -m1 -E '^(==[0-9]+== ?ERROR|SUMMARY|fuzz finding)|ERROR: libFuzzer' "$1" || echo "see the log"; } |
        sed 's/^==[0-9]*== \{0,1\}//' | cut -c1-110
}

found=0
declare -A row state
for t in "${targets[@]}"; do
    bin=$build/tests/fuzz/fuzz_$t
    log=$out/logs/$t.log
    rm -rf "$out/findings/$t"
    mkdir -p "$out/corpus/$t" "$out/findings/$t" "$out/seeds/$t" # a target may have no seed that fits
    : >"$log"

    # Regressions first: each file once, no mutation. A failure is a finding like any other.
    regressions=()
    if [ -d "tests/fuzz/regressions/$t" ]; then
        while IFS= read -r -d '' f; do regressions+=("$f"); done < <(find "tests/fuzz/regressions/$t" -type f ! -name '*.md' -print0 | sort -z)
    fi
    replay="0 files"
    if [ ${#regressions[@]} -gt 0 ]; then
        if nice -n 10 "$bin" "${limits[@]}" -artifact_prefix="$out/findings/$t/" "${regressions[@]}" >>"$log" 2>&1; then
            replay="${#regressions[@]} files ok"
        else
            replay="${#regressions[@]} files, FAILED"
            found=1
        fi
    fi
    if [ $replay_only = 1 ] || [[ $replay == *FAILED ]]; then
        what=none
        [[ $replay == *FAILED ]] && what="regression failed: $(reason "$log")"
        row[$t]="$replay|-|-|-|-|$what"
        [ "$what" = none ] && state[$t]=ok || state[$t]=failed
        continue
    fi

    len=$max_len
    [ "$t" = nvdb ] && [ "$len" -lt 1048576 ] && len=1048576
    args=("${limits[@]}" -max_total_time="$time_s" -max_len="$len" -print_final_stats=1
          -artifact_prefix="$out/findings/$t/")
    [ -f "tests/fuzz/$t.dict" ] && args+=(-dict="tests/fuzz/$t.dict")
    [ $keep_going = 1 ] && args+=(-fork=1 -ignore_crashes=1 -ignore_ooms=1 -ignore_timeouts=1)
    echo "fuzz.sh: $t for ${time_s}s ($log)" >&2
    set +e
    nice -n 10 "$bin" "${args[@]}" "$out/corpus/$t" "$out/seeds/$t" >>"$log" 2>&1
    rc=$?
    set -e
    new=$(find "$out/findings/$t" -type f ! -name 'slow-unit-*' | wc -l)

    # Figures: libFuzzer's final stats where it printed them, else its last status line (fork mode).
    status=$(grep -E '^#[0-9]+:?[[:space:]]' "$log" | grep 'cov:' | tail -n 1 || true)
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
    rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -n 1)
    [ -n "$execs" ] || execs=$(sed -n 's/^#\([0-9]*\).*/\1/p' <<<"$status")
    [ -n "$rate" ] || rate=$(sed -n 's/.*exec\/s:\{0,1\} \([0-9]*\).*/\1/p' <<<"$status")
    cov=$(sed -n 's/.*cov: \([0-9]*\).*/\1/p' <<<"$status")
    ft=$(sed -n 's/.*ft: \([0-9]*\).*/\1/p' <<<"$status")
    what="none"
    if [ $new -gt 0 ] || [ $rc -ne 0 ]; then
        what="$new file(s), exit $rc: $(reason "$log")"
    fi
    row[$t]="$replay|${execs:-?}|${rate:-?}|${cov:-?}|${ft:-?}|$what"
    state[$t]=ok
    if [ $new -gt 0 ] || [ $rc -ne 0 ]; then
        open_defects=0
        [ -d "tests/fuzz/open/$t" ] && open_defects=$(find "tests/fuzz/open/$t" -type f ! -name '*.md' | wc -l)
        if [ $tolerate_open = 1 ] && [ "$open_defects" -gt 0 ]; then
            state[$t]=tolerated
        else
            state[$t]=failed
            found=1
        fi
    fi
done

printf '\n%-6s | %-18s | %10s | %7s | %6s | %6s | %s\n' target regressions executions exec/s cov ft findings
for t in "${targets[@]}"; do
    IFS='|' read -r replay execs rate cov ft what <<<"${row[$t]}"
    printf '%-6s | %-18s | %10s | %7s | %6s | %6s | %s\n' "$t" "$replay" "$execs" "$rate" "$cov" "$ft" "$what"
done
failed=0
for t in "${targets[@]}"; do
    [ "${state[$t]}" = failed ] && failed=$((failed + 1))
    [ "${state[$t]}" = tolerated ] &&
        echo "fuzz.sh: $t: findings tolerated: open defects in tests/fuzz/open/$t/ (see tests/fuzz/README.md)" >&2
done
echo "fuzz: $((${#targets[@]} - failed)) passed, $failed failed"
if [ $found = 1 ]; then
    echo "fuzz.sh: findings under $out/findings/ (logs in $out/logs/); replay one with $build/tests/fuzz/fuzz_NAME FILE" >&2
    for t in "${targets[@]}"; do
        [ "${state[$t]}" = failed ] && find "$out/findings/$t" -type f ! -name 'slow-unit-*' -printf "  $t: %p\n" | sort
    done
    exit 1
fi
[[ " ${state[*]} " == *" tolerated "* ]] && echo "fuzz.sh: no findings but those tolerated" || echo "fuzz.sh: no findings"
