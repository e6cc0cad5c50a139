#!/usr/bin/env bash
# Scale (issue 36, target 4; docs/BENCHMARKS.md "Scale"): a 4096x2160 frame against 512^2 with
# every metric (CPU per pixel, peak memory against the grid and the output planes), a 1024^3
# dense volume (load, voxel copy, ray loop, peak memory) and thread scaling (1 against 2
# threads) of each.
#
#   bash bench/scale_bench.sh BUILD_DIR DATA_DIR
#
# BUILD_DIR: a build with -DVDBC_BUILD_BENCH=ON (tools/vdb_compare, bench/make_blobs; VC=PATH
# names another vdb_compare). DATA_DIR: where the 1 GB dense volume is written once
# (dense1024.raw, kept) and the runs' folders (DATA_DIR/scale, replaced). EMBRYO: the 256^3 u8
# raw volume (default ../shared/volumes/embryo_256x256x256_uint8.raw beside the checkout).
# REPEATS (default 3) runs of each case and thread count, interleaved; medians reported.
# Every process runs under `nice -n ${NICE:-0}` and `/usr/bin/time -v`: wall and CPU (user + sys)
# seconds, peak RSS; stage times from --timings. Measure on a quiet machine: thread scaling is
# meaningless when other work shares the cores (the load average is printed).
set -euo pipefail
BUILD=$(cd "${1:?BUILD_DIR}" && pwd)
DATA=${2:?DATA_DIR}
NICE=${NICE:-0}
REPEATS=${REPEATS:-3}
VC=${VC:-$BUILD/tools/vdb_compare}
GEN=$BUILD/bench/make_blobs
HERE=$(cd "$(dirname "$0")/.." && pwd)
EMBRYO=${EMBRYO:-$HERE/../shared/volumes/embryo_256x256x256_uint8.raw}
for x in "$VC" "$GEN" /usr/bin/time "$EMBRYO"; do
    [[ -e $x ]] || { echo "scale_bench: $x missing (build with -DVDBC_BUILD_BENCH=ON; apt-get install time)" >&2; exit 2; }
done
mkdir -p "$DATA"
DATA=$(cd "$DATA" && pwd)
DENSE=$DATA/dense1024.raw
[[ -s $DENSE ]] || nice -n "$NICE" "$GEN" --dense "$DENSE" --size 1024 >&2
RUNS=$DATA/scale
rm -rf "$RUNS"
mkdir -p "$RUNS"
LOAD0=$(cut -d' ' -f1-3 /proc/loadavg)

# run NAME CMD...: under nice and /usr/bin/time -v, --timings added; NAME.time, NAME.json (the
# summary's timings)
run() {
    local name=$1
    shift
    nice -n "$NICE" /usr/bin/time -v -o "$RUNS/$name.time" "$@" --timings -q -o "$RUNS/$name" \
        > "$RUNS/$name.out" 2> "$RUNS/$name.err" || {
        local rc=$?
        (( rc <= 2 )) || { echo "scale_bench: $name exited $rc (see $RUNS/$name.err)" >&2; exit 1; }
    }
}
field() { awk -F': ' -v k="$2" '$1 ~ k {print $2}' "$RUNS/$1.time"; }
wall() { field "$1" "Elapsed" | awk -F: '{ s = 0; for (i = 1; i <= NF; ++i) s = s * 60 + $i; printf "%.2f", s }'; }
cpu() { awk -F': ' '/User time|System time/ {s += $2} END {printf "%.2f", s}' "$RUNS/$1.time"; }
rssmb() { field "$1" "Maximum resident" | awk '{printf "%.0f", $1 / 1024}'; }
stage() { /usr/bin/python3 -c 'import json, sys; t = json.load(open(sys.argv[1]))["timings"]; print("%.3f" % t.get(sys.argv[2], float("nan")))' "$RUNS/$1/summary.json" "$2"; }
div() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", a / b }'; }

EMB=(--raw-dims 256,256,256 --raw-type u8)
CMP=("$VC" compare "$EMBRYO" "${EMB[@]}" --a regular:step=0.5 --b cellface)
CASES=(c512 c4k dense)
# case NAME THREADS REPEAT: one run of a case
runcase() {
    case $1 in
        c512) run "$1_t$2_r$3" "${CMP[@]}" --res 512x512 --threads "$2" ;;
        c4k) run "$1_t$2_r$3" "${CMP[@]}" --res 4096x2160 --threads "$2" ;;
        dense) run "$1_t$2_r$3" "$VC" render "$DENSE" --raw-dims 1024,1024,1024 --raw-type u8 --algo regular:step=1 --res 512x512 --threads "$2" ;;
    esac
}
# The grid with its copy and the libraries: the same command at 8x8, image only
run base "${CMP[@]}" --res 8x8 --metrics image --threads 2
# Repeats interleaved, the order of the thread counts alternating
for (( r = 1; r <= REPEATS; ++r )); do
    for c in "${CASES[@]}"; do
        if (( r % 2 )); then runcase "$c" 2 "$r"; runcase "$c" 1 "$r"; else runcase "$c" 1 "$r"; runcase "$c" 2 "$r"; fi
    done
