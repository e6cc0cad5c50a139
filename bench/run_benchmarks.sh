#!/usr/bin/env bash
# Benchmark harness of issue 5 (speed targets), measuring the CURRENT vdb_compare.
#
#   bash bench/run_benchmarks.sh            install what is missing, build, run every target,
#                                           write docs/BENCHMARKS.md and docs/images/bench_*.png
#
# Environment: RUNS (default 5, the runs per ratio), BUILD (default build-bench), WORK (scratch
# folder, default /tmp/vdbc_bench), THREADS (default: nproc), TARGETS (default "1 2 3 4 5 6 7 8 9 10"; 8: thread scaling, 9: per-sample kernels, 10: NanoVDB against the tree and copy paths),
# NO_INSTALL=1 (never call apt-get), NO_BUILD=1 (use the binaries already in BUILD).
#
# Every target is a ratio of two commands measured side by side: the commands alternate run by
# run (their order flips every run), and the ratio is taken per run, then min/median/max over the
# runs. Other work on the machine makes single timings noisy; the paired ratio is what is stable.
#
# Only the text below the marker line of docs/BENCHMARKS.md is rewritten: the hand-written intro
# above it is kept.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
BUILD=${BUILD:-$ROOT/build-bench}
WORK=${WORK:-/tmp/vdbc_bench}
RUNS=${RUNS:-5}
THREADS=${THREADS:-$(nproc)}
TARGETS=${TARGETS:-"1 2 3 4 5 6 7 8 9 10"}
PY=/usr/bin/python3 # Debian's python3, the one python3-vtk9 installs into

log() { printf '[bench %s] %s\n' "$(date +%H:%M:%S)" "$*" >&2; }

