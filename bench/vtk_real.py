#!/usr/bin/env python3
"""Issue 36, target 1: VTK's CPU ray caster against `vdb_compare render` on every real volume.

    xvfb-run -a /usr/bin/python3 bench/vtk_real.py BUILD_DIR [--runs 3] [--threads 2]
        [--volumes embryo,headsq,...] [--work /tmp/vdbc_vtk_real] [--images docs/images]

BUILD_DIR holds tools/vdb_compare and (-DVDBC_BUILD_BENCH=ON) bench/raw_to_vdb. Per volume: one
`vdb_compare render` as a user runs it (the volume's own file, the default view, framing and
transfer function, 512x512) gives the camera, the value range, the opacity unit and the transfer
function; `bench/vtk_fixedpoint.py` sets VTK's vtkFixedPointVolumeRayCastMapper up with those
(the voxels at the positions vdb_compare gives them, the sample distance in world units = the
step in voxels along the view direction, no shading, one ray per pixel). The volume reaches VTK
in its file's own type (a .vdb as the dense f32 array of its domain, bench/raw_to_vdb --dense).

Then, per step (1, 0.5) and thread count (1, --threads), --runs rounds of three commands in
alternating order: `render --metrics image`, `render` (every metric: the default) and VTK. The
times are per frame: vdb_compare's `timings.renderA` (the ray loop), VTK's median frame after
the first of one process (--frames 3). The ratio VTK / vdb_compare > 1 means vdb_compare is
faster. At step 1, 1 thread, the two images are compared (oiiotool --diff on 8-bit RGB, mean and
max |d| in 0..1), and with --images every volume's pair (vdb_compare left, VTK right, at half
size) goes into one picture, --images/vtk_real.png.

Prints one table row per volume, step and thread count (markdown), then the load average.
"""
import argparse
import json
import os
import re
import shlex
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = "/work/shared/volumes"
VOLS = os.path.join(ROOT, "volumes")

# name: (vdb_compare's arguments for the volume, VTK's raw file or None (dense export), its type)
VOLUMES = {
    "embryo": ([SHARED + "/embryo_256x256x256_uint8.raw", "--raw-dims", "256,256,256", "--raw-type", "u8"],
               SHARED + "/embryo_256x256x256_uint8.raw", "u8"),
    "headsq": ([VOLS + "/headsq_quarter_64x64x93_uint16le.nhdr"],
               VOLS + "/headsq_quarter_64x64x93_uint16le.raw", "i16"),
    "HeadMR": ([VOLS + "/HeadMRVolume_48x62x42_uint8.mhd"], VOLS + "/HeadMRVolume_48x62x42_uint8.raw", "u8"),
    "hipip": ([VOLS + "/hipip_ironProt_64x64x64_uint8.nhdr"], VOLS + "/hipip_ironProt_64x64x64_uint8.raw", "u8"),
    "neghip": ([SHARED + "/neghip_64x64x64_uint8.raw", "--raw-dims", "64,64,64", "--raw-type", "u8"],
               SHARED + "/neghip_64x64x64_uint8.raw", "u8"),
    "bucky": ([SHARED + "/bucky_32x32x32_uint8.raw", "--raw-dims", "32,32,32", "--raw-type", "u8"],
              SHARED + "/bucky_32x32x32_uint8.raw", "u8"),
    "hydrogen": ([SHARED + "/hydrogen_atom_128x128x128_uint8.raw", "--raw-dims", "128,128,128", "--raw-type", "u8"],
                 SHARED + "/hydrogen_atom_128x128x128_uint8.raw", "u8"),
    "cortex_smoke": ([VOLS + "/cortex_smoke_fog.vdb"], None, "f32"),
}


def run(cmd):
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                       stdin=subprocess.DEVNULL)
    if p.returncode != 0:
        raise SystemExit("command failed (%d): %s\n%s" % (p.returncode, shlex.join(cmd), p.stderr[-2000:]))
    return p.stdout + p.stderr


def kv(text):
    return dict(l.split("=", 1) for l in text.splitlines() if "=" in l)


