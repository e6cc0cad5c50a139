#!/usr/bin/env bash
# Build the libFuzzer targets (clang, ASan + UBSan) and run each for SECONDS_EACH seconds, one
# after the other, on seed corpora from volumes/ and fuzz/seeds/ (docs/FUZZING.md).
#   bash fuzz/run_fuzzers.sh SECONDS_EACH [TARGET...]
# Environment: FUZZ_BUILD_DIR (default build-fuzz), JOBS (default: number of cores),
# FUZZ_RUNS (stop a target after this many executions instead, when set).
# Exit status 1 if any target found a crash; its input is kept in FUZZ_BUILD_DIR/crashes/.
set -euo pipefail
secs=${1:?usage: run_fuzzers.sh SECONDS_EACH [TARGET...]}
shift
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$here"
build=${FUZZ_BUILD_DIR:-build-fuzz}
jobs=${JOBS:-$(nproc)}
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(fuzz_nrrd fuzz_mhd fuzz_raw fuzz_tf fuzz_specs fuzz_config fuzz_vdb)

if [ ! -f "$build/CMakeCache.txt" ]; then
    CC=clang CXX=clang++ cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVDBC_FUZZ=ON \
        -DVDBC_BUILD_TESTS=OFF -DVDBC_ALLOCATOR=system > /dev/null
fi
cmake --build "$build" -j "$jobs" --target "${targets[@]}" > "$build.log" 2>&1 || { tail -40 "$build.log"; exit 2; }

# Seeds: the shipped volumes' headers and small .vdb files, and the hand-written seeds
seed() { # seed TARGET FILES...
    local t=$1; shift
    mkdir -p "$build/corpus/$t"
    for f in "$@"; do [ -f "$f" ] && cp -n "$f" "$build/corpus/$t/" || true; done
}
seed fuzz_nrrd volumes/*.nhdr fuzz/seeds/nrrd/*
seed fuzz_mhd volumes/*.mhd fuzz/seeds/mhd/*
seed fuzz_raw fuzz/seeds/raw/*
seed fuzz_tf fuzz/seeds/tf/*
seed fuzz_specs fuzz/seeds/specs/*
seed fuzz_config fuzz/seeds/config/*
# fuzz_specs also from the documentation: every algorithm spec written in `...` in README.md and
# docs/*.md, each with a metric list and a vector-metric list of the docs (in turn), one file each
algos='regular|cellface|texture|shearwarp|projection|splat|ref|preint|adaptive'
mapfile -t specs < <(grep -ohE '`[^` ]+`' README.md docs/*.md | tr -d '`' | tr ';' '\n' |
                     grep -E "^($algos)(:[a-z]+=[^ ]*)*$" | sort -u)
mapfile -t groups < <(grep -ohE -- '--metrics [a-z,]+' README.md docs/*.md | cut -c11- | sort -u)
mapfile -t vectors < <(grep -ohE '`(dot|corr):[^` ]+`' README.md docs/*.md | tr -d '`' | sort -u)
groups+=(all image samples,range,span,tau)
for i in "${!specs[@]}"; do
    printf '%s\n%s\n%s' "${specs[$i]}" "${groups[$((i % ${#groups[@]}))]}" \
        "${vectors[$((i % ${#vectors[@]}))]}" > "$build/corpus/fuzz_specs/docs_$i.txt"
done
seed fuzz_vdb volumes/cube_4x4x4.vdb volumes/marschner_lobb_41.vdb

mkdir -p "$build/crashes"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
status=0
for t in "${targets[@]}"; do
    maxlen=65536
    [ "$t" = fuzz_vdb ] && maxlen=262144
    dict=()
    [ -f "fuzz/$t.dict" ] && dict=(-dict="fuzz/$t.dict") # the grammar's words, when the target has them
    limit=(-max_total_time="$secs")
    [ -n "${FUZZ_RUNS:-}" ] && limit=(-runs="$FUZZ_RUNS" -max_total_time="$secs")
    log="$build/$t.log"
    start=$(date +%s)
    if "$build/fuzz/$t" "$build/corpus/$t" "${limit[@]}" "${dict[@]}" -max_len=$maxlen -timeout=20 \
        -rss_limit_mb=2048 -artifact_prefix="$build/crashes/$t-" -print_final_stats=1 > "$log" 2>&1; then
        result=clean
    else
        result=CRASH
        status=1
    fi
    took=$(( $(date +%s) - start ))
    runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
    rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 || true)
    echo "$t: $result, $runs executions in ${took} s ($rate/s), $cov, corpus $(ls "$build/corpus/$t" | wc -l) files"
    [ $result = clean ] || tail -30 "$log"
done
exit $status