done
LOAD1=$(cut -d' ' -f1-3 /proc/loadavg)

# med F CASE THREADS: the median over the repeats of F (a function of a run's name)
med() {
    local f=$1 n=$2_t$3 r
    for (( r = 1; r <= REPEATS; ++r )); do "$f" "${n}_r$r"; echo; done | grep . | sort -g | awk '{v[NR] = $1} END {printf "%s", v[int((NR + 1) / 2)]}'
}
user() { awk -F': ' '/User time/ {printf "%.2f", $2}' "$RUNS/$1.time"; }
sys() { awk -F': ' '/System time/ {printf "%.2f", $2}' "$RUNS/$1.time"; }
sload() { stage "$1" load; }
saccel() { stage "$1" accel; }
sloop() { # the ray loops: renderA for render, the render stage less the acceleration structures for compare
    if [[ $1 == dense* ]]; then stage "$1" renderA; else awk -v r="$(stage "$1" render)" -v a="$(stage "$1" accel)" 'BEGIN { printf "%.3f", r - a }'; fi
}
smetrics() { stage "$1" metrics; }
swrite() { stage "$1" write; }
label() { case $1 in c512) echo "embryo compare 512²" ;; c4k) echo "embryo compare 4096×2160" ;; dense) echo "dense 1024³ u8 render, 512², step 1" ;; esac; }
pixels() { case $1 in c4k) echo 8847360 ;; *) echo 262144 ;; esac; }
{
    echo "Medians over $REPEATS runs of each case and thread count (interleaved)."
    echo
    echo "| case | threads | wall s | CPU s (user + sys) | CPU µs per pixel | peak RSS MB | stages s (wall): load / accel / ray loops / metrics / write |"
    echo "|---|---|---|---|---|---|---|"
    for c in "${CASES[@]}"; do
        for t in 2 1; do
            u=$(med user "$c" "$t"); k=$(med sys "$c" "$t"); w=$(med wall "$c" "$t")
            echo "| $(label "$c") | $t | $w | $u + $k | $(awk -v u="$u" -v k="$k" -v p="$(pixels "$c")" 'BEGIN { printf "%.2f", 1e6 * (u + k) / p }') | $(med rssmb "$c" "$t") | $(med sload "$c" "$t") / $(med saccel "$c" "$t") / $(med sloop "$c" "$t") / $(med smetrics "$c" "$t") / $(med swrite "$c" "$t") |"
        done
    done
    echo
    echo -n "Thread scaling (1 thread / 2 threads, medians of wall times):"
    for c in "${CASES[@]}"; do
        echo -n " $(label "$c"): whole $(div "$(med wall "$c" 1)" "$(med wall "$c" 2)")x, ray loops $(div "$(med sloop "$c" 1)" "$(med sloop "$c" 2)")x"
        [[ $c == dense ]] && echo -n ", load $(div "$(med sload dense 1)" "$(med sload dense 2)")x, voxel copy $(div "$(med saccel dense 1)" "$(med saccel dense 2)")x"
        echo -n ";"
    done
    echo
    u4=$(med user c4k 2); k4=$(med sys c4k 2); u5=$(med user c512 2); k5=$(med sys c512 2)
    echo "4096×2160 against 512² (2 threads): CPU per pixel $(awk -v a="$u4" -v b="$k4" -v c="$u5" -v d="$k5" 'BEGIN { printf "%.2f", ((a + b) / 8847360) / ((c + d) / 262144) }')x. Peak memory of the 4096×2160 run against the grid and the output planes: $(med rssmb c4k 2) MB / ($(rssmb base) MB, the 8x8 image-only run, + 39 planes x 8847360 px x 4 B = $(( 39 * 8847360 * 4 / 1048576 )) MB) = $(awk -v r="$(med rssmb c4k 2)" -v b="$(rssmb base)" 'BEGIN { printf "%.2f", r / (b + 39 * 8847360 * 4 / 1048576) }')x."
    echo "Load average (1, 5, 15 min) before: $LOAD0; after: $LOAD1. $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')), $(free -g | awk '/Mem:/ {print $2}') GB."
} | tee "$RUNS/results.md"
