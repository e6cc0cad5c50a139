#!/usr/bin/env bash
# Run time against error on real volumes (issue 4): `vdb_compare bench` on every real volume
# shipped in volumes/ and on hipip and embryo from the shared collection, every algorithm, one
# list of steps; then the part of docs/ACCURACY.md below the marker line is rewritten (per
# volume: the step at which each algorithm reaches RMS 1e-2 and 1e-3 and its median time, the
# plot, the exact command), and the plots are copied to docs/images/acc_<volume>.png.
#
#   bash bench/run_accuracy.sh                 5 to 7 minutes on the 2-core machine
#   VOLUMES="hipip embryo" REPEATS=1 bash bench/run_accuracy.sh    a subset, faster
#
# Environment (defaults in brackets):
#   VDBC      the vdb_compare binary [build/tools/vdb_compare]; it is not built here
#   OUT       scratch folder for the bench outputs [/tmp/vdbc_accuracy]
#   SHARED    the shared volume collection [../shared/volumes, next to the repository]
#   VOLUMES   which volumes [hipip headsq headmr cortex_smoke marschner_lobb_41 shared_hipip embryo]
#   ALGOS     the specs, ';'-separated [regular;cellface;texture;texture:value=data;shearwarp;
#             shearwarp:value=data;projection;splat]: every algorithm with its defaults, plus
#             the data-interpolating variants of texture and shearwarp (their defaults
#             interpolate colour, a different model from the reference's)
#   STEPS     steps in voxels, for the specs that have one [2,1,0.5,0.25,0.125]
#   REPEATS   renders per run, the median is reported [5]
#   RES       image size [256x256]
#   THREADS   render threads, 0 = all [0]
#   NO_DOC=1  run and print the report, but leave docs/ untouched
#   REPORT_ONLY=1  no runs: rewrite the report from the outputs already in OUT (after editing
#             this script's report part; the machine, load and tree are those of the runs)
#
# Everything the report states is read back from each run's bench.json; nothing is typed in.
# Only the text below the marker line of docs/ACCURACY.md is rewritten.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
VDBC=${VDBC:-$ROOT/build/tools/vdb_compare}
OUT=${OUT:-/tmp/vdbc_accuracy}
SHARED=${SHARED:-$ROOT/../shared/volumes}
VOLUMES=${VOLUMES:-"hipip headsq headmr cortex_smoke marschner_lobb_41 shared_hipip embryo"}
ALGOS=${ALGOS:-"regular;cellface;texture;texture:value=data;shearwarp;shearwarp:value=data;projection;splat"}
STEPS=${STEPS:-2,1,0.5,0.25,0.125}
REPEATS=${REPEATS:-5}
RES=${RES:-256x256}
THREADS=${THREADS:-0}
NO_DOC=${NO_DOC:-0}
REPORT_ONLY=${REPORT_ONLY:-0}
DOC=$ROOT/docs/ACCURACY.md
IMAGES=$ROOT/docs/images

log() { printf '[accuracy %s] %s\n' "$(date +%H:%M:%S)" "$*" >&2; }
die() { log "error: $*"; exit 2; }

[ -x "$VDBC" ] || die "vdb_compare binary '$VDBC' not found or not executable (build it, or set VDBC)"
command -v python3 >/dev/null 2>&1 || die "python3 not found (it writes the report)"
command -v gnuplot >/dev/null 2>&1 ||
  die "gnuplot not found: the plots need it (Debian: apt-get install gnuplot-nox)"
SHARED=$(cd "$SHARED" 2>/dev/null && pwd) || die "shared volume folder '${SHARED}' not found (set SHARED)"

