#!/usr/bin/env python3
"""vdb_render against vdb_compare on a perspective oblique view with every metric on (issue 36,
target 2; docs/BENCHMARKS.md "vdb_render on a perspective oblique view").

    /usr/bin/python3 bench/vdb_render_persp.py BUILD_DIR [WORK_DIR]

The camera is vdb_compare's `--projection perspective --view-dir 1,0.6,-0.8 --fov 44.8` (44.8
degrees: vdb_render's default 41.2 mm aperture over its 50 mm focal length), auto-framed; vdb_render
gets the eye and the point looked at that vdb_compare resolved (its summary.json), `-camera persp
-fov 44.8 -up 0,1,0`. The physics are matched as in run_benchmarks.sh's target 1: white emission-
absorption, extinction 0.1 per voxel at the top of the value range (vdb_render: scattering
0.1 / max, absorption 0, a light of 1, `-shadowstep 1e30`), step 1 voxel, the rays stopped at
opacity 0.99 (`-cutoff 3e-4`), OPENVDB_DISABLE_DELAYED_LOAD=1. vdb_compare runs `render` with its
defaults otherwise (every metric, render.exr, metrics.vdb, the previews, report.html).

Per volume (embryo as a normalised .vdb, the cortex smoke) and resolution (512^2, 1024^2), RUNS
(default 5) alternating runs: per frame, vdb_render's ray-tracing time (its -v line) against
vdb_compare's timings.renderA; whole process against whole process; the mean and largest
|dRGB| of the two images (oiiotool). THREADS (default: every core) on both sides.
"""
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import time

BUILD = os.path.abspath(sys.argv[1])
WORK = os.path.abspath(sys.argv[2] if len(sys.argv) > 2 else "/tmp/vdbc_vdb_render_persp")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VC = os.environ.get("VC", os.path.join(BUILD, "tools", "vdb_compare"))
RAW2VDB = os.path.join(BUILD, "bench", "raw_to_vdb")
RUNS = int(os.environ.get("RUNS", "5"))
THREADS = int(os.environ.get("THREADS", str(os.cpu_count())))
EMBRYO_RAW = os.environ.get("EMBRYO", os.path.join(ROOT, "..", "shared", "volumes", "embryo_256x256x256_uint8.raw"))
CORTEX = os.path.join(ROOT, "volumes", "cortex_smoke_fog.vdb")
SIGMA = 0.1
FOV = 44.8
VIEW = "1,0.6,-0.8"

for tool in (VC, RAW2VDB, shutil.which("vdb_render"), shutil.which("oiiotool")):
    if not tool or not os.path.exists(tool):
        sys.exit("vdb_render_persp: %s missing (build with -DVDBC_BUILD_BENCH=ON; apt-get install "
                 "libopenvdb-tools openimageio-tools)" % tool)
shutil.rmtree(WORK, ignore_errors=True)
os.makedirs(WORK)


def run(cmd, env=None):
    t = time.monotonic()
    p = subprocess.run(cmd, env=dict(os.environ, **(env or {})), stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True)
    w = time.monotonic() - t
    if p.returncode > 2:
        sys.exit("vdb_render_persp: %s exited %d:\n%s" % (" ".join(cmd), p.returncode, p.stdout))
    return w, p.stdout


TF = os.path.join(WORK, "bench_tf.txt")
with open(TF, "w") as f:
    f.write("# white emission, opacity per voxel 1 - exp(-%g u)\n" % SIGMA)
    for k in range(9):
        u = k / 8
        f.write("%.6g 1 1 1 %.9f\n" % (u, 1 - math.exp(-SIGMA * u)))
EMBRYO = os.path.join(WORK, "embryo.vdb")
run([RAW2VDB, EMBRYO_RAW, EMBRYO, "--normalize", "--raw-dims", "256,256,256", "--raw-type", "u8"])

vec = lambda v: ",".join(repr(float(x)) for x in v)
med = statistics.median
print("| scene | res | vdb_render ray tracing s | vdb_compare renderA s | per frame | vdb_render wall s "
      "| vdb_compare wall s | whole process | image: mean / max abs dRGB |")
print("|---|---|---|---|---|---|---|---|---|")
commands = []
for label, vol in (("embryo 256³ (.vdb, normalised)", EMBRYO), ("cortex smoke (.vdb)", CORTEX)):
    for res in (512, 1024):
        out = os.path.join(WORK, "vc_%d" % res)
        exr = os.path.join(WORK, "vr_%d.exr" % res)
        vc = [VC, "render", vol, "--algo", "regular:step=1", "--projection", "perspective", "--view-dir", VIEW,
              "--fov", str(FOV), "--res", "%dx%d" % (res, res), "--tf", TF, "--threads", str(THREADS),
              "--timings", "-q", "-o", out]
        vr = None
        vcr, vcw, vrr, vrw = [], [], [], []
        for i in range(RUNS):
            for who in (("vc", "vr") if i % 2 == 0 or vr is None else ("vr", "vc")):
                if who == "vc":
                    w, _ = run(vc)
                    s = json.load(open(os.path.join(out, "summary.json")))
                    vcw.append(w)
                    vcr.append(s["timings"]["renderA"])
                    if vr is None:
                        cam = s["effective"]["camera"]
                        eye, fwd = cam["eye"], cam["forward"]
                        centre = [e + d for e, d in zip(eye, fwd)]
                        lo, hi = s["effective"]["range"]
                        sc = SIGMA / (hi - lo)
                        vr = ["vdb_render", vol, exr, "-camera", "persp", "-fov", str(FOV), "-translate", vec(eye),
                              "-lookat", vec(centre), "-up", "0,1,0", "-res", "%dx%d" % (res, res), "-step", "1",
                              "-shadowstep", "1e30", "-scatter", vec([sc] * 3), "-absorb", "0,0,0",
                              "-light", "0.3,0.3,0,1,1,1", "-cutoff", "0.0003", "-cpus", str(THREADS),
                              "-compression", "none", "-v"]
                else:
                    w, o = run(vr, env={"OPENVDB_DISABLE_DELAYED_LOAD": "1"})
                    m = re.search(r"ray-tracing.*?\n.*?completed in ([0-9.eE+-]+) sec", o)
                    vrw.append(w)
                    vrr.append(float(m.group(1)))
        _, d = run(["oiiotool", os.path.join(out, "render.exr"), "--ch", "R=A.R,G=A.G,B=A.B", exr, "--ch", "R,G,B",
                    "--diff"])
        mean = re.search(r"Mean error = ([0-9.eE+-]+)", d)
        mx = re.search(r"Max error\s+= ([0-9.eE+-]+)", d)
        print("| %s | %d² | %.3f | %.3f | %.1f× | %.2f | %.2f | %.1f× | %s / %s |" % (
            label, res, med(vrr), med(vcr), med(a / b for a, b in zip(vrr, vcr)), med(vrw), med(vcw),
            med(a / b for a, b in zip(vrw, vcw)), mean.group(1) if mean else "?", mx.group(1) if mx else "?"),
            flush=True)
        if res == 512 and vol == CORTEX:
            commands = [" ".join(vc), "OPENVDB_DISABLE_DELAYED_LOAD=1 " + " ".join(vr)]
print()
print("Per frame and whole process: medians of the per-run ratios over %d alternating runs, %d threads; "
      "load average %s." % (RUNS, THREADS, " ".join(open("/proc/loadavg").read().split()[:3])))
for c in commands:
    print("    " + c)
