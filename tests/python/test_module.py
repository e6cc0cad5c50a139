"""The Python module vdbcompare against the vdb_compare tool (run by ctest: python.vdbcompare).

Environment (tests/python/conftest.py defaults them to the checkout's build/): PYTHONPATH holds
the built module, VDBC_TOOL_PATH the tool, VDBC_SOURCE_DIR the checkout (for volumes/).

The tool's EXR files are read with OpenImageIO's Python binding (Debian python3-openimageio), a
reader independent of the library's own (vdbc::readExr, which the module's exr_channels wraps).
"""
import json
import os
import subprocess

import numpy as np
import pytest

import vdbcompare

SRC = os.environ.get("VDBC_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
TOOL = os.environ.get("VDBC_TOOL_PATH", "vdb_compare")
VOL = os.path.join(SRC, "volumes")
HIPIP = os.path.join(VOL, "hipip_ironProt_64x64x64_uint8.nhdr")
HEADSQ = os.path.join(VOL, "headsq_quarter_64x64x93_uint16le.nhdr")

try:
    import OpenImageIO as oiio
except ImportError as e:  # a failure, not a skip: the EXR comparison is this file's point
    raise ImportError("these tests read the tool's EXR files with OpenImageIO's Python binding: "
                      "apt-get install python3-openimageio (tools/bootstrap.sh does)") from e


def tool(*args):
    return subprocess.run([TOOL] + [str(a) for a in args], capture_output=True, text=True)


def read_exr(path):
    """{name: (float32 array (height, width), "half" or "float")} with OpenImageIO"""
    inp = oiio.ImageInput.open(str(path))
    assert inp, oiio.geterror()
    spec = inp.spec()
    pixels = inp.read_image(0, 0, 0, spec.nchannels, "float")  # (height, width, channels)
    inp.close()
    formats = [str(f) for f in spec.channelformats] or [str(spec.format)] * spec.nchannels
    return {name: (np.ascontiguousarray(pixels[:, :, i]), formats[i])
            for i, name in enumerate(spec.channelnames)}


def bits(a):
    return np.ascontiguousarray(a, dtype=np.float32).view(np.uint32)


# The same job as the tool's arguments and as the module's keyword options
JOBS = {
    "compare": (["compare", HIPIP, "--a", "regular:step=0.5", "--b", "cellface", "--res", "24x20",
                 "--threshold", "0.11,0.5", "--view-dir", "1,0.6,-0.8",
                 "--vector-metrics", "corr:data"],
                lambda **kw: vdbcompare.compare(HIPIP, a_spec="regular:step=0.5",
                                                b_spec="cellface", res="24x20",
                                                threshold=[0.11, 0.5], view_dir=(1, 0.6, -0.8),
                                                vector_metrics="corr:data", **kw)),
    "render": (["render", HEADSQ, "--algo", "texture", "--res", "17x13", "--projection",
                "perspective", "--view-dir", "0.2,1,-0.3"],
               lambda **kw: vdbcompare.render(HEADSQ, algo="texture", res="17x13",
                                              projection="perspective",
                                              view_dir=np.array([0.2, 1, -0.3]), **kw)),
}


@pytest.mark.parametrize("job,exr_float", [("compare", False), ("compare", True),
                                           ("render", False)])
def test_every_exr_channel_is_the_modules_array(job, exr_float, tmp_path):
    args, run = JOBS[job]
    out = tmp_path / "cli"
    extra = ["--exr-float"] if exr_float else []
    cli = tool(*args, *extra, "--no-previews", "--no-vdb", "-q", "-o", out)
    assert cli.returncode == 0, cli.stdout + cli.stderr
    r = run(exr_float=exr_float, no_previews=True, no_vdb=True)
    exr = read_exr(out / (job + ".exr"))
    side = "B" if job == "compare" else "A"
    # the EXR holds the module's channels and the top-level R, G, B, A (copies of the
    # candidate side's colour, README "Outputs")
    assert sorted(exr) == sorted(list(r.keys()) + ["R", "G", "B", "A"])
    assert r.width == (24 if job == "compare" else 17)
    for name, (plane, fmt) in exr.items():
        mine = r[name if name in r else side + "." + name]
        assert mine.dtype == np.float32 and mine.shape == plane.shape == (r.height, r.width)
        parts = name.split(".")
        colour = parts[-1] in ("R", "G", "B", "A") and parts[:-1] in ([], ["A"], ["B"])
        if colour and not exr_float:
            # a side's colour is stored as half (rounded to nearest), every metric and every
            # diff.* as float
            assert fmt == "half", name
            assert np.array_equal(bits(plane), bits(mine.astype(np.float16))), name
        else:
            assert fmt == "float", name
            assert np.array_equal(bits(plane), bits(mine)), name  # bit for bit, NaN included
    # the library's own reader, as the module exposes it, reads the same floats
    for name, plane in vdbcompare.exr_channels(str(out / (job + ".exr"))).items():
        assert np.array_equal(bits(plane), bits(exr[name][0])), name


def test_channels_hold_the_runs_values():
    _, run = JOBS["compare"]
    r = run(no_previews=True)
    assert "B.tau0.volDist" in r and "vec.corr.data.index" in r
    # diff.* is B - A, bit for bit where both are numbers
    for name in ("nSamples", "tau1.volDist", "R"):
        a, b, d = r["A." + name], r["B." + name], r["diff." + name]
        both = ~np.isnan(a) & ~np.isnan(b)
        assert both.any(), name
        assert np.array_equal(bits(d[both]), bits(b[both] - a[both])), name


def test_summary_is_summary_json(tmp_path):
    args, run = JOBS["compare"]
    r = run(no_previews=True, o=str(tmp_path / "mod"), fail_metric="tau1.volDist>2@1%")
    # the module's dict is the file it wrote
    assert r.summary == json.loads((tmp_path / "mod" / "summary.json").read_text())
    assert r.files == r.summary["files"] and "compare.exr" in r.files
    # and the tool's summary of the same job, but for where the files went
    cli = tool(*args, "--no-previews", "--fail-metric", "tau1.volDist>2@1%", "-o", tmp_path / "cli")
    assert cli.returncode == r.exit_code
    theirs = json.loads((tmp_path / "cli" / "summary.json").read_text())

    def placeless(s):
        s = json.loads(json.dumps(s))
        assert s["options"].pop("output")
        return s

    assert placeless(r.summary) == placeless(theirs)


def test_gates_are_the_tools(tmp_path):
    base = ["compare", HIPIP, "--b", "cellface", "--res", "16x16", "--no-previews"]
    cases = [({}, []),
             ({"fail": 0.0}, ["--fail", "0"]),
             ({"warn": 0.0, "fail": 1.0}, ["--warn", "0", "--fail", "1"]),
             ({"fail_metric": "nSamples>1e9"}, ["--fail-metric", "nSamples>1e9"]),
             ({"warn_metric": ["nSamples>3", "tau0.volDist>1e9"]},
              ["--warn-metric", "nSamples>3", "--warn-metric", "tau0.volDist>1e9"])]
    codes, verdicts = [], []
    for i, (kw, flags) in enumerate(cases):
        r = vdbcompare.compare(HIPIP, b_spec="cellface", res="16x16", no_previews=True, **kw)
        cli = tool(*base, *flags, "-o", tmp_path / str(i))
        assert r.exit_code == cli.returncode, (kw, cli.stderr)
        assert r.verdict == cli.stdout.splitlines()[-1]
        assert r.result == {0: "PASS", 1: "WARNING", 2: "FAILURE"}[r.exit_code]
        codes.append(r.exit_code)
        verdicts.append(r.verdict)
    # no gate passes; |diff| > 0 somewhere fails; a warning only warns; a gate above every
    # pixel's difference passes
    assert codes[:4] == [0, 2, 1, 0]
    assert verdicts[0] == "PASS (no gates)"


def test_gate_counts_read_the_arrays():
    r = vdbcompare.compare(HIPIP, b_spec="cellface", res="16x16", fail=0.0, no_previews=True)
    assert r.verdict.startswith("FAILURE: image --fail 0")
    gate = r.gates["gates"][0]
    # the worst value named is the largest |diff| over R, G, B, A, at the pixel named
    d = np.stack([np.abs(r["diff." + c]) for c in "RGBA"])
    assert gate["worst"]["value"] == float(d.max())
    x, y = gate["worst"]["pixel"]
    assert float(d[:, y, x].max()) == float(d.max())
    assert gate["over"] == int((d.max(axis=0) > 0).sum())

    r = JOBS["compare"][1](no_previews=True, warn_metric=["nSamples>3", "tau0.volDist>1e9"])
    g = {x["text"]: x for x in r.gates["gates"]}
    d = np.abs(r["diff.nSamples"])
    assert g["nSamples>3"]["over"] == int((d > 3).sum())
    assert g["nSamples>3"]["worst"]["value"] == float(d.max())
    # one side reached tau, the other did not: over whatever the threshold
    a, b = r["A.tau0.volDist"], r["B.tau0.volDist"]
    one_sided = int((np.isnan(a) != np.isnan(b)).sum())
    assert one_sided > 0
    assert g["tau0.volDist>1e9"]["oneSided"] == one_sided
    assert g["tau0.volDist>1e9"]["over"] == one_sided
    assert r.exit_code == 1


def test_numpy_volume_equals_the_file(tmp_path):
    # an array [x, y, z] renders as the same bytes read as a raw file
    path = os.path.join(VOL, "hipip_ironProt_68x68x68_uint8.raw")
    raw = np.fromfile(path, dtype=np.uint8).reshape((68, 68, 68), order="F")
    r = vdbcompare.render(raw, algo="cellface", res="12x12", view_dir=(1, 0.6, -0.8),
                          no_previews=True)
    f = vdbcompare.render(path, algo="cellface", res="12x12", view_dir=(1, 0.6, -0.8),
                          raw_dims=(68, 68, 68), raw_type="u8", no_previews=True)
    assert sorted(r.keys()) == sorted(f.keys())
    for name in r.keys():
        assert np.array_equal(bits(r[name]), bits(f[name])), name
    # with spacing: headsq's NRRD (spacings 3.2 3.2 1.5, signed 16-bit little-endian), its
    # samples as an int16 array, a transposed (non-contiguous) view of it included
    h = np.fromfile(os.path.join(VOL, "headsq_quarter_64x64x93_uint16le.raw"),
                    dtype="<i2").reshape((64, 64, 93), order="F")
    nrrd = vdbcompare.compare(HEADSQ, b_spec="cellface", res="14x10", view_dir=(0.2, 1, -0.3),
                              no_previews=True)
    for array in (h, np.asfortranarray(h), h.astype(">i2")):
        arr = vdbcompare.compare(array, b_spec="cellface", spacing=(3.2, 3.2, 1.5), res="14x10",
                                 view_dir=(0.2, 1, -0.3), no_previews=True)
        assert sorted(arr.keys()) == sorted(nrrd.keys())
        for name in nrrd.keys():
            assert np.array_equal(bits(arr[name]), bits(nrrd[name])), name
        assert arr.summary["sides"]["A"]["volume"]["voxelSize"] == [3.2, 3.2, 1.5]
    # two arrays: one volume against the other, one algorithm
    two = vdbcompare.compare(raw, raw, a_spec="cellface", b_spec=None, res="8x8",
                             no_previews=True)
    assert two.summary["difference"]["image"]["maxAbs"] == 0.0


def test_errors_raise_with_the_tools_messages(tmp_path):
    # a bad spec: the tool's message, listing the valid algorithms
    cli = tool("compare", HIPIP, "--b", "warp", "-o", tmp_path / "o")
    assert cli.returncode == 3
    with pytest.raises(vdbcompare.UsageError) as e:
        vdbcompare.compare(HIPIP, b_spec="warp")
    assert str(e.value) in cli.stderr
    for name in ("regular", "cellface", "texture", "shearwarp", "splat"):
        assert name in str(e.value)
    assert isinstance(e.value, ValueError) and isinstance(e.value, vdbcompare.Error)
    # an unknown option, a bad value, an option of another command: the option layer's words
    for kw, flags in [({"resolution": "8x8"}, ["--resolution", "8x8"]),
                      ({"res": "8y8"}, ["--res", "8y8"]),
                      ({"fail_metric": "tau9.volDist>2"}, ["--fail-metric", "tau9.volDist>2"]),
                      ({"pixel": (1, 2)}, ["--pixel", "1,2"])]:
        cli = tool("compare", HIPIP, "--b", "cellface", *flags, "-o", tmp_path / "o")
        assert cli.returncode == 3, kw
        with pytest.raises(vdbcompare.UsageError) as e:
            vdbcompare.compare(HIPIP, b_spec="cellface", **kw)
        assert str(e.value) and str(e.value) in cli.stderr, kw
    with pytest.raises(vdbcompare.UsageError, match="unknown metric 'tau9.volDist'"):
        vdbcompare.compare(HIPIP, b_spec="cellface", fail_metric="tau9.volDist>2")
    with pytest.raises(vdbcompare.InputError, match="nope.vdb") as e:
        vdbcompare.compare(os.path.join(VOL, "nope.vdb"), b_spec="cellface")
    assert isinstance(e.value, OSError)
    with pytest.raises(vdbcompare.OutputError) as e:
        vdbcompare.compare(HIPIP, b_spec="cellface", res="8x8", output="/proc/forbidden")
    assert isinstance(e.value, OSError) and "/proc/forbidden" in str(e.value)
    with pytest.raises(vdbcompare.UsageError, match="3 dimensions"):
        vdbcompare.render(np.zeros((4, 4)))
    with pytest.raises(vdbcompare.UsageError, match="bool is not one of"):
        vdbcompare.render(np.zeros((4, 4, 4), dtype=bool))
    with pytest.raises(vdbcompare.UsageError, match="raw_spacing="):
        vdbcompare.render(HIPIP, spacing=(2, 2, 2))
    with pytest.raises(vdbcompare.UsageError, match="the raw options apply to both"):
        vdbcompare.compare(np.zeros((4, 4, 4)), np.zeros((4, 4, 5)))
    with pytest.raises(KeyError, match="the channels"):
        vdbcompare.render(HIPIP, res="4x4", no_previews=True)["B.R"]
