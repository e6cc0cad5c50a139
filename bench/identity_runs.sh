#!/usr/bin/env bash
# Identity runs: a fixed set of renders and comparisons (every algorithm, axis-aligned, oblique
# and perspective views, the voxel copy on and off, skipping on and off, vector metrics) whose
# outputs must stay byte-identical through any change that is meant to keep them.
#   bash bench/identity_runs.sh run BINARY OUT_DIR     run every case with BINARY into OUT_DIR
#   bash bench/identity_runs.sh diff DIR_A DIR_B       compare two runs' EXR and PNG files byte
#                                                      for byte and their metrics.vdb files but
#                                                      for the file's UUID; exit 1 on any
#                                                      difference
# Typical use: run the build of the base commit and of the change, then diff.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
v=$here/volumes
hipip=$v/hipip_ironProt_64x64x64_uint8.nhdr
smoke=$v/cortex_smoke_fog.vdb
head=$v/HeadMRVolume_48x62x42_uint8.mhd
headsq=$v/headsq_quarter_64x64x93_uint16le.nhdr
ml=$v/marschner_lobb_41.vdb

cases=(
  "r_regular_axis|render $hipip --algo regular"
  "r_regular_oblique|render $hipip --algo regular:step=0.5 --view-dir 1,0.6,-0.8"
  "r_regular_persp|render $hipip --algo regular --projection perspective --view-dir 0.3,-0.4,-1"
  "r_regular_nocopy|render $hipip --algo regular --view-dir 1,0.6,-0.8 --brick-mb 0"
  "r_regular_noskip|render $smoke --algo regular --view-dir 0,-0.3,-1 --no-skip"
  "r_regular_smoke|render $smoke --algo regular:step=0.25 --view-dir 0,-0.3,-1"
  "r_nearest|render $hipip --algo regular:recon=nearest --view-dir 1,0.6,-0.8"
  "r_quadratic|render $ml --algo regular:recon=quadratic --view-dir 1,0.6,-0.8"
  "r_cubic|render $ml --algo regular:recon=cubic --projection perspective"
  "r_color|render $head --algo regular:value=color --view-dir 1,1,1"
  "r_cellface|render $hipip --algo cellface --view-dir 1,0.6,-0.8"
  "r_cellface_axis|render $headsq --algo cellface"
  "r_texture|render $hipip --algo texture --view-dir 1,0.6,-0.8"
  "r_shearwarp|render $hipip --algo shearwarp --view-dir 1,0.6,-0.8"
  "r_projection|render $hipip --algo projection --view-dir 1,0.6,-0.8"
  "r_splat|render $hipip --algo splat --view-dir 1,0.6,-0.8"
  "r_btf|render $hipip --algo regular --direction back-to-front --threshold 0.1,0.5"
  "r_image_only|render $smoke --algo regular --metrics image --projection perspective"
  "c_demo|compare $hipip --a regular:step=0.5 --b cellface --view-dir 1,0.6,-0.8 --tf default"
  "c_thresholds|compare $hipip --b cellface --threshold 0.11,0.5,0.9"
  "c_texture|compare $headsq --a regular --b texture --view-dir 0.2,1,-0.3"
  "c_two_volumes|compare $v/hipip_ironProt_64x64x64_uint8.nhdr $v/hipip_ironProt_68x68x68_uint8.raw --raw-dims 68,68,68 --raw-type u8"
  "c_vectors|compare $hipip --a regular --b cellface --vector-metrics dot:red,corr:data:resample-short,corr:opacity --view-dir 1,0.6,-0.8"
  "c_splat_persp|compare $smoke --a regular --b splat --projection perspective"
  "c_same|compare $hipip $hipip --a regular:step=0.5"
  "r_world_step|render $headsq --algo regular:step=0.7:units=world --view-dir 1,0.6,-0.8"
  "r_texture_world|render $headsq --algo texture:step=0.7:units=world --view-dir 1,0.6,-0.8"
  "c_exact|compare $hipip --a ref --b preint --view-dir 1,0.6,-0.8 --res 64x48"
  "r_adaptive|render $ml --algo adaptive --view-dir 1,0.6,-0.8"
)

case "${1:-}" in
run)
  bin=$(realpath "$2"); out=$3
  mkdir -p "$out"
  for c in "${cases[@]}"; do
    name=${c%%|*}; args=${c#*|}
    # The two-volume case names a raw file: its raw options apply to both, so give B by itself
    # shellcheck disable=SC2086
    case " $args " in *" --res "*) res=() ;; *) res=(--res 160x120) ;; esac
    "$bin" $args "${res[@]}" --threads 2 -q -o "$out/$name" >/dev/null 2>"$out/$name.stderr" ||
      echo "exit $? for $name" >>"$out/exit_codes"
  done
  ;;
diff)
  a=$2; b=$3; bad=0
  for c in "${cases[@]}"; do
    name=${c%%|*}
    pngs=$(for d in "$a/$name" "$b/$name"; do [ -d "$d" ] && (cd "$d" && find . -name '*.png'); done | sort -u)
    for f in render.exr compare.exr $pngs; do
      if [ -f "$a/$name/$f" ] || [ -f "$b/$name/$f" ]; then
        if ! cmp -s "$a/$name/$f" "$b/$name/$f"; then echo "DIFFERS: $name/$f"; bad=1; fi
      fi
    done
    # metrics.vdb: the same bytes but for the file's random UUID (in its first 64 bytes)
    f=metrics.vdb
    if [ -f "$a/$name/$f" ] || [ -f "$b/$name/$f" ]; then
      if [ "$(stat -c %s "$a/$name/$f" 2>/dev/null)" != "$(stat -c %s "$b/$name/$f" 2>/dev/null)" ] ||
         [ "$(cmp -l "$a/$name/$f" "$b/$name/$f" 2>/dev/null | awk '$1 > 64' | wc -l)" != 0 ]; then
        echo "DIFFERS: $name/$f"; bad=1
      fi
    fi
  done
  if [ -f "$a/exit_codes" ] || [ -f "$b/exit_codes" ]; then
    if ! cmp -s "$a/exit_codes" "$b/exit_codes"; then echo "DIFFERS: exit codes"; bad=1; fi
  fi
  [ $bad = 0 ] && echo "identity: ${#cases[@]} cases byte-identical"
  exit $bad
  ;;
*) sed -n 2,9p "$0"; exit 2 ;;
esac