# Name -> the volume and the options it needs (volumes/README.md, $SHARED/README.md). The
# NRRD and MetaImage headers carry dims, type and spacing; raw files need --raw-*.
volume_args() {
  case "$1" in
    hipip)             echo "$ROOT/volumes/hipip_ironProt_64x64x64_uint8.nhdr" ;;
    headsq)            echo "$ROOT/volumes/headsq_quarter_64x64x93_uint16le.nhdr" ;;
    headmr)            echo "$ROOT/volumes/HeadMRVolume_48x62x42_uint8.mhd" ;;
    cortex_smoke)      echo "$ROOT/volumes/cortex_smoke_fog.vdb" ;;
    marschner_lobb_41) echo "$ROOT/volumes/marschner_lobb_41.vdb" ;;
    shared_hipip)      echo "$SHARED/hipip_ironProt_64x64x64_uint8.raw --raw-dims 64,64,64 --raw-type u8" ;;
    embryo)            echo "$SHARED/embryo_256x256x256_uint8.raw --raw-dims 256,256,256 --raw-type u8" ;;
    *) die "unknown volume '$1' in VOLUMES (known: hipip headsq headmr cortex_smoke marschner_lobb_41 shared_hipip embryo)" ;;
  esac
}

for v in $VOLUMES; do
  read -r -a a <<<"$(volume_args "$v")"
  [ -f "${a[0]}" ] || die "volume '$v': file '${a[0]}' not found"
done

if [ "$REPORT_ONLY" = 1 ]; then
  [ -f "$OUT/context.txt" ] && [ -f "$OUT/volumes.tsv" ] ||
    die "REPORT_ONLY=1: no earlier runs in '$OUT' (context.txt, volumes.tsv)"
  VOLUMES=""
else
  mkdir -p "$OUT"
  rm -f "$OUT/volumes.tsv" "$OUT/context.txt"
fi
T0=$(date +%s)
for v in $VOLUMES; do
  read -r -a a <<<"$(volume_args "$v")"
  dir=$OUT/$v
  rm -rf "$dir"
  mkdir -p "$dir"
  cmd=("$VDBC" bench "${a[@]}" --algos "$ALGOS" --steps "$STEPS" --repeats "$REPEATS"
       --res "$RES" --threads "$THREADS" -o "$dir")
  log "$v: ${cmd[*]}"
  t=$(date +%s.%N)
  if ! "${cmd[@]}" >"$dir/table.txt" 2>"$dir/log.txt"; then
    tail -20 "$dir/log.txt" >&2
    die "volume '$v': vdb_compare bench failed (log: $dir/log.txt)"
  fi
  wall=$(python3 -c "import sys; print('%.1f' % (float(sys.argv[2]) - float(sys.argv[1])))" "$t" "$(date +%s.%N)")
  [ -f "$dir/bench.json" ] || die "volume '$v': no $dir/bench.json"
  [ -f "$dir/bench.png" ] || die "volume '$v': no $dir/bench.png ($(grep -i gnuplot "$dir/log.txt" || true))"
  printf '%s\n' "${cmd[@]}" >"$dir/command.txt" # one argument a line, for the report
  printf '%s\t%s\t%s\n' "$v" "$wall" "${a[0]}" >>"$OUT/volumes.tsv"
  log "$v: done in $wall s"
done
if [ "$REPORT_ONLY" != 1 ]; then
  log "all runs: $(( $(date +%s) - T0 )) s"
  # What the report says about the runs, taken now (REPORT_ONLY=1 reads it back)
  tree=$(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo "not a git checkout")
  if [ -n "$(git -C "$ROOT" status --porcelain -uno 2>/dev/null)" ]; then tree="$tree (with local changes)"; fi
  {
    echo "date=$(date '+%Y-%m-%d %H:%M')"
    echo "seconds=$(( $(date +%s) - T0 ))"
    echo "load=$(cut -d' ' -f1-3 /proc/loadavg)"
    echo "tree=$tree"
    echo "version=$("$VDBC" --version)"
    echo "cpu=$(lscpu | sed -n 's/^Model name:[ \t]*//p' | head -1)"
    echo "cpus=$(nproc)"
    echo "memory=$(awk '/MemTotal/ {printf "%.1f GiB", $2/1048576}' /proc/meminfo)"
    echo "os=$(. /etc/os-release && echo "$PRETTY_NAME")"
    echo "compiler=$(c++ --version | head -1)"
    echo "algos=$ALGOS"
    echo "steps=$STEPS"
    echo "repeats=$REPEATS"
    echo "res=$RES"
    echo "threads=$THREADS"
  } >"$OUT/context.txt"
