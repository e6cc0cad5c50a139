#!/usr/bin/env bash
# A real single-node Slurm cluster (Debian's slurm-wlm and munge) in a temporary folder:
# munged, slurmctld and slurmd started here with a minimal slurm.conf, a 4-frame sequence and a
# 4-tile split submitted through tools/slurm/submit.sh, and the merged outputs checked against
# one local process, byte for byte (the EXRs; metrics.vdb but for its header's UUID; the
# summaries' statistics; sequence.json). The daemons are stopped on every exit path (trap).
#
#   bash tests/slurm/slurm_cluster_test.sh build/tools/vdb_compare .
#
# Exit 0 pass, 1 fail, 77 skipped (the daemons are not installed, or cannot start here: the
# reason is printed).
set -uo pipefail
tool=$(realpath "$1")
src=$(realpath "${2:-.}")
skip() { echo "SKIP: $*"; exit 77; }
fail() { echo "FAIL: $*"; exit 1; }

for b in munged slurmctld slurmd sbatch sinfo scontrol python3; do
    command -v "$b" >/dev/null || skip "'$b' is not installed (apt-get install slurm-wlm munge)"
done

tmp=$(mktemp -d /tmp/vdbc_slurm_XXXXXX)
pids=()
cleanup() {
    local rc=$?
    [[ -f "$tmp/slurm.conf" ]] && SLURM_CONF="$tmp/slurm.conf" timeout 10 scancel --quiet -u "$(id -un)" 2>/dev/null
    for f in "$tmp/slurmd.pid" "$tmp/slurmctld.pid" "$tmp/munge/munged.pid"; do
        [[ -s "$f" ]] && kill "$(cat "$f")" 2>/dev/null
    done
    # wait (bounded) for them to go, then remove the folder
    for f in "$tmp/slurmd.pid" "$tmp/slurmctld.pid" "$tmp/munge/munged.pid"; do
        if [[ -s "$f" ]]; then
            p=$(cat "$f")
            for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
            kill -9 "$p" 2>/dev/null
        fi
    done
    if [[ $rc -ne 0 && $rc -ne 77 ]]; then
        echo "--- logs ($tmp/log)"; tail -n 20 "$tmp"/log/*.log "$tmp"/out/*.slurm/*.log 2>/dev/null
    fi
    rm -rf "$tmp"
    exit $rc
}
trap cleanup EXIT
trap 'exit 1' INT TERM

# munge: a fresh key, its own socket
mkdir -p "$tmp/munge" "$tmp/state" "$tmp/spool" "$tmp/log" "$tmp/out"
chmod 755 "$tmp" "$tmp/munge"
dd if=/dev/urandom of="$tmp/munge/munge.key" bs=1024 count=1 2>/dev/null
chmod 400 "$tmp/munge/munge.key"
munged -f --key-file="$tmp/munge/munge.key" --socket="$tmp/munge/munge.socket" \
    --pid-file="$tmp/munge/munged.pid" --log-file="$tmp/log/munged.log" \
    --seed-file="$tmp/munge/munged.seed" || skip "munged does not start here: $(tail -n 2 "$tmp/log/munged.log")"

# Free ports for the two daemons
read -r p1 p2 < <(python3 -c 'import socket
s=[socket.socket() for _ in range(2)]
[x.bind(("127.0.0.1",0)) for x in s]
print(*[x.getsockname()[1] for x in s])')
user=$(id -un)
cpus=$(nproc)
cat > "$tmp/slurm.conf" <<CONF
ClusterName=vdbctest
SlurmctldHost=localhost
SlurmctldPort=$p1
SlurmdPort=$p2
AuthType=auth/munge
AuthInfo=socket=$tmp/munge/munge.socket
CredType=cred/munge
SlurmUser=$user
SlurmdUser=$user
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
NodeName=vdbcnode NodeAddr=127.0.0.1 NodeHostname=$(hostname) CPUs=$cpus State=UNKNOWN
PartitionName=vdbc Nodes=vdbcnode Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$tmp/slurm.conf"
slurmctld -i -f "$SLURM_CONF" || skip "slurmctld does not start here: $(tail -n 3 "$tmp/log/slurmctld.log")"
slurmd -f "$SLURM_CONF" -N vdbcnode || skip "slurmd does not start here: $(tail -n 3 "$tmp/log/slurmd.log")"
state=""
for _ in $(seq 60); do
    state=$(timeout 5 sinfo -h -n vdbcnode -o %T 2>/dev/null)
    [[ "$state" == idle* ]] && break
    sleep 1
done
[[ "$state" == idle* ]] || skip "the node did not come up within 60 s (state '$state'): $(tail -n 3 "$tmp/log/slurmd.log")"

# The data: 4 frames of two tiny raw volumes (frame 3 of B differs)
cd "$tmp/out"
python3 - <<'PY'
n = 6
for k in range(1, 5):
    a = bytes((1 if k == 3 else (7 * x + 3 * y + k * z) % 120) for z in range(n) for y in range(n) for x in range(n))
    b = bytes([255] * n ** 3) if k == 3 else a
    open('a.%04d.raw' % k, 'wb').write(a)
    open('b.%04d.raw' % k, 'wb').write(b)
PY
seq_cmd=(compare 'a.####.raw' 'b.####.raw' --raw-dims 6,6,6 --raw-type u8 --tf grey --res 16x16 --warn 1e-6 --fail 0.3)
tile_cmd=(compare "$src/volumes/hipip_ironProt_64x64x64_uint8.nhdr" --a regular:step=0.5 --b cellface --res 40x37 --view-dir 1,0.6,-0.8 --fail 0.02)

# Local runs into the folders the cluster writes, then moved aside (the EXRs and run.ini name
# their folder's command line)
"$tool" "${seq_cmd[@]}" -o seq -q; rc=$?
[[ $rc -eq 2 ]] || fail "local sequence: exit $rc, expected 2 (frame 3 fails)"
mv seq seq_local
"$tool" "${tile_cmd[@]}" -o tiled -q; rc=$?
[[ $rc -le 2 ]] || fail "local tiled run: exit $rc"
local_tiled_rc=$rc
mv tiled tiled_local

submit="$src/tools/slurm/submit.sh"
timeout 300 bash "$submit" --frames 1-4 --chunk 1 --tool "$tool" --wait -- "${seq_cmd[@]}" -o seq; rc=$?
[[ $rc -eq 2 ]] || fail "Slurm sequence: the merge job's exit $rc, expected 2"
timeout 300 bash "$submit" --tiles 4 --tool "$tool" --wait -- "${tile_cmd[@]}" -o tiled; rc=$?
[[ $rc -eq $local_tiled_rc ]] || fail "Slurm tiles: the merge job's exit $rc, the local run's $local_tiled_rc"

# A task's error (frame 5 missing: exit 4) holds the merge back, and --wait says so
timeout 300 bash "$submit" --frames 4-5 --chunk 1 --tool "$tool" --wait -- "${seq_cmd[@]}" -o seq_err; rc=$?
[[ $rc -eq 4 ]] || fail "Slurm sequence with a missing frame: exit $rc, expected 4 (the failed task's)"
[[ ! -f seq_err/sequence.json ]] || fail "the merge ran although a task failed"

# Byte for byte
for k in 0001 0002 0003 0004; do
    cmp -s "seq/frames/$k/compare.exr" "seq_local/frames/$k/compare.exr" || fail "frame $k: compare.exr differs"
done
cmp -s seq/sequence.json seq_local/sequence.json || fail "sequence.json differs: $(diff seq/sequence.json seq_local/sequence.json | head)"
cmp -s seq/sequence.csv seq_local/sequence.csv || fail "sequence.csv differs"
cmp -s tiled/compare.exr tiled_local/compare.exr || fail "tiles: compare.exr differs"
python3 - <<'PY' || fail "tiles: metrics.vdb or summary.json differ"
import json, sys
def no_uuid(p):
    b = open(p, 'rb').read()
    return b[:21] + b[57:]   # the header's UUID: bytes [21, 57)
ok = no_uuid('tiled/metrics.vdb') == no_uuid('tiled_local/metrics.vdb')
a, b = json.load(open('tiled/summary.json')), json.load(open('tiled_local/summary.json'))
for k in ('sides', 'difference', 'gates', 'effective', 'exitCode'):
    if a[k] != b[k]:
        print('summary.json differs in', k); ok = False
sys.exit(0 if ok else 1)
PY
echo "PASS: a 4-frame sequence and a 4-tile split on Slurm equal the local runs"