# ---------------------------------------------------------------------------------------------
# 1. Packages (Debian): only what is missing
need=()
command -v vdb_render >/dev/null 2>&1 || need+=(libopenvdb-tools)
"$PY" -c "import vtk" >/dev/null 2>&1 || need+=(python3-vtk9)
command -v xvfb-run >/dev/null 2>&1 || need+=(xvfb xauth)
[ -x /usr/bin/time ] || need+=(time)
command -v oiiotool >/dev/null 2>&1 || need+=(openimageio-tools)
dpkg -s libbenchmark-dev >/dev/null 2>&1 || need+=(libbenchmark-dev)
dpkg -s libnanovdb-dev >/dev/null 2>&1 || need+=(libnanovdb-dev)
if [ ${#need[@]} -gt 0 ]; then
  if [ "${NO_INSTALL:-0}" = 1 ]; then
    log "missing packages: ${need[*]} (NO_INSTALL=1): install them first"; exit 2
  fi
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
  log "installing ${need[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need[@]}"
fi

# ---------------------------------------------------------------------------------------------
mkdir -p "$WORK"

# ---------------------------------------------------------------------------------------------
# 2. Build (Release, the benchmark helpers included). Others may be editing the library: one
# retry after a minute.
if [ "${NO_BUILD:-0}" != 1 ]; then
  build() {
    cmake -S "$ROOT" -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DVDBC_BUILD_TESTS=OFF \
          -DVDBC_BUILD_BENCH=ON >/dev/null &&
    cmake --build "$BUILD" -j"$(nproc)" --target vdb_compare raw_to_vdb dense_loop make_blobs vdbc_kernels vdbc_backends
  }
  log "building in $BUILD"
  if ! build >"$WORK/build.log" 2>&1; then
    log "build failed (a concurrent edit?); retrying in 60 s"; sleep 60
    build >"$WORK/build.log" 2>&1 || { tail -30 "$WORK/build.log"; exit 4; }
  fi
fi

# ---------------------------------------------------------------------------------------------
# 3. The measurements and the report
export ROOT BUILD WORK RUNS THREADS TARGETS
exec "$PY" - <<'PYEOF'
import json, math, os, platform, re, shlex, statistics, subprocess, sys, time

ROOT, BUILD, WORK = os.environ["ROOT"], os.environ["BUILD"], os.environ["WORK"]
RUNS, THREADS = int(os.environ["RUNS"]), int(os.environ["THREADS"])
TARGETS = set(os.environ["TARGETS"].split())
VC = os.path.join(BUILD, "tools", "vdb_compare")
BENCH = os.path.join(BUILD, "bench")
RAW2VDB, DENSE, BLOBS = (os.path.join(BENCH, n) for n in ("raw_to_vdb", "dense_loop", "make_blobs"))
VTKPY = os.path.join(ROOT, "bench", "vtk_fixedpoint.py")
IMAGES = os.path.join(ROOT, "docs", "images")
EMBRYO_RAW = "/work/shared/volumes/embryo_256x256x256_uint8.raw"
CORTEX = os.path.join(ROOT, "volumes", "cortex_smoke_fog.vdb")
RAW256 = ["--raw-dims", "256,256,256", "--raw-type", "u8"]
SIGMA = 0.1  # extinction per voxel at the top of the value range (see the TF below)
T_START = time.time()

def log(msg):
    print("[bench %s] %s" % (time.strftime("%H:%M:%S"), msg), file=sys.stderr, flush=True)

def run(cmd, env=None, check=True):
    """Run a command; return (wall seconds, stdout, stderr)."""
    e = dict(os.environ)
    if env:
        e.update(env)
    t = time.perf_counter()
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=e,
                       stdin=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    if check and p.returncode != 0:
        raise RuntimeError("command failed (%d): %s\n%s" % (p.returncode, shlex.join(cmd), p.stderr[-2000:]))
    return wall, p.stdout, p.stderr

def kv(text):
    out = {}
    for line in text.splitlines():
        if "=" in line:
            k, v = line.split("=", 1)
            out[k.strip()] = v.strip()
    return out

def mmm(xs):
    return (min(xs), statistics.median(xs), max(xs))

def fmt3(xs, unit="", prec=3):
    lo, med, hi = mmm(xs)
    f = "%%.%dg" % prec
    return ("%s / **%s** / %s%s" % (f % lo, f % med, f % hi, unit))

def cmdline(cmd, env=None):
    pre = "".join("%s=%s " % (k, v) for k, v in (env or {}).items())
    return (pre + shlex.join(cmd)).replace(BUILD + "/", "build-bench/").replace(ROOT + "/", "").replace(WORK + "/", "$WORK/")

def summary(outdir):
    with open(os.path.join(outdir, "summary.json")) as f:
        return json.load(f)

def camera_of(s):
    """Orthographic camera vdb_compare resolved (auto framing, square image): eye, centre, halfWidth."""
    lo, hi = s["sides"]["A"]["volume"]["worldBBox"]
    c = [(a + b) / 2 for a, b in zip(lo, hi)]
    r = 0.5 * math.sqrt(sum((b - a) ** 2 for a, b in zip(lo, hi)))
    cam = s["effective"]["camera"]  # an object (docs/summary.schema.json)
    hw = float(cam["halfWidth"])
    fwd = [float(x) for x in cam["forward"]]
    assert abs(hw - r) < 1e-9 * max(1.0, r), (hw, r)
    eye = [ci - fi * r for ci, fi in zip(c, fwd)]
    return eye, c, hw

def vec(v):
    return ",".join(repr(float(x)) for x in v)

def oiio_diff(a_args, b_args):
    """Mean and max |difference| between two images, through oiiotool --diff."""
    _, out, err = run(["oiiotool"] + a_args + b_args + ["--diff"], check=False)
    text = out + err
    mean = re.search(r"Mean error = ([0-9.eE+-]+)", text)
    mx = re.search(r"Max error\s*=\s*([0-9.eE+-]+)", text)
    return (float(mean.group(1)) if mean else float("nan"), float(mx.group(1)) if mx else 0.0)

def side_by_side(pngs, out):
    run(["oiiotool"] + pngs + ["--mosaic:pad=8", "%dx1" % len(pngs), "-o", out])

def exr_to_png(exr, chans, png):
    run(["oiiotool", exr, "--ch", chans, "-d", "uint8", "-o", png])

def vdbc_render(vol, out, extra, res=512, algo="regular:step=1", threads=None, raw=None):
    cmd = [VC, "render", vol] + (raw or []) + ["--algo", algo, "-o", out, "--no-previews", "-q",
           "--timings", "--res", "%dx%d" % (res, res), "--tf", TF,
           "--threads", str(THREADS if threads is None else threads)] + extra
    return cmd

RESULTS = []  # one dict per target: title, target, rows, notes, commands, images

# ------------------------------------------------------------------------------------------
# Scenes
log("preparing scenes in " + WORK)
TF = os.path.join(WORK, "bench_tf.txt")
with open(TF, "w") as f:
    f.write("# vdb_compare benchmark TF: white emission, opacity per voxel 1 - exp(-%g u)\n" % SIGMA)
    f.write("# (the emission-absorption of vdb_render with scattering %g, absorption 0, light 1)\n" % SIGMA)
    for k in range(9):
        u = k / 8
        f.write("%.6g 1 1 1 %.9f\n" % (u, 1 - math.exp(-SIGMA * u)))

DENSE_RAW = os.path.join(WORK, "dense_256x256x256_u8.raw")
DENSE_VDB = os.path.join(WORK, "dense256.vdb")
EMBRYO_VDB = os.path.join(WORK, "embryo.vdb")
BLOBS_VDB = os.path.join(WORK, "blobs1024.vdb")
info = {}
run([BLOBS, "--dense", DENSE_RAW])  # deterministic, ~1 s: always regenerated
_, o, _ = run([RAW2VDB, DENSE_RAW, DENSE_VDB, "--normalize"] + RAW256); info["dense"] = kv(o)
_, o, _ = run([RAW2VDB, EMBRYO_RAW, EMBRYO_VDB, "--normalize"] + RAW256); info["embryo"] = kv(o)
_, o, _ = run([RAW2VDB, CORTEX, "--info"]); info["cortex"] = kv(o)
_, o, _ = run([BLOBS, BLOBS_VDB]); info["blobs"] = kv(o)

def new_target(num, title, target):
    t = {"num": num, "title": title, "target": target, "header": None, "rows": [], "notes": [],
         "commands": [], "images": []}
    RESULTS.append(t)
    return t

def add_row(T, case, row):
    T["rows"].append(row)
    T.setdefault("cases", []).append(case)

def pass_fail(ok):
    return "**PASS**" if ok else "**FAIL**"

# ------------------------------------------------------------------------------------------
# Target 1: vdb_render
def target_1():
    T = new_target(1, "vdb_render (OpenVDB's renderer) against `vdb_compare render`",
                   "vdb_compare >= 10x faster per frame: vdb_render's own ray-tracing time against "
                   "vdb_compare's `timings.renderA` (the whole-process wall ratio is reported beside it)")
    T["header"] = ("| scene | res | rays x samples/ray (vdb_compare) | vdb_render render s | vdb_compare renderA s "
                   "(all metrics / image only) | render ratio, all metrics | wall ratio, all metrics "
                   "| render ratio, image only | wall ratio, image only | image: mean / max abs dRGB | result |")
    scenes = [("dense", "dense 256^3 (every voxel active)", DENSE_VDB),
              ("embryo", "embryo 256^3 (12.6 % non-zero)", EMBRYO_VDB),
              ("cortex", "cortex_smoke_fog (real sparse VDB)", CORTEX)]
    for key, label, vol in scenes:
        for res in (512, 1024):
            log("target 1: %s %d^2" % (key, res))
            out = os.path.join(WORK, "t1_%s_%d" % (key, res))
            exr = out + "_vdb_render.exr"
            vr_env = {"OPENVDB_DISABLE_DELAYED_LOAD": "1"}
            vc_cmd = vdbc_render(vol, out, [], res=res)
            out_i = out + "_image"
            # Image only: R G B A into one uncompressed EXR, what vdb_render computes and
            # writes with -compression none (and summary.json, which holds the timings)
            vi_cmd = vdbc_render(vol, out_i, ["--metrics", "image", "--exr-compression", "none",
                                              "--no-vdb"], res=res)
            vc_r, vc_w, vr_r, vr_w, vi_r, vi_w = [], [], [], [], [], []
            vr_cmd = None
            for i in range(RUNS):
                order = ("vc", "vi", "vr") if (i % 2 == 0 or vr_cmd is None) else ("vr", "vi", "vc")
                for who in order:
                    if who == "vi":
                        w, _, _ = run(vi_cmd)
                        vi_w.append(w); vi_r.append(summary(out_i)["timings"]["renderA"])
                    elif who == "vc":
                        w, _, _ = run(vc_cmd)
                        s = summary(out)
                        vc_w.append(w); vc_r.append(s["timings"]["renderA"])
                        if vr_cmd is None:
                            eye, centre, hw = camera_of(s)
                            lo, hi = s["effective"]["range"]
                            assert lo == 0.0, "the value range must start at the background 0"
                            sc = SIGMA / (hi - lo)  # density d -> u = d / hi: extinction per voxel
                            samples = s["sides"]["A"]["metrics"]["nSamples"]["mean"]
                            vr_cmd = ["vdb_render", vol, exr, "-camera", "ortho", "-frame", repr(2 * hw),
                                      "-translate", vec(eye), "-lookat", vec(centre), "-up", "0,1,0",
                                      "-res", "%dx%d" % (res, res), "-step", "1", "-shadowstep", "1e30",
                                      "-scatter", vec([sc] * 3), "-absorb", "0,0,0",
                                      "-light", "0.3,0.3,0,1,1,1", "-cutoff", "0.0003",
                                      "-cpus", str(THREADS), "-compression", "none", "-v"]
                    else:
                        w, o, _ = run(vr_cmd, env=vr_env)
                        m = re.search(r"ray-tracing.*?\n.*?completed in ([0-9.eE+-]+) sec", o)
                        vr_w.append(w); vr_r.append(float(m.group(1)))
            rr = [a / b for a, b in zip(vr_r, vc_r)]
            wr = [a / b for a, b in zip(vr_w, vc_w)]
            ri = [a / b for a, b in zip(vr_r, vi_r)]
            wi = [a / b for a, b in zip(vr_w, vi_w)]
            mean_d, max_d = oiio_diff([os.path.join(out, "render.exr"), "--ch", "R=A.R,G=A.G,B=A.B"],
                                      [exr, "--ch", "R,G,B"])
            # The same work as vdb_render (one image): judged on the image-only run, per frame
            # (docs/BENCHMARKS.md, "How target 1 is judged")
            ok = statistics.median(ri) >= 10
            add_row(T, "%s %d^2" % (key, res), "| %s | %d^2 | %d^2 x %.1f | %s | %s / %s | %s | %s | %s | %s | %.4f / %.3f | %s |" % (
                label, res, res, samples, "%.3g" % statistics.median(vr_r), "%.3g" % statistics.median(vc_r),
                "%.3g" % statistics.median(vi_r), fmt3(rr, "x"), fmt3(wr, "x"), fmt3(ri, "x"), fmt3(wi, "x"),
                mean_d, max_d, pass_fail(ok)))
            if res == 512:
                a, b = os.path.join(WORK, "t1_%s_vc.png" % key), os.path.join(WORK, "t1_%s_vr.png" % key)
                exr_to_png(os.path.join(out, "render.exr"), "R=A.R,G=A.G,B=A.B", a)
                exr_to_png(exr, "R,G,B", b)
                img = "bench_vdb_render_%s.png" % key
                side_by_side([a, b], os.path.join(IMAGES, img))
                T["images"].append((img, "%s, 512^2: vdb_compare (left), vdb_render (right)" % label))
            if key == "cortex" and res == 512:
                T["commands"] += [cmdline(vc_cmd), cmdline(vi_cmd), cmdline(vr_cmd, vr_env)]
    # The start-up both processes pay before their first line of work: the dynamic linking of
    # libopenvdb (docs/BENCHMARKS.md, "How target 1 is judged"), alternating, 21 runs each
    vr_up, vc_up = [], []
    for i in range(21):
        for who in (("vr", "vc") if i % 2 == 0 else ("vc", "vr")):
            if who == "vr":
                vr_up.append(run(["vdb_render", "-version"])[0])
            else:
                vc_up.append(run([VC, "--version"])[0])
    T["notes"].append("Start-up (median of 21 alternating runs): `vdb_render -version` %.1f ms, "
                      "`vdb_compare --version` %.1f ms: the dynamic linking of libopenvdb, which both "
                      "processes pay before any work and which bounds the wall ratio of a small frame."
                      % (1000 * statistics.median(vr_up), 1000 * statistics.median(vc_up)))
    T["notes"].append("render ratio = vdb_render's own ray-tracing time (its `-v` line) / vdb_compare's "
                      "`timings.renderA`; wall ratio = whole process against whole process (vdb_render: "
                      "read, trace, write a .exr; vdb_compare: load, render, statistics, render.exr, "
                      "metrics.vdb, summary.json). \"all metrics\" is the default `render` (13 channels, "
                      "render.exr ZIP-compressed, metrics.vdb); \"image only\" is `--metrics image "
                      "--exr-compression none --no-vdb` (R G B A into one uncompressed render.exr, and "
                      "summary.json: the work and the file of vdb_render with `-compression none`); "
                      "PASS/FAIL is judged on the image-only run's render ratio (the per-frame figure); both runs and both ratios are shown. The three commands alternate, "
                      "their order reversed every other run. Threads: %d on both sides." % THREADS)

# ------------------------------------------------------------------------------------------
# Target 2: VTK fixed-point ray caster
def target_2():
    T = new_target(2, "VTK `vtkFixedPointVolumeRayCastMapper` against `vdb_compare render`",
                   "vdb_compare faster (ratio VTK / vdb_compare > 1) at 512^2, step 1 and 0.5, 1 thread and all threads")
    T["header"] = ("| scene | step | threads | VTK s/frame | vdb_compare renderA s (all metrics / image only) "
                   "| VTK / vdb_compare, all metrics | VTK / vdb_compare, image only min / **median** / max "
                   "| image: mean / max abs dRGB (8 bit) | result |")
    out = os.path.join(WORK, "t2")
    out_i = os.path.join(WORK, "t2_image")
    png_vtk = os.path.join(WORK, "t2_vtk.png")
    for step in ("1", "0.5"):
        for thr in (1, THREADS):
            log("target 2: step %s, %d thread(s)" % (step, thr))
            vc_cmd = vdbc_render(DENSE_RAW, out, [], algo="regular:step=" + step, threads=thr, raw=RAW256)
            vi_cmd = vdbc_render(DENSE_RAW, out_i, ["--metrics", "image"], algo="regular:step=" + step,
                                 threads=thr, raw=RAW256)
            vt_cmd = None
            vc_r, vi_r, vt_r = [], [], []
            for i in range(RUNS):
                order = ("vc", "vi", "vt") if (i % 2 == 0 or vt_cmd is None) else ("vt", "vi", "vc")
                for who in order:
                    if who == "vi":
                        run(vi_cmd)
                        vi_r.append(summary(out_i)["timings"]["renderA"])
                    elif who == "vc":
                        run(vc_cmd)
                        s = summary(out)
                        vc_r.append(s["timings"]["renderA"])
                        if vt_cmd is None:
                            eye, centre, hw = camera_of(s)
                            lo, hi = s["effective"]["range"]
                            vt_cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x1280x24", "/usr/bin/python3", VTKPY,
                                      DENSE_RAW, "--dims", "256,256,256", "--type", "u8", "--range", vec([lo, hi]),
                                      "--tf", TF, "--eye", vec(eye), "--lookat", vec(centre),
                                      "--half-width", repr(hw), "--res", "512", "--step", step,
                                      "--threads", str(thr), "--frames", "3", "--png", png_vtk]
                    else:
                        _, o, _ = run(vt_cmd)
                        vt_r.append(float(kv(o)["frame_seconds_median"]))
            ratio = [a / b for a, b in zip(vt_r, vc_r)]
            ratio_i = [a / b for a, b in zip(vt_r, vi_r)]
            a = os.path.join(WORK, "t2_vc.png")
            exr_to_png(os.path.join(out, "render.exr"), "R=A.R,G=A.G,B=A.B", a)
            mean_d, max_d = oiio_diff([a], [png_vtk])
            ok = statistics.median(ratio_i) > 1
            add_row(T, "dense 256^3, step %s, %d thread(s)" % (step, thr),
                    "| dense 256^3 | %s | %d | %.3g | %.3g / %.3g | %.3gx | %s | %.4f / %.3f | %s |" % (
                step, thr, statistics.median(vt_r), statistics.median(vc_r), statistics.median(vi_r),
                statistics.median(ratio), fmt3(ratio_i, "x"), mean_d, max_d, pass_fail(ok)))
            if step == "1" and thr == 1:
                T["commands"] += [cmdline(vc_cmd), cmdline(vi_cmd), cmdline(vt_cmd)]
                img = "bench_vtk_dense.png"
                side_by_side([a, png_vtk], os.path.join(IMAGES, img))
                T["images"].append((img, "dense 256^3, 512^2, step 1: vdb_compare (left), VTK fixed-point (right)"))
    T["notes"].append("VTK time = median of the frames after the first of one process (`--frames 3`); "
                      "vdb_compare time = `timings.renderA` of the same frame. \"all metrics\" is the default "
                      "`render` (13 channels), \"image only\" `--metrics image` (R G B A: what VTK computes); "
                      "PASS/FAIL is judged on the image-only run, as in target 1. The three commands alternate, "
                      "their order reversed every other run.")

# ------------------------------------------------------------------------------------------
# Target 3: the dense-array limit loop
def target_3():
    T = new_target(3, "`bench/dense_loop` (hand-written dense-array limit) against `vdb_compare render --algo regular`",
                   "vdb_compare <= 1.5x the limit on the dense volume; faster than it (< 1x) on embryo and the sparse scene")
    T["header"] = ("| scene | samples/ray | dense_loop s | vdb_compare renderA s (all metrics / image only) "
                   "| vdb_compare / dense_loop, all metrics | vdb_compare / dense_loop, image only min / **median** / max "
                   "| max abs dA (dense_loop vs render.exr) | target | result |")
    cases = [("dense 256^3", DENSE_RAW, RAW256, 1.5), ("embryo 256^3", EMBRYO_RAW, RAW256, 1.0),
             ("cortex_smoke_fog (sparse)", CORTEX, [], 1.0)]
    step = "1"
    for label, vol, raw, limit in cases:
        log("target 3: " + label)
        out = os.path.join(WORK, "t3")
        out_i = os.path.join(WORK, "t3_image")
        vc_cmd = vdbc_render(vol, out, [], algo="regular:step=" + step, raw=raw)
        vi_cmd = vdbc_render(vol, out_i, ["--metrics", "image"], algo="regular:step=" + step, raw=raw)
        dl_cmd = [DENSE, vol] + raw + ["--step", step, "--tf", TF, "--res", "512x512", "--threads", str(THREADS),
                                       "--check", os.path.join(out_i, "render.exr")]
        vc_r, vi_r, dl_r, dA = [], [], [], []
        for i in range(RUNS):
            for who in (("vc", "vi", "dl") if i % 2 == 0 else ("dl", "vi", "vc")):
                if who == "vi":
                    run(vi_cmd)
                    vi_r.append(summary(out_i)["timings"]["renderA"])
                elif who == "vc":
                    run(vc_cmd)
                    s = summary(out)
                    vc_r.append(s["timings"]["renderA"])
                    samples = s["sides"]["A"]["metrics"]["nSamples"]["mean"]
                else:
                    _, o, _ = run(dl_cmd)
                    d = kv(o)
                    dl_r.append(float(d["render_seconds"])); dA.append(float(d["max_abs_dA"]))
        ratio = [a / b for a, b in zip(vc_r, dl_r)]
        ratio_i = [a / b for a, b in zip(vi_r, dl_r)]
        ok = statistics.median(ratio_i) <= limit if limit > 1 else statistics.median(ratio_i) < 1
        add_row(T, label, "| %s | %.1f | %.3g | %.3g / %.3g | %.3gx | %s | %.3g | %s | %s |" % (
            label, samples, statistics.median(dl_r), statistics.median(vc_r), statistics.median(vi_r),
            statistics.median(ratio), fmt3(ratio_i, "x"), max(dA),
            ("<= %.1fx" % limit) if limit > 1 else "< 1x", pass_fail(ok)))
        if label.startswith("dense"):
            T["commands"] += [cmdline(vc_cmd), cmdline(vi_cmd), cmdline(dl_cmd)]
    T["notes"].append("512^2, step %s, %d threads, orthographic view along -z. dense_loop's time is its render "
                      "loop only (after loading and the dense copy), vdb_compare's is `timings.renderA`. "
                      "dense_loop computes the image alone, so PASS/FAIL is judged on `--metrics image` (the same "
                      "work); the default run with every metric is shown beside it. "
                      "max abs dA = 0 means the two images are identical bit for bit: the comparison is fair."
                      % (step, THREADS))

# ------------------------------------------------------------------------------------------
# Target 4: empty-space skipping on a sparse blob scene
def target_4():
    log("target 4: skipping (blobs, embryo with a TF transparent below 30 %)")
    T = new_target(4, "Empty-space skipping: Gaussian blobs filling %.2f %% of a 1024^3 box; embryo"
                   % (100 * float(info["blobs"]["activeFraction"])),
                   "blobs: skipping >= 20x faster than `--no-skip`, identical output; embryo with a TF transparent "
                   "below 30 % of the range: the same ratio reported")
    tf30 = os.path.join(WORK, "bench_tf_30.txt")
    with open(tf30, "w") as f:
        f.write("# transparent below 30 % of the value range, then the opacity of bench_tf.txt\n"
                "0 1 1 1 0\n0.3 1 1 1 0\n0.3001 1 1 1 0.0285\n1 1 1 1 0.0952\n")
    T["header"] = ("| scene | samples/ray | vdb_compare renderA s | `--no-skip` renderA s | no-skip / skip min / **median** / max "
                   "| outputs identical | target | result |")
    NORANGE = ["--metrics", "image,samples,span,tau"]
    for name, vol, raw, extra, target, mextra in (
            ("blobs 1024^3 box, 512^2, step 1", BLOBS_VDB, None, [], 20.0, []),
            ("embryo 256^3, TF transparent below 30 %, 512^2, step 1", EMBRYO_RAW, RAW256, ["--tf", tf30], None, []),
            ("embryo 256^3, TF transparent below 30 %, `--metrics image,samples,span,tau`, 512^2, step 1",
             EMBRYO_RAW, RAW256, ["--tf", tf30], None, NORANGE)):
        out_s, out_n = os.path.join(WORK, "t4_skip"), os.path.join(WORK, "t4_noskip")
        def with_tf(c):  # the scene's transfer function in place of bench_tf.txt
            return [extra[1] if x == TF and extra else x for x in c]
        cmd = with_tf(vdbc_render(vol, out_s, mextra, raw=raw))
        cmd_ns = with_tf(vdbc_render(vol, out_n, mextra + ["--no-skip"], raw=raw))
        t_skip, t_noskip = [], []
        for i in range(RUNS):
            seq = [("s", cmd, out_s), ("n", cmd_ns, out_n)]
            for who, c, o in (seq if i % 2 == 0 else seq[::-1]):
                run(c)
                s = summary(o)
                (t_skip if who == "s" else t_noskip).append(s["timings"]["renderA"])
                if who == "s":
                    samples = s["sides"]["A"]["metrics"]["nSamples"]["mean"]
        with open(os.path.join(out_s, "render.exr"), "rb") as f1, open(os.path.join(out_n, "render.exr"), "rb") as f2:
            same = f1.read() == f2.read()
        ratio = [a / b for a, b in zip(t_noskip, t_skip)]
        verdict = pass_fail(statistics.median(ratio) >= target and same) if target else "(reported)"
        add_row(T, name.split(",")[0], "| %s | %.1f | %s | %s | %s | %s | %s | %s |" % (
            name, samples, fmt3(t_skip, " s"), fmt3(t_noskip, " s"), fmt3(ratio, "x"),
            "yes (render.exr byte for byte)" if same else "**NO**", (">= %gx" % target) if target else "-", verdict))
        T["commands"].append(cmdline(cmd))
        if vol == BLOBS_VDB:
            exr_to_png(os.path.join(out_s, "render.exr"), "R=A.R,G=A.G,B=A.B", os.path.join(IMAGES, "bench_blobs.png"))
    T["commands"].insert(0, cmdline([BLOBS, BLOBS_VDB]))
    T["images"].append(("bench_blobs.png", "the blob scene, 512^2, vdb_compare"))
    T["notes"].append("`make_blobs`: 400 blobs, sigma 3..9 voxels, cut at 3 sigma, deterministic (mt19937_64, seed 1); "
                      "%s active voxels, active bbox %s, grid memory %.1f MB. Each `--no-skip` run is the same command "
                      "with `--no-skip` added; \"outputs identical\" compares the two `render.exr` files byte for byte "
                      "(every channel: image and metrics). `bench_tf_30.txt` (written by the script) is transparent up "
                      "to 30 %% of the value range. With every metric (the default), vdb_compare skips only where the "
                      "voxels are 0: the per-ray minValue/maxValue are over every sample, so samples whose value the "
                      "TF makes transparent must still be read. Without the `range` group (`--metrics "
                      "image,samples,span,tau`) it also skips the spans whose voxels all lie in the TF's transparent "
                      "interval (docs/METRICS.md): the third row." % (info["blobs"]["activeVoxels"], info["blobs"]["bbox"], float(info["blobs"]["memUsage"]) / 1e6))

# ------------------------------------------------------------------------------------------
# Targets 5 and 7: compare against render; load time
LOADS = []
def target_5():
    log("target 5: compare vs render (embryo)")
    T = new_target(5, "`compare` with two algorithms against `render` of each side (embryo, 512^2)",
                   "compare <= 2.2x one render of the slower side; render with metrics <= 1.15x the image alone")
    out_c, out_r, out_f, out_i = (os.path.join(WORK, n) for n in ("t5_compare", "t5_regular", "t5_cellface",
                                                                  "t5_regular_image"))
    base = [EMBRYO_RAW] + RAW256 + ["--no-previews", "-q", "--timings", "--res", "512x512", "--tf", TF,
                                     "--threads", str(THREADS)]
    c_cmd = [VC, "compare"] + base + ["--a", "regular", "--b", "cellface", "-o", out_c]
    r_cmd = [VC, "render"] + base + ["--algo", "regular", "-o", out_r]
    f_cmd = [VC, "render"] + base + ["--algo", "cellface", "-o", out_f]
    i_cmd = [VC, "render"] + base + ["--algo", "regular", "--metrics", "image", "-o", out_i]
    W = {"c": [], "r": [], "f": [], "i": []}; TT = {"c": [], "r": [], "f": [], "i": []}
    RA = {"c": [], "r": [], "f": [], "i": []}
    for i in range(RUNS):
        seq = [("c", c_cmd, out_c), ("r", r_cmd, out_r), ("f", f_cmd, out_f), ("i", i_cmd, out_i)]
        for who, c, o in (seq if i % 2 == 0 else seq[::-1]):
            w, _, _ = run(c)
            s = summary(o)
            W[who].append(w); TT[who].append(s["timings"]["total"]); RA[who].append(s["timings"].get("renderA", s["timings"]["render"]))
            LOADS.append(s["timings"]["load"])
    wall_ratio = [c / max(r, f) for c, r, f in zip(W["c"], W["r"], W["f"])]
    tot_ratio = [c / max(r, f) for c, r, f in zip(TT["c"], TT["r"], TT["f"])]
    # Render with every metric against the image alone (--metrics image), the same regular render
    img_ra = [r / i for r, i in zip(RA["r"], RA["i"])]
    img_tot = [r / i for r, i in zip(TT["r"], TT["i"])]
    T["header"] = "| measure | compare | render regular | render cellface | ratio min / **median** / max | target | result |"
    add_row(T, "compare / slower render, wall", "| whole-process wall s | %.3g | %.3g | %.3g | %s | <= 2.2x | %s |" % (
        statistics.median(W["c"]), statistics.median(W["r"]), statistics.median(W["f"]), fmt3(wall_ratio, "x"),
        pass_fail(statistics.median(wall_ratio) <= 2.2)))
    add_row(T, "compare / slower render, timings.total", "| `timings.total` s | %.3g | %.3g | %.3g | %s | <= 2.2x | %s |" % (
        statistics.median(TT["c"]), statistics.median(TT["r"]), statistics.median(TT["f"]), fmt3(tot_ratio, "x"),
        pass_fail(statistics.median(tot_ratio) <= 2.2)))
    add_row(T, "render with metrics / image alone, timings.renderA", "| render regular, all metrics / `--metrics image`: `timings.renderA` s | - | %.3g / %.3g | - | %s | <= 1.15x | %s |" % (
        statistics.median(RA["r"]), statistics.median(RA["i"]), fmt3(img_ra, "x"),
        pass_fail(statistics.median(img_ra) <= 1.15)))
    add_row(T, "render with metrics / image alone, timings.total", "| render regular, all metrics / `--metrics image`: `timings.total` s | - | %.3g / %.3g | - | %s | <= 1.15x | %s |" % (
        statistics.median(TT["r"]), statistics.median(TT["i"]), fmt3(img_tot, "x"),
        pass_fail(statistics.median(img_tot) <= 1.15)))
    T["commands"] += [cmdline(c_cmd), cmdline(r_cmd), cmdline(f_cmd), cmdline(i_cmd)]
    T["notes"].append("The compare ratio is compare / max(render regular, render cellface), per run. \"Render with "
                      "metrics / image alone\" is `render --algo regular` with the default metrics (all 13 channels) "
                      "against the same command with `--metrics image` (R G B A only: no per-ray min/max, no "
                      "thresholds, 4 channels written), per run; the four commands alternate, forward on even runs "
                      "and reversed on odd runs. Default specs: `regular` is step 0.5.")

# ------------------------------------------------------------------------------------------
# Target 6: peak memory of compare at 1024^2
def target_6():
    log("target 6: peak memory")
    T = new_target(6, "Peak memory of `compare` at 1024^2 on embryo",
                   "peak RSS <= 1.5x (grid memory + output buffers)")
    out = os.path.join(WORK, "t6")
    cmd = [VC, "compare", EMBRYO_RAW] + RAW256 + ["--a", "regular", "--b", "cellface", "-o", out, "--no-previews",
                                                  "-q", "--timings", "--res", "1024x1024", "--tf", TF,
                                                  "--threads", str(THREADS)]
    _, o, _ = run([RAW2VDB, EMBRYO_RAW, "--info"] + RAW256)
    grid_mem = int(kv(o)["memUsage"])
    rss = []
    for i in range(min(RUNS, 3)):  # a peak RSS, not a timing: the same to within ~1 % run to run
        _, _, e = run(["/usr/bin/time", "-v"] + cmd)
        rss.append(int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", e).group(1)) * 1024)
    _, o, e = run(["oiiotool", "--info", os.path.join(out, "compare.exr")])
    nch = int(re.search(r"(\d+) channel", o + e).group(1))
    buffers = nch * 1024 * 1024 * 4
    denom = grid_mem + buffers
    ratio = [r / denom for r in rss]
    T["header"] = "| grid memUsage MB | channels | output buffers MB | denominator MB | peak RSS MB min / **median** / max | ratio min / **median** / max | result |"
    add_row(T, "compare 1024^2 embryo, peak RSS", "| %.1f | %d | %.1f | %.1f | %s | %s | %s |" % (
        grid_mem / 1e6, nch, buffers / 1e6, denom / 1e6, fmt3([r / 1e6 for r in rss], " MB", 4), fmt3(ratio, "x"),
        pass_fail(statistics.median(ratio) <= 1.5)))
    T["commands"] += [cmdline(["/usr/bin/time", "-v"] + cmd), cmdline([RAW2VDB, EMBRYO_RAW, "--info"] + RAW256)]
    T["notes"].append("Grid memory: `openvdb::FloatGrid::memUsage()` of the grid exactly as vdb_compare loads the raw "
                      "array (printed by `bench/raw_to_vdb --info`; B is the same volume, loaded once). Output "
                      "buffers: %d float channels (13 per side: R G B A nSamples minValue maxValue entryDist exitDist "
                      "tau0.samples tau0.eyeDist tau0.volDist tau0.reached; for A, B and diff) x 1024 x 1024 x 4 bytes "
                      "(channel count read from compare.exr)." % nch)

def target_7():
    if not LOADS:
        raise RuntimeError("no load times: target 5 did not run")
    T = new_target(7, "Loading a 256^3 u8 raw array into a grid (embryo)", "`timings.load` <= 0.3 s")
    T["header"] = "| volume | runs | `timings.load` s min / **median** / max | result |"
    add_row(T, "load 256^3 u8 raw", "| embryo 256^3 u8 (16.8 MB) | %d | %s | %s |" % (
        len(LOADS), fmt3(LOADS, " s"), pass_fail(statistics.median(LOADS) <= 0.3)))
    T["notes"].append("From every run of target 5 (render and compare load the raw array the same way).")


# ------------------------------------------------------------------------------------------
# Deliverables beside the targets: thread scaling, and the per-sample kernels
def target_8():
    log("thread scaling")
    T = new_target(8, "Thread scaling of `vdb_compare render --algo regular:step=1` (512^2)",
                   "reported: renderA at 1 thread / renderA at %d threads (this machine has %d cores)" % (THREADS, os.cpu_count() or 1))
    T["header"] = "| scene | renderA s, 1 thread | renderA s, %d threads | speed-up min / **median** / max | efficiency (median / threads) |" % THREADS
    for name, vol, raw in (("dense 256^3", DENSE_RAW, RAW256), ("embryo 256^3", EMBRYO_RAW, RAW256),
                           ("cortex_smoke_fog", CORTEX, None)):
        one, many = [], []
        for i in range(RUNS):
            seq = [(1, one), (THREADS, many)]
            for n, acc in (seq if i % 2 == 0 else seq[::-1]):
                out = os.path.join(WORK, "t8")
                run(vdbc_render(vol, out, [], threads=n, raw=raw))
                acc.append(summary(out)["timings"]["renderA"])
        sp = [a / b for a, b in zip(one, many)]
        add_row(T, name, "| %s | %.3g | %.3g | %s | %.2f |" % (name, statistics.median(one), statistics.median(many),
                                                              fmt3(sp, "x"), statistics.median(sp) / THREADS))
    T["commands"].append(cmdline(vdbc_render(DENSE_RAW, os.path.join(WORK, "t8"), [], threads=1, raw=RAW256)))
    T["notes"].append("The same command with `--threads 1` and `--threads %d`, alternating, per-run ratio. The image "
                      "is split into 16x16 tiles over TBB; every thread has its own accessors and buffers." % THREADS)

def target_9():
    log("per-sample kernels (Google Benchmark)")
    T = new_target(9, "Per-sample kernels: `bench/vdbc_kernels` (Google Benchmark)",
                   "reported: nanoseconds per sample for each sampling strategy x reconstruction x value mode")
    out = os.path.join(WORK, "kernels.json")
    cmd = [os.path.join(BENCH, "vdbc_kernels"), "--benchmark_repetitions=%d" % RUNS,
           "--benchmark_report_aggregates_only=true", "--benchmark_min_time=0.3",
           "--benchmark_out=" + out, "--benchmark_out_format=json"]
    run(cmd)
    with open(out) as f:
        data = json.load(f)
    T["header"] = "| spec | samples/ray | ns per sample (median of %d) | spread |" % RUNS
    per = {}
    for b in data["benchmarks"]:
        name, agg = b.get("run_name", b["name"]), b.get("aggregate_name", "")
        per.setdefault(name, {})[agg] = b
    for name, aggs in per.items():
        med = aggs.get("median") or aggs.get("mean") or aggs.get("")
        if not med:
            continue
        ns = med["per_sample"] * 1e9
        spread = ""
        if "stddev" in aggs:
            spread = "+- %.1f (stddev)" % (aggs["stddev"]["per_sample"] * 1e9)
        add_row(T, name, "| `%s` | %.1f | %.1f | %s |" % (name, med["samples_per_ray"], ns, spread or "-"))
    T["commands"].append(cmdline(cmd))
    T["notes"].append("A dense 64^3 smooth field, 64x64 oblique orthographic rays, one thread, no skipping, stop "
                      "opacity 1 (every ray runs through); the library's own integrator (`makeSideIntegrator`, the "
                      "path of `vdb_compare render`), per-ray set-up included. Debian's libbenchmark is built "
                      "without optimisation (its start-up warning), which does not affect the timed code.")

def target_10():
    log("sampling backends: NanoVDB against the tree and copy paths (Google Benchmark)")
    T = new_target(10, "Sampling backends: NanoVDB against vdb_compare's tree and copy paths (`bench/vdbc_backends`)",
                   "reported (issue 5: NanoVDB as the sampling backend if it measures faster): ns per trilinear "
                   "sample, one thread, and whether the values are OpenVDB's BoxSampler's bits")
    out = os.path.join(WORK, "backends.json")
    cmd = [os.path.join(BENCH, "vdbc_backends"), EMBRYO_VDB, CORTEX, BLOBS_VDB,
           "--benchmark_repetitions=%d" % RUNS, "--benchmark_report_aggregates_only=true",
           "--benchmark_out=" + out, "--benchmark_out_format=json"]
    run(cmd)
    with open(out) as f:
        data = json.load(f)
    T["header"] = ("| volume | backend | samples | ns per sample (median of %d) | / vdb_compare's path | same bits as BoxSampler "
                   "| max abs diff | set-up ms | NanoVDB grid MB |" % RUNS)
    per = {}
    for b in data["benchmarks"]:
        name, agg = b.get("run_name", b["name"]), b.get("aggregate_name", "")
        if b.get("error_occurred"):
            continue
        per.setdefault(name, {})[agg] = b
    med = {n: (a.get("median") or a.get("mean") or a.get("")) for n, a in per.items()}
    # vdb_compare's own path per volume: the copy where it has one, else the tree's SIMD batches
    # (what `render` chooses for these three: docs/METRICS.md, "The voxel copy")
    for name, m in med.items():
        if not m:
            continue
        vol, backend = name.split("/", 1)
        ours = "vdbc_tree_simd" if vol.startswith("blobs") else "vdbc_copy_simd"
        base = med.get(vol + "/" + ours)
        rel = "%.2fx" % (m["per_sample"] / base["per_sample"]) if base else "-"
        add_row(T, name, "| %s | `%s` | %d | %.1f | %s | %.4f | %.3g | %.1f | %s |" % (
            vol, backend, m["samples"], m["per_sample"] * 1e9, rel, m["same_bits"], m["max_abs_diff"],
            m["setup_ms"], ("%.1f" % m["nanovdb_MB"]) if "nanovdb_MB" in m else "-"))
    T["commands"].append(cmdline(cmd))
    T["notes"].append("The same positions for every backend: one voxel apart along the rays of a 512^2 orthographic "
                      "view (index space, direction (0.3, -0.2, -1)), kept where the cell's lowest corner lies in a "
                      "leaf (roughly what a render that skips empty space samples). \"/ vdb_compare's path\" divides "
                      "by the path `render` takes on that volume (the dense copy for embryo and the cortex smoke, the "
                      "tree's SIMD batches for the blobs): above 1 is slower. Set-up: the dense copy's build "
                      "(`vdbc_copy_simd`), `nanovdb::openToNanoVDB` (`nanovdb*`); the tree paths read the grid as "
                      "loaded.")

# ------------------------------------------------------------------------------------------
# Run the targets; a failing target becomes an ERROR row, the others still run
for num, fn in [("1", target_1), ("2", target_2), ("3", target_3), ("4", target_4), ("5", target_5),
                ("6", target_6), ("7", target_7), ("8", target_8), ("9", target_9), ("10", target_10)]:
    if num not in TARGETS and not (num == "5" and "7" in TARGETS):
        continue
    try:
        fn()
    except Exception as e:
        msg = str(e).strip().replace("\n", " ").replace("|", "/")[:600]
        log("target %s failed: %s" % (num, msg))
        if not (RESULTS and RESULTS[-1]["num"] == int(num)):
            new_target(int(num), "(failed before its first measurement)", "-")
        T = RESULTS[-1]
        T["header"] = T["header"] or "| error |"
        add_row(T, "ERROR", "| **ERROR**: %s |" % msg)

# ------------------------------------------------------------------------------------------
# Report
def sh(cmd):
    try:
        return subprocess.run(cmd, shell=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True).stdout.strip()
    except Exception:
        return "?"

model = sh("lscpu | sed -n 's/^Model name:[ \\t]*//p' | head -1")
cores = sh("lscpu | sed -n 's/^Core(s) per socket:[ \\t]*//p' | head -1")
cpus = sh("nproc")
mem = sh("awk '/MemTotal/ {printf \"%.1f GiB\", $2/1048576}' /proc/meminfo")
osr = sh(". /etc/os-release && echo $PRETTY_NAME")
cxx = sh("c++ --version | head -1")
vdbv = sh("dpkg-query -W -f='${Version}' libopenvdb-tools 2>/dev/null")
vtkv = sh("dpkg-query -W -f='${Version}' python3-vtk9 2>/dev/null")
vcv = ", ".join(sh(shlex.quote(VC) + " --version").splitlines())  # the version, then the allocator
load = sh("cat /proc/loadavg")
elapsed = time.time() - T_START

md = []
md.append("<!-- generated by bench/run_benchmarks.sh: everything below this line is rewritten -->\n")
md.append("## Results (generated %s, %.0f s of measurements)\n" % (time.strftime("%Y-%m-%d %H:%M"), elapsed))
md.append("Machine: %s, %s CPUs available (%s cores per socket), %s memory; %s; %s. "
          "Peers: OpenVDB tools %s, VTK %s. %s, Release build. Load average at the end: %s "
          "(other builds were running: every number is a paired ratio, min / **median** / max over %d runs).\n"
          % (model, cpus, cores, mem, osr, cxx, vdbv, vtkv, vcv, load, RUNS))
md.append("Scenes: `dense` = `make_blobs --dense` (256^3 u8, every voxel >= 16, normalised to 0..1 in the .vdb); "
          "`embryo` = %s (raw; .vdb normalised to 0..1 by `raw_to_vdb --normalize`); `cortex` = "
          "volumes/cortex_smoke_fog.vdb as shipped (values %s..%s); transfer function `bench_tf.txt` (white, "
          "opacity per voxel 1 - exp(-%g u), written by the script).\n"
          % (EMBRYO_RAW, info["cortex"]["valueMin"], info["cortex"]["valueMax"], SIGMA))
summary_rows = []
for T in RESULTS:
    md.append("### Target %d: %s\n" % (T["num"], T["title"]))
    md.append("Target: %s.\n" % T["target"])
    md.append(T["header"])
    md.append("|" + "---|" * (T["header"].count("|") - 1))
    md.extend(T["rows"])
    md.append("")
    for n in T["notes"]:
        md.append(n + "\n")
    if T["commands"]:
        md.append("Commands (one run):\n")
        md.append("```")
        md.extend(T["commands"])
        md.append("```\n")
    for img, cap in T["images"]:
        md.append("![%s](images/%s)\n\n*%s*\n" % (cap, img, cap))
    for case, r in zip(T.get("cases", []), T["rows"]):
        if T["num"] in (9, 10):
            continue  # one row per kernel or backend: the table below, not the summary
        verdict = "reported" if T["num"] >= 8 or "(reported)" in r else "PASS" if "**PASS**" in r else ("FAIL" if "**FAIL**" in r else ("ERROR" if "**ERROR**" in r else "not measurable yet"))
        meds = re.findall(r"\*\*([0-9.eE+-]+)\*\* / [0-9.eE+-]+( ?[a-zA-Z]*)", r)
        summary_rows.append("| %d | %s | %s | %s |" % (T["num"], case, ", ".join(m + u for m, u in meds) or "-", verdict))

md.insert(4, "### Summary\n\n| target | case | median(s) | result |\n|---|---|---|---|\n" + "\n".join(summary_rows) + "\n")
path = os.path.join(ROOT, "docs", "BENCHMARKS.md")
intro = ""
marker = "<!-- generated by bench/run_benchmarks.sh"
if os.path.exists(path):
    with open(path) as f:
        text = f.read()
    intro = text.split(marker)[0] if marker in text else text
if not intro.strip():
    intro = "# Benchmarks (issue 5)\n\nRun `bash bench/run_benchmarks.sh` to regenerate the results below.\n\n"
with open(path + ".tmp", "w") as f:
    f.write(intro.rstrip() + "\n\n" + "\n".join(md).rstrip() + "\n")
os.replace(path + ".tmp", path)
print("\n".join(summary_rows))
log("wrote %s (%.0f s)" % (path, elapsed))
PYEOF
