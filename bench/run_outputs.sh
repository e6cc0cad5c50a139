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
# run; printed per view (min / median / max over the runs): wall seconds, CPU seconds (user +
# sys, /usr/bin/time), the summary's render stage (the ray loops with the acceleration
# structures) and write stage, and the ratios default / image-only per run of the wall time,
# the CPU time and the render stage. Everything runs under `nice -n 10` with --threads 2: the
# machine is shared, so single timings are noisy; the load average is printed first.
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

echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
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
            /usr/bin/time -f "%U %S" -o "$WORK/cpu" nice -n 10 "$TOOL" "${BASE[@]}" ${VIEWS[$view]} "${extra[@]}" -o "$out" > /dev/null
            t1=$(date +%s.%N)
            stages=$(python3 -c "import json,sys; t=json.load(open(sys.argv[1]))['timings']; print('%s\t%s' % (t['render'], t['write']))" "$out/summary.json")
            cpu=$(awk '{print $1 + $2}' "$WORK/cpu")
            echo -e "$i\t$kind\t$(python3 -c "print($t1 - $t0)")\t$cpu\t$stages" >> "$WORK/$view.tsv"
        done
    done
    python3 - "$WORK/$view.tsv" "$view" <<'EOF'
import sys, statistics as st
rows = [l.split('\t') for l in open(sys.argv[1]).read().split('\n') if l]
by = {}
for i, kind, wall, cpu, render, write in rows:
    by.setdefault(kind, {})[int(i)] = tuple(map(float, (wall, cpu, render, write)))
def mmm(v): return "%.3f / %.3f / %.3f" % (min(v), st.median(v), max(v))
print("view %s (%d runs)" % (sys.argv[2], len(by['default'])))
for kind in ('default', 'image'):
    r = list(by[kind].values())
    print("  %-8s wall %s s   CPU %s s   render %s s   write %s s   write/wall %s" % (
        kind, mmm([x[0] for x in r]), mmm([x[1] for x in r]), mmm([x[2] for x in r]),
        mmm([x[3] for x in r]), mmm([x[3] / x[0] for x in r])))
pairs = [(by['default'][i], by['image'][i]) for i in by['default'] if i in by['image']]
for name, k in (('wall', 0), ('CPU', 1), ('render', 2)):
    print("  default/image %-6s ratio %s" % (name, mmm([d[k] / m[k] for d, m in pairs])))
EOF
done
if [ -x "$BUILD/bench/output_writers" ]; then
    nice -n 10 "$BUILD/bench/output_writers" "$WORK/ortho-default" 7 2
fi