fi

export ROOT VDBC OUT SHARED ALGOS STEPS REPEATS RES THREADS NO_DOC DOC IMAGES
exec python3 - <<'PYEOF'
import hashlib, json, math, os, shlex, shutil, subprocess, time

ROOT, OUT, SHARED, DOC, IMAGES = (os.environ[k] for k in ("ROOT", "OUT", "SHARED", "DOC", "IMAGES"))
LEVELS = (1e-2, 1e-3)
MARKER = "<!-- generated by bench/run_accuracy.sh"

with open(os.path.join(OUT, "context.txt")) as f:
    CTX = dict(line.rstrip("\n").split("=", 1) for line in f if "=" in line)

def rel(path_or_cmd):
    """Paths as a reader of the repository sees them."""
    s = path_or_cmd.replace(SHARED + "/", "../shared/volumes/").replace(ROOT + "/", "")
    return s.replace(OUT + "/", "$OUT/")

def g(v, prec=3):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return "%.*g" % (prec, v)

def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()

rows = []
with open(os.path.join(OUT, "volumes.tsv")) as f:
    for line in f:
        name, wall, path = line.rstrip("\n").split("\t")
        with open(os.path.join(OUT, name, "bench.json")) as jf:
            j = json.load(jf)
        with open(os.path.join(OUT, name, "command.txt")) as cf:
            args = [rel(a) for a in cf.read().splitlines()]
        # The command as documented: paths relative to the repository, the shared folder as
        # ../shared/volumes, the output folder under $OUT
        cmd = " ".join(a if a.startswith("$OUT/") else shlex.quote(a) for a in args)
        rows.append({"name": name, "wall": float(wall), "path": path, "cmd": cmd, "json": j})

def reach_of(j, algo, level):
    for r in j["reach"]["results"]:
        if r["algorithm"] == algo and abs(r["tolerance"] - level) <= 1e-12 * level:
            return r
    raise KeyError("bench.json has no reach for %s at %g" % (algo, level))

def step_text(r):
    if not r["reached"]:
        return "not reached"
    return "%g" % r["step"] if r["hasStep"] else "its one run"

def ref_short(j):
    """The reference run in a few words: `regular, step 0.0078125` (the canonical spec is above)."""
    ref = j["reference"].replace("run: ", "")
    name = ref.split(":")[0]
    keys = dict(kv.split("=", 1) for kv in ref.split(":", 1)[1].split(",")) if ":" in ref else {}
    return "`%s`, step %s" % (name, keys["step"]) if "step" in keys else "`%s`" % ref

def cheapest(j, level):
    best = None
    for algo in j["specs"]:
        r = reach_of(j, algo, level)
        if r["reached"] and (best is None or r["medianSeconds"] < best["medianSeconds"]):
            best = r
    return best

def cost_text(r):
    """Median time and samples per ray of a reaching run: `0.142 s, 167 samples`."""
    return "%s s, %s samples" % (g(r["medianSeconds"]), g(r["meanSamples"], 3))

def cheapest_text(r):
    if r is None:
        return "none"
    at = (" at step %g" % r["step"]) if r["hasStep"] else ""
    return "`%s`%s: %s" % (r["algorithm"], at, cost_text(r))

def monotone_notes(j):
    """Stepped algorithms whose error does not fall, or whose time does not rise, with the step."""
    notes = []
    for algo in j["specs"]:
        runs = sorted((r for r in j["runs"] if r["algorithm"] == algo and r["step"] is not None),
                      key=lambda r: -r["step"])
        if len(runs) < 2:
            continue
        e = [r["error"]["rms"] for r in runs]
        t = [r["medianSeconds"] for r in runs]
        if any(b > a for a, b in zip(e, e[1:])):
            notes.append("`%s`: the error does not fall monotonically with the step (%s from step %g to %g)"
                         % (algo, " → ".join(g(x) for x in e), runs[0]["step"], runs[-1]["step"]))
        if any(b < a for a, b in zip(t, t[1:])):
            notes.append("`%s`: a finer step was not slower (median s %s)"
                         % (algo, " → ".join(g(x) for x in t)))
    return notes

