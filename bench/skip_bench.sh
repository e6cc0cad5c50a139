#!/usr/bin/env bash
# Transparent-by-transfer-function skipping (issue 36, target 3; docs/BENCHMARKS.md "Skipping what
# the transfer function makes transparent"): on embryo and the shipped MRI and CT heads, with a
# transfer function transparent below 30 % of the value range, the ray loop (renderA) with
# skipping against --no-skip, with every metric and without the range group, and whether the
# render.exr files are byte-identical.
#
#   bash bench/skip_bench.sh BUILD_DIR [OUT_DIR]
#
# VC=PATH names another vdb_compare; REPEATS (default 5) paired runs, medians; RES (default 512).
# EMBRYO: the 256^3 u8 raw volume (default ../shared/volumes/ beside the checkout; skipped when
# missing). One thread, so that the ratio is the ray loop's own.
set -euo pipefail
BUILD=$(cd "${1:?BUILD_DIR}" && pwd)
OUT=${2:-/tmp/vdbc_skip_bench}
VC=${VC:-$BUILD/tools/vdb_compare}
REPEATS=${REPEATS:-5}
RES=${RES:-512}
HERE=$(cd "$(dirname "$0")/.." && pwd)
EMBRYO=${EMBRYO:-$HERE/../shared/volumes/embryo_256x256x256_uint8.raw}
[[ -x $VC ]] || { echo "skip_bench: $VC missing" >&2; exit 2; }
rm -rf "$OUT"
mkdir -p "$OUT"
TF=$OUT/tf30.txt
cat > "$TF" <<'EOF'
# transparent below 30 % of the value range, then a ramp of opacity
0 1 1 1 0
0.3 1 1 1 0
0.3001 1 1 1 0.0285
1 1 1 1 0.0952
EOF
VOLS=("HeadMR (MRI) 48x62x42 u8|$HERE/volumes/HeadMRVolume_48x62x42_uint8.mhd"
      "headsq (CT) 64x64x93 u16|$HERE/volumes/headsq_quarter_64x64x93_uint16le.nhdr")
[[ -f $EMBRYO ]] && VOLS+=("embryo 256³ u8|$EMBRYO --raw-dims 256,256,256 --raw-type u8")

# renderA NAME ARGS...: one render, its ray loop's seconds on stdout
renderA() {
    local name=$1
    shift
    # shellcheck disable=SC2086
    "$VC" render "$@" --algo regular:step=1 --res "${RES}x$RES" --tf "$TF" --threads 1 --no-previews \
        --no-report --timings -q -o "$OUT/$name" > /dev/null
    /usr/bin/python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["timings"]["renderA"])' "$OUT/$name/summary.json"
}
median() { sort -g | awk '{v[NR] = $1} END {printf "%.4f", v[int((NR + 1) / 2)]}'; }

echo "| volume | metrics | skipping renderA s | \`--no-skip\` renderA s | no-skip / skip | render.exr identical |"
echo "|---|---|---|---|---|---|"
for entry in "${VOLS[@]}"; do
    label=${entry%%|*}
    read -r -a args <<< "${entry#*|}"
    for m in all image,samples,span,tau; do
        s=()
        n=()
        for (( r = 1; r <= REPEATS; ++r )); do
            if (( r % 2 )); then
                s+=("$(renderA skip "${args[@]}" --metrics "$m")")
                n+=("$(renderA noskip "${args[@]}" --metrics "$m" --no-skip)")
            else
                n+=("$(renderA noskip "${args[@]}" --metrics "$m" --no-skip)")
                s+=("$(renderA skip "${args[@]}" --metrics "$m")")
            fi
        done
        ms=$(printf '%s\n' "${s[@]}" | median)
        mn=$(printf '%s\n' "${n[@]}" | median)
        same=$(cmp -s "$OUT/skip/render.exr" "$OUT/noskip/render.exr" && echo yes || echo NO)
        echo "| $label | \`$m\` | $ms | $mn | $(awk -v a="$mn" -v b="$ms" 'BEGIN { printf "%.2fx", a / b }') | $same |"
    done
done
echo
echo "Res ${RES}², regular:step=1, one thread, $REPEATS paired runs (medians); load average $(cut -d' ' -f1-3 /proc/loadavg)."
