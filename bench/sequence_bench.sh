#!/usr/bin/env bash
# Sequences and tiles (issue 33, docs/BENCHMARKS.md "Sequences and tiles"): per-frame time and
# peak memory of a sequence of a sparse 1024^3-box cache at 512^2, one process against two frame
# chunks in parallel and two tiles per frame in parallel + `vdb_compare merge`, and the merge's
# share of the run.
#
#   bash bench/sequence_bench.sh BUILD_DIR DATA_DIR [FRAMES]
#
# BUILD_DIR: a build with -DVDBC_BUILD_BENCH=ON (tools/vdb_compare, bench/make_sequence; VC=PATH and
# GEN=PATH name other copies of them).
# DATA_DIR: where bench/make_sequence writes A/ and B/ (kept between runs; ~45 MB a frame and
# side) and the runs their outputs (DATA_DIR/runs, replaced). FRAMES: 100 by default.
# THREADS (default 2): the one process's --threads; each of the two parallel processes gets
# THREADS/2; a frame's merge of tiles, which runs after them, gets THREADS and --timings (its
# summary.json splits it into reading the tiles, the statistics, the writing). Every process runs under
# `nice -n ${NICE:-15}` and `/usr/bin/time -v`: wall and CPU (user + sys) seconds, peak RSS.
# Prints a Markdown table (also DATA_DIR/runs/results.md).
set -euo pipefail
BUILD=$(cd "${1:?BUILD_DIR}" && pwd)
DATA=${2:?DATA_DIR}
FRAMES=${3:-100}
THREADS=${THREADS:-2}
HALF=$(( THREADS / 2 > 0 ? THREADS / 2 : 1 ))
NICE=${NICE:-15}
VC=${VC:-$BUILD/tools/vdb_compare}
GEN=${GEN:-$BUILD/bench/make_sequence}
for x in "$VC" "$GEN" /usr/bin/time; do
    [[ -x $x ]] || { echo "sequence_bench: $x missing (build with -DVDBC_BUILD_BENCH=ON; apt-get install time)" >&2; exit 2; }
done
mkdir -p "$DATA"
DATA=$(cd "$DATA" && pwd)
LAST=$(printf '%04d' "$FRAMES")
echo "data: $DATA ($FRAMES frames)" >&2
nice -n "$NICE" "$GEN" "$DATA" --frames "$FRAMES" >&2
RUNS="$DATA/runs"
rm -rf "$RUNS"
mkdir -p "$RUNS"
cd "$RUNS"
# The compared run: two volumes, one algorithm, every output (the defaults)
OPTS=(--a regular:step=1 --res 512x512 -q)
A="$DATA/A/blobs.####.vdb"
B="$DATA/B/blobs.####.vdb"

now() { date +%s.%N; }
# run NAME CMD...: the command under nice and /usr/bin/time -v (its report in NAME.time)
run() {
    local name=$1
    shift
    nice -n "$NICE" /usr/bin/time -v -o "$RUNS/$name.time" "$@" > "$RUNS/$name.out" 2> "$RUNS/$name.err" || {
        local rc=$?
        # 0-2 are a finished run (pass, warning, failure)
        (( rc <= 2 )) || { echo "sequence_bench: $name exited $rc (see $RUNS/$name.err)" >&2; exit 1; }
    }
}
# rss NAME...: the largest maximum resident set size of these runs, in MB
rss() {
    local m=0 k
    for n in "$@"; do
        k=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$RUNS/$n.time")
        (( k > m )) && m=$k
    done
    echo $(( (m + 512) / 1024 ))
}
sumrss() { # the sum of two runs' maxima (they ran at the same time), in MB
    echo $(( ($(rss "$1") + $(rss "$2")) ))
}
# cpu NAME...: the user + system seconds of these runs, summed
cpu() {
    local n
    for n in "$@"; do
        awk -F': ' '/User time|System time/ {s += $2} END {print s}' "$RUNS/$n.time"
    done | awk '{s += $1} END {printf "%.2f", s}'
}
secs() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", b - a }'; }
load() { cut -d' ' -f1-3 /proc/loadavg; }

LOAD0=$(load)
T0=$(now)
# 1. One process, every frame
run one "$VC" compare "$A" "$B" --frames "1-$FRAMES" --threads "$THREADS" -o "$RUNS/one" "${OPTS[@]}"
T1=$(now)

# 2. Two frame chunks in parallel (threads split), then the sequence summary from their frames
MID=$(( FRAMES / 2 ))
run chunk1 "$VC" compare "$A" "$B" --frames "1-$MID" --threads "$HALF" --no-sequence-summary -o "$RUNS/chunks" "${OPTS[@]}" &
P1=$!
run chunk2 "$VC" compare "$A" "$B" --frames "$((MID + 1))-$FRAMES" --threads "$HALF" --no-sequence-summary -o "$RUNS/chunks" "${OPTS[@]}" &
P2=$!
wait $P1
wait $P2
T2a=$(now)
run chunkmerge "$VC" merge "$RUNS/chunks" -o "$RUNS/chunks" -q
T2=$(now)