md = []
md.append(MARKER + ": everything below this line is rewritten -->\n")
md.append("### Results (runs of %s, %s s)\n" % (CTX["date"], CTX["seconds"]))
md.append("Machine: %s, %s CPUs available, %s memory; %s; %s; %s (Release), tree %s. Load average "
          "after the runs: %s (the CPUs are shared with other work; times are medians of %s renders).\n"
          % (CTX["cpu"], CTX["cpus"], CTX["memory"], CTX["os"], CTX["compiler"], CTX["version"],
             CTX["tree"], CTX["load"], CTX["repeats"]))
md.append("Settings for every volume: `--algos \"%s\" --steps %s --repeats %s --res %s --threads %s`; "
          "the bench defaults otherwise (orthographic, view direction (0.3, −0.4, −1), the "
          "`default` TF over the volume's value range, opacity unit one voxel, no early ray "
          "termination, threshold 0.11).\n"
          % (CTX["algos"], CTX["steps"], CTX["repeats"], CTX["res"], CTX["threads"]))

md.append("| volume | reference | fastest to RMS ≤ 1e-2 | fastest to RMS ≤ 1e-3 | bench wall s |")
md.append("|---|---|---|---|---|")
for r in rows:
    j = r["json"]
    md.append("| %s | `%s` | %s | %s | %.0f |" % (r["name"], j["reference"].replace("run: ", ""),
              cheapest_text(cheapest(j, 1e-2)), cheapest_text(cheapest(j, 1e-3)), r["wall"]))
md.append("")

by_name = {r["name"]: r for r in rows}
if "hipip" in by_name and "shared_hipip" in by_name:
    a, b = by_name["hipip"], by_name["shared_hipip"]
    same_bytes = sha256(os.path.join(ROOT, "volumes/hipip_ironProt_64x64x64_uint8.raw")) == sha256(b["path"])
    ea = [x["error"]["rms"] for x in a["json"]["runs"]]
    eb = [x["error"]["rms"] for x in b["json"]["runs"]]
    md.append("`shared_hipip` is %s the shipped hipip (sha256 of the raw bytes), read through `--raw-*` "
              "instead of the NRRD header: its errors are %s those of `hipip` (a check that both "
              "loaders give the same volume; the times differ by measurement noise only).\n"
              % ("byte-identical to" if same_bytes else "NOT byte-identical to",
                 "identical to" if ea == eb else "DIFFERENT from"))

os.makedirs(IMAGES, exist_ok=True)
for r in rows:
    j, name = r["json"], r["name"]
    md.append("#### %s\n" % name)
    md.append("`%s`, %dx%d pixels; reference `%s`. Camera: %s.\n"
              % (rel(r["path"]), j["resolution"][0], j["resolution"][1], j["reference"], j["camera"]))
    md.append("| algorithm | step reaching RMS ≤ 1e-2 | its cost: median time, samples per ray | step reaching RMS ≤ 1e-3 | its cost | RMS at each step, coarse → fine | reference |")
    md.append("|---|---|---|---|---|---|---|")
    for algo in j["specs"]:
        r2, r3 = reach_of(j, algo, 1e-2), reach_of(j, algo, 1e-3)
        runs = [x for x in j["runs"] if x["algorithm"] == algo]
        errs = ", ".join(g(x["error"]["rms"], 2) for x in runs)
        md.append("| `%s` | %s | %s | %s | %s | %s | %s |" % (
            algo, step_text(r2), cost_text(r2) if r2["reached"] else "-",
            step_text(r3), cost_text(r3) if r3["reached"] else "-", errs, ref_short(j)))
    md.append("")
    for n in monotone_notes(j):
        md.append("- " + n)
    md.append("")
    img = "acc_%s.png" % name
    if os.environ["NO_DOC"] != "1":
        shutil.copyfile(os.path.join(OUT, name, "bench.png"), os.path.join(IMAGES, img))
    md.append("![run time against error, %s](images/%s)\n" % (name, img))
    md.append("<details><summary>every run (median / min / max s over %d renders, samples per ray, "
              "RMS, max |d| over RGBA, tau0.volDist RMS in world units)</summary>\n" % j["repeats"])
    md.append("| algorithm | step | median s | min s | max s | samples | RMS | max \\|d\\| | volDist RMS |")
    md.append("|---|---|---|---|---|---|---|---|---|")
    for x in j["runs"]:
        e = x["error"]
        md.append("| `%s` | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            x["algorithm"], g(x["step"]), g(x["medianSeconds"]), g(x["minSeconds"]),
            g(x["maxSeconds"]), g(x["meanSamples"], 4), g(e["rms"]), g(e["maxAbs"]),
            g(e["volDistRms"])))
    md.append("\n</details>\n")
    md.append("```\n%s\n```\n" % r["cmd"])