def vec(v):
    return ",".join(repr(float(x)) for x in v)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--volumes", default=",".join(VOLUMES))
    ap.add_argument("--work", default="/tmp/vdbc_vtk_real")
    ap.add_argument("--images", default="")
    a = ap.parse_args()
    vc = os.path.join(a.build, "tools", "vdb_compare")
    r2v = os.path.join(a.build, "bench", "raw_to_vdb")
    vtkpy = os.path.join(ROOT, "bench", "vtk_fixedpoint.py")
    os.makedirs(a.work, exist_ok=True)
    pairs = []
    print("| volume | step | threads | VTK s/frame | vdb_compare image / every metric s | "
          "VTK / vdb_compare, image (min / **median** / max) | VTK / vdb_compare, every metric | "
          "image mean / max abs dRGB |")
    print("|---|---|---|---|---|---|---|---|")
    for name in a.volumes.split(","):
        args, raw, typ = VOLUMES[name]
        out = os.path.join(a.work, name)
        def render(o, extra):
            return [vc, "render"] + args + ["-o", o, "--no-previews", "-q", "--timings",
                                            "--res", "512x512"] + extra
        run(render(out, ["--threads", "1"]))
        s = json.load(open(os.path.join(out, "summary.json")))
        e = s["effective"]
        cam = e["camera"]
        lo, hi = s["sides"]["A"]["volume"]["worldBBox"]
        centre = [(x + y) / 2 for x, y in zip(lo, hi)]
        tf = os.path.join(a.work, name + "_tf.txt")
        with open(tf, "w") as f:
            f.write(e["transferFunction"]["points"])
        dense = os.path.join(a.work, name + ".f32")
        d = kv(run([r2v] + args + ["--dense", dense]))
        if raw is None:
            raw = dense
        spacing = [float(x) for x in d["denseSpacing"].split(",")]
        fwd = [float(x) for x in cam["forward"]]
        # A step of 1 voxel along the view: the world length whose index-space length is 1
        per_world = sum((f / sp) ** 2 for f, sp in zip(fwd, spacing)) ** 0.5
        for step in (1.0, 0.5):
            for thr in (1, a.threads):
                algo = ["--algo", "regular:step=%g" % step, "--threads", str(thr)]
                # --key=value: a value may start with '-'
                vt = [sys.executable, vtkpy, raw, "--dims=" + d["denseDims"], "--type=" + typ,
                      "--range=" + vec(e["range"]), "--tf=" + tf, "--eye=" + vec(cam["eye"]),
                      "--lookat=" + vec(centre), "--half-width=%r" % float(cam["halfWidth"]),
                      "--spacing=" + d["denseSpacing"], "--origin=" + d["denseOrigin"],
                      "--unit=%r" % float(e["opacityUnit"]), "--res=512",
                      "--step=%r" % (step / per_world), "--threads=%d" % thr, "--frames=3"]
                png = os.path.join(a.work, name + "_vtk.png")
                first = step == 1.0 and thr == 1
                if first:
                    vt += ["--png", png]
                t = {"image": [], "all": [], "vtk": []}
                for i in range(a.runs):
                    order = ("image", "all", "vtk") if i % 2 == 0 else ("vtk", "all", "image")
                    for who in order:
                        if who == "vtk":
                            t["vtk"].append(float(kv(run(vt))["frame_seconds_median"]))
                        else:
                            o = out + "_" + who
                            run(render(o, algo + (["--metrics", "image"] if who == "image" else [])))
                            t[who].append(json.load(open(os.path.join(o, "summary.json")))["timings"]["renderA"])
                ri = sorted(v / w for v, w in zip(t["vtk"], t["image"]))
                ra = [v / w for v, w in zip(t["vtk"], t["all"])]
                diff = ""
                if first:
                    mine = os.path.join(a.work, name + "_vdbc.png")
                    run(["oiiotool", os.path.join(out + "_image", "render.exr"), "--ch", "R,G,B",
                         "-d", "uint8", "-o", mine])
                    text = subprocess.run(["oiiotool", mine, png, "--diff"], stdout=subprocess.PIPE,
                                          stderr=subprocess.STDOUT, text=True).stdout
                    mean = re.search(r"Mean error = ([0-9.eE+-]+)", text)
                    mx = re.search(r"Max error\s*=\s*([0-9.eE+-]+)", text)
                    diff = "%s / %s" % (mean.group(1) if mean else "?", mx.group(1) if mx else "0")
                    pair = os.path.join(a.work, name + "_pair.png")
                    run(["oiiotool", mine, png, "--mosaic:pad=8", "2x1", "--resize", "50%", "-o", pair])
                    pairs.append(pair)
                med = statistics.median
                print("| %s | %g | %d | %.4f | %.4f / %.4f | %.2f / **%.2f** / %.2f | %.2f | %s |" % (
                    name, step, thr, med(t["vtk"]), med(t["image"]), med(t["all"]),
                    ri[0], med(ri), ri[-1], med(ra), diff), flush=True)
    if a.images and pairs:
        rows = (len(pairs) + 1) // 2
        run(["oiiotool"] + pairs + ["--mosaic:pad=6", "2x%d" % rows, "-o",
                                    os.path.join(a.images, "vtk_real.png")])
    print("load average at the end: %s" % open("/proc/loadavg").read().split()[:3])
    return 0


if __name__ == "__main__":
    sys.exit(main())
