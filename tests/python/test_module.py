"""The Python module vdbcompare against the vdb_compare tool (run by ctest: python.vdbcompare).

Environment: PYTHONPATH holds the built module, VDBC_TOOL_PATH the tool, VDBC_SOURCE_DIR the
checkout (for volumes/).
"""
import json
import os
import subprocess

import numpy as np
import pytest

import vdbcompare

SRC = os.environ.get("VDBC_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
TOOL = os.environ.get("VDBC_TOOL_PATH", "vdb_compare")
HIPIP = os.path.join(SRC, "volumes", "hipip_ironProt_64x64x64_uint8.nhdr")


def test_compare_matches_the_tool_bit_for_bit(tmp_path):
    # the same run through the tool and the module: every EXR channel identical
    out = tmp_path / "cli"
    args = [TOOL, "compare", HIPIP, "--a", "regular:step=0.5", "--b", "cellface",
            "--res", "24x20", "--threshold", "0.11,0.5", "--view-dir", "1,0.6,-0.8",
            "--vector-metrics", "corr:data", "--no-previews", "--no-vdb", "-q", "-o", str(out)]
    cli = subprocess.run(args, capture_output=True, text=True)
    assert cli.returncode == 0, cli.stdout + cli.stderr
    r = vdbcompare.compare(HIPIP, a_spec="regular:step=0.5", b_spec="cellface", res="24x20",
                           threshold=[0.11, 0.5], view_dir=(1, 0.6, -0.8),
                           vector_metrics="corr:data", no_previews=True, no_vdb=True)
    exr = vdbcompare.exr_channels(str(out / "compare.exr"))
    assert sorted(exr) == sorted(r.keys())
    for name, plane in exr.items():
        assert plane.shape == (20, 24), name
        assert plane.dtype == np.float32
        # bit for bit, NaN included
        assert np.array_equal(plane.view(np.uint32), r[name].view(np.uint32)), name
    assert r.width == 24 and r.height == 20
    assert "B.tau0.volDist" in r and "vec.corr.data.index" in r
    # the summaries agree on everything but the output folder and the files' places
    cli_summary = json.loads((out / "summary.json").read_text())
    assert cli_summary["difference"] == r.summary["difference"]
    assert cli_summary["sides"] == r.summary["sides"]
    assert cli_summary["schemaVersion"] == r.summary["schemaVersion"]


def test_no_gates_passes_and_gates_fail_like_the_tool(tmp_path):
    r = vdbcompare.compare(HIPIP, b_spec="cellface", res="16x16", no_previews=True)
    assert r.result == "PASS"
    assert r.exit_code == 0
    assert r.verdict == "PASS (no gates)"
    # an image gate at 0 fails wherever any pixel differs; the same as the tool's exit code 2
    r = vdbcompare.compare(HIPIP, b_spec="cellface", res="16x16", fail=0.0, no_previews=True)
    cli = subprocess.run([TOOL, "compare", HIPIP, "--b", "cellface", "--res", "16x16",
                          "--fail", "0", "--no-previews", "-o", str(tmp_path / "o")],
                         capture_output=True, text=True)
    assert r.exit_code == 2 == cli.returncode
    assert cli.stdout.splitlines()[-1] == r.verdict
    assert r.verdict.startswith("FAILURE: image --fail 0")
    gate = r.gates["gates"][0]
    # the worst value named is the largest |diff| over R, G, B, A, at the pixel named
    d = np.stack([np.abs(r["diff." + c]) for c in "RGBA"])
    assert gate["worst"]["value"] == pytest.approx(float(d.max()), rel=0, abs=0)
    x, y = gate["worst"]["pixel"]
    assert float(d[:, y, x].max()) == float(d.max())
    # over: pixels where some channel's |diff| > 0
    assert gate["over"] == int((d.max(axis=0) > 0).sum())


def test_metric_gate_reads_the_diff_channel():
    r = vdbcompare.compare(HIPIP, b_spec="cellface", res="16x16", no_previews=True,
                           warn_metric=["nSamples>3", "tau0.volDist>1e9"])
    g = {x["text"]: x for x in r.gates["gates"]}
    d = np.abs(r["diff.nSamples"])
    assert g["nSamples>3"]["over"] == int((d > 3).sum())
    assert g["nSamples>3"]["worst"]["value"] == float(d.max())
    # one side reached tau, the other did not: over whatever the threshold
    a, b = r["A.tau0.volDist"], r["B.tau0.volDist"]
    one_sided = int((np.isnan(a) != np.isnan(b)).sum())
    assert g["tau0.volDist>1e9"]["oneSided"] == one_sided
    assert g["tau0.volDist>1e9"]["over"] == one_sided
    assert r.exit_code == (1 if g["nSamples>3"]["over"] or one_sided else 0)


def test_numpy_volume_equals_the_raw_file(tmp_path):
    # a volume given as an array [x, y, z] renders as the same bytes read as a raw file
    raw = np.fromfile(os.path.join(SRC, "volumes", "hipip_ironProt_68x68x68_uint8.raw"),
                      dtype=np.uint8).reshape((68, 68, 68), order="F")
    r = vdbcompare.render(raw, algo="cellface", res="12x12", no_previews=True)
    f = vdbcompare.render(os.path.join(SRC, "volumes", "hipip_ironProt_68x68x68_uint8.raw"),
                          algo="cellface", res="12x12", raw_dims=(68, 68, 68), raw_type="u8",
                          no_previews=True)
    assert sorted(r.keys()) == sorted(f.keys())
    for name in r.keys():
        assert np.array_equal(r[name].view(np.uint32), f[name].view(np.uint32)), name
    # spacing is the voxel size
    s = vdbcompare.render(raw.astype(np.float32), spacing=(2, 2, 2), res="4x4", no_previews=True)
    assert s.summary["sides"]["A"]["volume"]["voxelSize"] == [2.0, 2.0, 2.0]


def test_errors_raise_with_the_tools_messages(tmp_path):
    cli = subprocess.run([TOOL, "compare", HIPIP, "--b", "warp", "-o", str(tmp_path / "o")],
                         capture_output=True, text=True)
    with pytest.raises(vdbcompare.UsageError) as e:
        vdbcompare.compare(HIPIP, b_spec="warp")
    assert str(e.value) in cli.stderr
    assert isinstance(e.value, ValueError) and isinstance(e.value, vdbcompare.Error)
    with pytest.raises(vdbcompare.UsageError, match="unknown metric 'tau9.volDist'"):
        vdbcompare.compare(HIPIP, b_spec="cellface", res="8x8", fail_metric="tau9.volDist>2")
    with pytest.raises(vdbcompare.InputError, match="nope.vdb"):
        vdbcompare.compare(os.path.join(SRC, "volumes", "nope.vdb"), b_spec="cellface")
    with pytest.raises(vdbcompare.OutputError):
        vdbcompare.compare(HIPIP, b_spec="cellface", res="8x8", output="/proc/forbidden")
    with pytest.raises(vdbcompare.UsageError, match="3 dimensions"):
        vdbcompare.render(np.zeros((4, 4)))
    with pytest.raises(KeyError, match="the channels"):
        vdbcompare.render(HIPIP, res="4x4", no_previews=True)["B.R"]