# 3. Per frame: two tiles in parallel (threads split), then their merge into frames/NNNN;
# then the sequence summary
TILEWALL=0
MERGEWALL=0
OWN=0 # the merges' wall time but their statistics and writing stages (summed over the frames)
READ=0 # their "read" stages: the tiles' files into whole images
TILERUNS=()
MERGERUNS=()
mkdir -p "$RUNS/tiles/frames"
for (( f = 1; f <= FRAMES; ++f )); do
    n=$(printf '%04d' "$f")
    fa="$DATA/A/blobs.$n.vdb"
    fb="$DATA/B/blobs.$n.vdb"
    ta=$(now)
    run "t1_$n" "$VC" compare "$fa" "$fb" --tile 1/2 --threads "$HALF" -o "$RUNS/tiles.parts/$n.1" "${OPTS[@]}" &
    P1=$!
    run "t2_$n" "$VC" compare "$fa" "$fb" --tile 2/2 --threads "$HALF" -o "$RUNS/tiles.parts/$n.2" "${OPTS[@]}" &
    P2=$!
    wait $P1
    wait $P2
    tb=$(now)
    run "m_$n" "$VC" merge "$RUNS/tiles.parts/$n.1" "$RUNS/tiles.parts/$n.2" -o "$RUNS/tiles/frames/$n" \
        --threads "$THREADS" --timings -q
    tc=$(now)
    read -r rd mw < <(/usr/bin/python3 -c 'import json, sys; t = json.load(open(sys.argv[1]))["timings"]; print(t["read"], t["metrics"] + t["write"])' \
        "$RUNS/tiles/frames/$n/summary.json")
    OWN=$(awk -v s="$OWN" -v a="$tb" -v b="$tc" -v w="$mw" 'BEGIN { printf "%.3f", s + b - a - w }')
    READ=$(awk -v s="$READ" -v r="$rd" 'BEGIN { printf "%.3f", s + r }')
    TILEWALL=$(awk -v s="$TILEWALL" -v a="$ta" -v b="$tb" 'BEGIN { printf "%.3f", s + b - a }')
    MERGEWALL=$(awk -v s="$MERGEWALL" -v a="$tb" -v b="$tc" 'BEGIN { printf "%.3f", s + b - a }')
    TILERUNS+=("t1_$n" "t2_$n")
    MERGERUNS+=("m_$n")
done
T3a=$(now)
run tilesummary "$VC" merge "$RUNS/tiles" -o "$RUNS/tiles" -q
T3=$(now)
LOAD1=$(load)

# The same statistics as the one process's: sequence.csv byte for byte (it holds no paths; the
# frames' files name their command lines, which differ in -o and --threads)
same() { cmp -s "$RUNS/one/sequence.csv" "$RUNS/$1/sequence.csv" && echo yes || echo NO; }

W1=$(secs "$T0" "$T1")
W2=$(secs "$T1" "$T2")
W3=$(secs "$T2" "$T3")
M2=$(secs "$T2a" "$T2")
M3=$(awk -v m="$MERGEWALL" -v a="$T3a" -v b="$T3" 'BEGIN { printf "%.2f", m + b - a }')
per() { awk -v w="$1" -v n="$FRAMES" 'BEGIN { printf "%.2f", w / n }'; }
share() { awk -v m="$1" -v w="$2" 'BEGIN { printf "%.1f %%", 100 * m / w }'; }
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2fx", a / b }'; }
{
    C1=$(cpu one)
    C2=$(cpu chunk1 chunk2 chunkmerge)
    C3=$(cpu "${TILERUNS[@]}" "${MERGERUNS[@]}" tilesummary)
    CM2=$(cpu chunkmerge)
    CM3=$(cpu "${MERGERUNS[@]}" tilesummary)
    echo "| run | processes | wall s | wall s per frame | wall against one process | CPU s (user + sys) | CPU s per frame | peak RSS per process MB | peak RSS at once MB | merge wall s (share) | merge CPU s (share) | sequence.csv = one process's |"
    echo "|---|---|---|---|---|---|---|---|---|---|---|---|"
    echo "| one process | 1 × --threads $THREADS | $W1 | $(per "$W1") | 1.00x | $C1 | $(per "$C1") | $(rss one) | $(rss one) | - | - | - |"
    echo "| two frame chunks | 2 × --threads $HALF in parallel, then merge DIR | $W2 | $(per "$W2") | $(ratio "$W1" "$W2") | $C2 | $(per "$C2") | $(rss chunk1 chunk2) | $(sumrss chunk1 chunk2) | $M2 ($(share "$M2" "$W2")) | $CM2 ($(share "$CM2" "$C2")) | $(same chunks) |"
    echo "| two tiles per frame | 2 × --threads $HALF in parallel per frame, then merge | $W3 | $(per "$W3") | $(ratio "$W1" "$W3") | $C3 | $(per "$C3") | $(rss "${TILERUNS[@]}") (merge $(rss "${MERGERUNS[@]}")) | $(( $(rss "${TILERUNS[@]}") * 2 )) | $M3 ($(share "$M3" "$W3")) | $CM3 ($(share "$CM3" "$C3")) | $(same tiles) |"
    echo
    echo "Tiles: the two tile processes $(per "$TILEWALL") s per frame (wall, both in parallel), the merge $(per "$MERGEWALL") s per frame (wall; CPU $(per "$(cpu "${MERGERUNS[@]}")") s); the sequence summaries: chunks $M2 s, tiles $(secs "$T3a" "$T3") s (wall)."
    echo "The merges' own part (their wall time but their statistics and writing stages, which one process has too: starting, reading the tiles, summary.json, report.html, exit): $(per "$OWN") s per frame ($(share "$OWN" "$C3") of the tiled run's CPU, $(share "$OWN" "$C1") of one process's); of it reading the tiles $(awk -v w="$READ" -v n="$FRAMES" 'BEGIN { printf "%.4f", w / n }') s per frame."
    echo "Load average (1, 5, 15 min) before: $LOAD0; after: $LOAD1. $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')), $(free -g | awk '/Mem:/ {print $2}') GB."
} | tee "$RUNS/results.md"
