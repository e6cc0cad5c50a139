#!/usr/bin/env bash
# Submit a vdb_compare run to Slurm (docs/SEQUENCES.md, "Slurm"): an array job of frame chunks
# or tiles, and a merge job that runs once every task has succeeded (--dependency=afterok).
#
#   tools/slurm/submit.sh --frames 1001-1240 --chunk 10 [options] -- compare 'a.####.vdb' 'b.####.vdb' ... -o DIR
#       one task per 10 frames: compare ... --frames A-B --no-sequence-summary -o DIR, then
#       merge DIR -o DIR (sequence.json, .csv, .png)
#   tools/slurm/submit.sh --tiles 4 [options] -- compare vol.vdb --b cellface ... -o OUT
#       one task per band of rows: compare ... --tile I/4 -o OUT.tiles/I, then
#       merge OUT.tiles/1 ... OUT.tiles/4 -o OUT (the files one process writes)
#
# Options: --cpus N (per task, default 1; each task runs --threads $SLURM_CPUS_PER_TASK),
#   --tool PATH (default: vdb_compare on PATH), --partition P, --sbatch "ARGS" (added to both
#   sbatch calls), --wait (return when the merge job ends, with its exit code).
# Prints the array job's and the merge job's ids. With --wait, the exit code is the merge job's
# or, when a task failed (and the merge was cancelled), that task's. Task logs (stderr, --progress lines) go to
# DIR.slurm/task_<array>_<index>.log, the merge's to DIR.slurm/merge_<id>.log.
# A task exits 0 when vdb_compare exits 0, 1 or 2 (pass, warning, failure: the merge job
# reports the gates' level as its exit code) and with vdb_compare's code for 3-6 (an error),
# which holds the merge job back (afterok).
set -euo pipefail

frames="" chunk=1 tiles="" cpus=1 tool="vdb_compare" partition="" extra="" wait=""
while [[ $# -gt 0 ]]; do
    case "$1" in
        --frames) frames="$2"; shift 2 ;;
        --chunk) chunk="$2"; shift 2 ;;
        --tiles) tiles="$2"; shift 2 ;;
        --cpus) cpus="$2"; shift 2 ;;
        --tool) tool="$2"; shift 2 ;;
        --partition) partition="$2"; shift 2 ;;
        --sbatch) extra="$2"; shift 2 ;;
        --wait) wait="--wait"; shift ;;
        --) shift; break ;;
        *) echo "submit.sh: unknown option '$1' (see the comment at the top of $0)" >&2; exit 3 ;;
    esac
