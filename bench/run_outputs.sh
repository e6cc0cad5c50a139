#!/usr/bin/env bash
# The outputs' share of a run (issue 32): on embryo 256^3 at 512^2, the default compare (every
# metric: compare.exr, metrics.vdb, every preview) against the image-only compare
# (--metrics image), orthographic front view and a perspective oblique view; then the writers
# of compare.exr and metrics.vdb on the default run's files (bench/output_writers).
#
#   bash bench/run_outputs.sh BUILD_DIR [RUNS]
#
# BUILD_DIR holds tools/vdb_compare and (configured with -DVDBC_BUILD_BENCH=ON)
# bench/output_writers. RUNS (default 5) runs of each command, alternating, order flipped every
# run; printed per view: wall seconds (min / median / max over the runs), the summary's write
# stage, and the ratios default / image-only per run. Everything runs under `nice -n 10` with
# --threads 2: the machine is shared, so single timings are noisy.
set -euo pipefail
BUILD=${1:?usage: run_outputs.sh BUILD_DIR [RUNS]}
RUNS=${2:-5}
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
EMBRYO=${EMBRYO:-/work/shared/volumes/embryo_256x256x256_uint8.raw}
WORK=${WORK:-/tmp/vdbc_outputs_bench}
mkdir -p "$WORK"
TOOL="$BUILD/tools/vdb_compare"
BASE=(compare "$EMBRYO" --raw-dims 256,256,256 --raw-type u8 --a regular:step=0.5 --b cellface
      --res 512x512 --threads 2 --timings -q)
declare -A VIEWS=([ortho]="--view-dir 0,0,-1" [perspective-oblique]="--projection perspective --view-dir 1,0.6,-0.8")

for view in ortho perspective-oblique; do
    : > "$WORK/$view.tsv"
    for ((i = 0; i < RUNS; ++i)); do
        order=(default image)
        ((i % 2)) && order=(image default)
        for kind in "${order[@]}"; do
            out="$WORK/$view-$kind"
            rm -rf "$out"
            extra=()
            [ "$kind" = image ] && extra=(--metrics image)
            t0=$(date +%s.%N)
            # shellcheck disable=SC2086
            nice -n 10 "$TOOL" "${BASE[@]}" ${VIEWS[$view]} "${extra[@]}" -o "$out" > /dev/null
            t1=$(date +%s.%N)
            write=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['timings']['write'])" "$out/summary.json")
            echo -e "$i\t$kind\t$(python3 -c "print($t1 - $t0)")\t$write" >> "$WORK/$view.tsv"
        done
    done
    python3 - "$WORK/$view.tsv" "$view" <<'EOF'
import sys, statistics as st
rows = [l.split('\t') for l in open(sys.argv[1]).read().split('\n') if l]
by = {}
for i, kind, wall, write in rows:
    by.setdefault(kind, {})[int(i)] = (float(wall), float(write))
def mmm(v): return "%.3f / %.3f / %.3f" % (min(v), st.median(v), max(v))
print("view %s (%d runs)" % (sys.argv[2], len(by['default'])))
for kind in ('default', 'image'):
    walls = [w for w, _ in by[kind].values()]; writes = [x for _, x in by[kind].values()]
    share = [x / w for w, x in by[kind].values()]
    print("  %-8s wall %s s   write %s s   write/wall %s" % (kind, mmm(walls), mmm(writes), mmm(share)))
ratio = [by['default'][i][0] / by['image'][i][0] for i in by['default'] if i in by['image']]
print("  default/image wall ratio %s" % mmm(ratio))
EOF
done
if [ -x "$BUILD/bench/output_writers" ]; then
    nice -n 10 "$BUILD/bench/output_writers" "$WORK/ortho-default" 7 2
fi