md.append("The whole page: `bash bench/run_accuracy.sh` (`VDBC=...` for another binary; the outputs "
          "of each run, bench.csv, bench.json, bench.png and the gnuplot script, are kept in `$OUT/<volume>/`).\n")

text = "\n".join(md).rstrip() + "\n"
if os.environ["NO_DOC"] == "1":
    print(text)
else:
    with open(DOC) as f:
        doc = f.read()
    if MARKER not in doc:
        raise SystemExit("%s has no marker line '%s ...': add it where the generated part starts" % (DOC, MARKER))
    intro = doc.split(MARKER)[0]
    with open(DOC + ".tmp", "w") as f:
        f.write(intro.rstrip() + "\n\n" + text)
    os.replace(DOC + ".tmp", DOC)
    print("wrote %s and %d plots in %s" % (DOC, len(rows), IMAGES))

# The same reach, one table per level, into the block of docs/BENCHMARKS.md between its two
# run_accuracy.sh markers (above run_benchmarks.sh's own generated part, which keeps it)
BEGIN, END = "<!-- begin run_accuracy.sh reach -->", "<!-- end run_accuracy.sh reach -->"
bm = os.path.join(ROOT, "docs", "BENCHMARKS.md")
algos = rows[0]["json"]["specs"] if rows else []
block = [BEGIN, "",
         "*Generated by `bench/run_accuracy.sh` (runs of %s, tree %s; details, settings and plots in "
         "[ACCURACY.md](ACCURACY.md#run-time-against-error-on-real-volumes)).* Per algorithm and "
         "volume: the coarsest step of 2, 1, 0.5, 0.25, 0.125 voxels whose RGBA RMS against the "
         "reference (regular at 1/128 voxel) is at or below the level, and that run's median ray-loop "
         "time and samples per ray at 256²; \"one run\": an algorithm without a step.\n"
         % (CTX["date"], CTX["tree"])]
for level in (1e-2, 1e-3):
    block.append("| RMS ≤ %g | %s |" % (level, " | ".join(r["name"] for r in rows)))
    block.append("|---|" + "---|" * len(rows))
    for algo in algos:
        cells = []
        for r in rows:
            x = reach_of(r["json"], algo, level)
            if not x["reached"]:
                cells.append("-")
            else:
                cells.append("%s: %s s, %s" % ("%g" % x["step"] if x["hasStep"] else "one run",
                                              g(x["medianSeconds"], 2), g(x["meanSamples"], 3)))
        block.append("| `%s` | %s |" % (algo, " | ".join(cells)))
    block.append("")
block.append(END)
if os.environ["NO_DOC"] != "1" and os.path.exists(bm):
    with open(bm) as f:
        doc = f.read()
    if BEGIN in doc and END in doc:
        doc = doc.split(BEGIN)[0] + "\n".join(block) + doc.split(END, 1)[1]
        with open(bm + ".tmp", "w") as f:
            f.write(doc)
        os.replace(bm + ".tmp", bm)
        print("wrote the reach tables into %s" % bm)
    else:
        print("%s has no %s ... %s block: reach tables not written there" % (bm, BEGIN, END))
for r in rows:
    j = r["json"]
    print("%-18s 1e-2: %-45s 1e-3: %s" % (r["name"], cheapest_text(cheapest(j, 1e-2)), cheapest_text(cheapest(j, 1e-3))))
PYEOF