done
if [[ $# -lt 2 ]]; then echo "submit.sh: give the vdb_compare command after --" >&2; exit 3; fi
if [[ -n "$frames" && -n "$tiles" ]]; then echo "submit.sh: --frames or --tiles, not both" >&2; exit 3; fi
if [[ -z "$frames" && -z "$tiles" ]]; then echo "submit.sh: give --frames A-B [--chunk K] or --tiles N" >&2; exit 3; fi

# The output folder: the value of -o / --output in the command
args=("$@") out=""
for ((i = 0; i < ${#args[@]}; ++i)); do
    case "${args[i]}" in
        -o|--output) out="${args[i+1]}" ;;
        --output=*) out="${args[i]#--output=}" ;;
    esac
done
if [[ -z "$out" ]]; then echo "submit.sh: the command needs -o DIR" >&2; exit 3; fi

# The command, quoted for the job script, with its output folder replaced by $1 (shell text,
# written as it is: it may expand $SLURM_ARRAY_TASK_ID)
with_output() {
    local o="$1" r="" j
    for ((j = 0; j < ${#args[@]}; ++j)); do
        case "${args[j]}" in
            -o|--output) r+="${args[j]} $o "; j=$((j + 1)) ;;
            --output=*) r+="--output=$o " ;;
            *) r+="$(printf '%q' "${args[j]}") " ;;
        esac
    done
    printf '%s' "$r"
}

jobs_dir="$out.slurm"
mkdir -p "$jobs_dir"
common=(--parsable --cpus-per-task="$cpus")
[[ -n "$partition" ]] && common+=(--partition="$partition")
# shellcheck disable=SC2206
[[ -n "$extra" ]] && common+=($extra)
tool_q=$(printf '%q' "$tool")

if [[ -n "$frames" ]]; then
    # The frame list, cut into chunks of $chunk frames: chunk k is the k-th line
    list=$(python3 - "$frames" "$chunk" <<'PY'
import sys
frames = set()
for item in sys.argv[1].split(','):
    step = 1
    if 'x' in item:
        item, s = item.split('x'); step = int(s)
    a, _, b = item.partition('-')
    frames.update(range(int(a), int(b or a) + 1, step))
frames = sorted(frames); k = int(sys.argv[2])
for i in range(0, len(frames), k):
    print(','.join(map(str, frames[i:i + k])))
PY
)
    n=$(printf '%s\n' "$list" | wc -l)
    printf '%s\n' "$list" > "$jobs_dir/chunks.txt"
    task_cmd="$tool_q $(with_output "$(printf '%q' "$out")") --frames \"\$chunk\" --no-sequence-summary --progress lines"
    merge_cmd="$tool_q merge $(printf '%q' "$out") -o $(printf '%q' "$out")"
    chunk_line="chunk=\$(sed -n \"\${SLURM_ARRAY_TASK_ID}p\" $(printf '%q' "$jobs_dir/chunks.txt"))"
else
    n="$tiles"
    task_cmd="$tool_q $(with_output "$(printf '%q' "$out.tiles")/\"\$SLURM_ARRAY_TASK_ID\"") --tile \"\$SLURM_ARRAY_TASK_ID/$n\" --progress lines"
    dirs=""
    for ((t = 1; t <= n; ++t)); do dirs+=" $(printf '%q' "$out.tiles/$t")"; done
    merge_cmd="$tool_q merge$dirs -o $(printf '%q' "$out")"
    chunk_line=""
fi

cat > "$jobs_dir/task.sh" <<TASK
#!/usr/bin/env bash
# One task of the array: SLURM_ARRAY_TASK_ID picks the frame chunk or the tile
$chunk_line
$task_cmd --threads "\${SLURM_CPUS_PER_TASK:-1}"
rc=\$?
# 1 and 2 are gate results, reported by the merge job; 3-6 are errors
if [[ \$rc -le 2 ]]; then exit 0; fi
echo \$rc > $(printf '%q' "$jobs_dir")/task_\${SLURM_ARRAY_TASK_ID}.rc
exit \$rc
TASK
cat > "$jobs_dir/merge.sh" <<MERGE
#!/usr/bin/env bash
# The merge: every task has succeeded (afterok); its exit code is the gates' level (0, 1, 2)
$merge_cmd
rc=\$?
echo \$rc > $(printf '%q' "$jobs_dir")/merge.rc
exit \$rc
MERGE
rm -f "$jobs_dir"/*.rc

array=$(sbatch "${common[@]}" --array=1-"$n" --job-name=vdbc_tasks \
        --output="$jobs_dir/task_%A_%a.log" "$jobs_dir/task.sh")
array=${array%%;*}
echo "array job $array: $n tasks"
set +e
merge=$(sbatch "${common[@]}" $wait --dependency=afterok:"$array" --kill-on-invalid-dep=yes \
        --job-name=vdbc_merge --output="$jobs_dir/merge_%j.log" "$jobs_dir/merge.sh")
rc=$?
set -e
echo "merge job ${merge%%;*} (after array job $array)"
if [[ -n "$wait" ]]; then
    # A task's error cancels the merge job (afterok), and sbatch --wait then reports 0: the
    # code is the merge's, or the worst failed task's
    if [[ -f "$jobs_dir/merge.rc" ]]; then
        rc=$(cat "$jobs_dir/merge.rc")
    else
        rc=$(cat "$jobs_dir"/task_*.rc 2>/dev/null | sort -n | tail -n 1)
        echo "submit.sh: the merge job did not run: a task failed (exit ${rc:-unknown}; logs in $jobs_dir)" >&2
        rc=${rc:-6}
    fi
fi
exit "$rc"
