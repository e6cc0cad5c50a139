"""summary.json and --json against docs/summary.schema.json (Debian python3-jsonschema), on real
runs of the tool (run by ctest: python.summary_schema). VDBC_TOOL_PATH is the tool,
VDBC_SOURCE_DIR the checkout."""
import copy
import json
import os
import subprocess

import jsonschema
import pytest

SRC = os.environ.get("VDBC_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
TOOL = os.environ.get("VDBC_TOOL_PATH", "vdb_compare")
HIPIP = os.path.join(SRC, "volumes", "hipip_ironProt_64x64x64_uint8.nhdr")
CUBE = os.path.join(SRC, "volumes", "cube_4x4x4.vdb")

with open(os.path.join(SRC, "docs", "summary.schema.json")) as f:
    SCHEMA = json.load(f)
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)


def tool(*args):
    return subprocess.run([TOOL] + [str(a) for a in args], capture_output=True, text=True)


RUNS = {
    "compare-gates": ["compare", HIPIP, "--b", "cellface", "--res", "16x12", "--threshold",
                      "0.11,0.5", "--fail", "0.2", "--warnpercent", "1",
                      "--fail-metric", "tau1.volDist>2@1%", "--warn-metric", "nSamples>10"],
    "compare-vectors": ["compare", HIPIP, "--b", "regular:value=color", "--res", "8x8",
                        "--vector-metrics", "corr:data,dot:opacity",
                        "--fail-metric", "vec.corr.data.index<0.95", "--timings"],
    "compare-perspective": ["compare", HIPIP, "--b", "cellface", "--res", "8x8",
                            "--projection", "perspective", "--metrics", "image"],
    "render": ["render", CUBE, "--algo", "cellface", "--res", "8x8"],
}


@pytest.mark.parametrize("name", sorted(RUNS))
def test_real_summaries_validate(name, tmp_path):
    out = tmp_path / "o"
    r = tool(*RUNS[name], "--no-previews", "--json", "-o", out)
    assert r.returncode in (0, 1, 2), r.stderr
    printed = json.loads(r.stdout)  # stdout holds the summary and nothing else
    VALIDATOR.validate(printed)
    with open(out / "summary.json") as f:
        written = json.load(f)
    assert written == printed
    assert written["exitCode"] == r.returncode == written["gates"]["exitCode"]


def test_gates_in_the_summary(tmp_path):
    r = tool(*RUNS["compare-gates"], "--no-previews", "-o", tmp_path / "o")
    with open(tmp_path / "o" / "summary.json") as f:
        s = json.load(f)
    texts = [g["text"] for g in s["gates"]["gates"]]
    assert texts == ["image --fail 0.2", "image --warn 1e-06 --warnpercent 1",
                     "tau1.volDist>2@1%", "nSamples>10"]
    # the last stdout line is the verdict recorded in the summary
    assert r.stdout.splitlines()[-1] == s["gates"]["line"]
    assert s["gates"]["line"].split(":")[0].split(" ")[0] == s["gates"]["result"]
    tau = s["gates"]["gates"][2]
    assert tau["worst"]["tau"] == 1 and tau["percentAllowed"] == 1
    # typed values: numbers and arrays, the specs and the camera as objects
    assert s["options"]["threads"] == 0
    assert s["options"]["threshold"] == [0.11, 0.5]
    assert s["options"]["b"]["name"] == "cellface"
    assert s["sides"]["B"]["spec"]["keys"]["recon"] == "trilinear"
    assert s["effective"]["camera"]["projection"] == "orthographic"
    assert s["effective"]["camera"]["width"] == 16


def test_schema_rejects_untyped_values(tmp_path):
    # the schema is not vacuous: numbers as strings, a missing version, a bad result fail it
    tool(*RUNS["compare-gates"], "--no-previews", "-o", tmp_path / "o")
    with open(tmp_path / "o" / "summary.json") as f:
        good = json.load(f)
    VALIDATOR.validate(good)
    for mutate in (lambda s: s["options"].__setitem__("threads", "1"),
                   lambda s: s.pop("schemaVersion"),
                   lambda s: s["gates"].__setitem__("result", "OK"),
                   lambda s: s["gates"]["gates"][0].__setitem__("over", "3"),
                   lambda s: s["effective"].__setitem__("camera", "orthographic 16x12"),
                   lambda s: s["sides"]["A"].__setitem__("spec", "regular:step=0.5")):
        bad = copy.deepcopy(good)
        mutate(bad)
        with pytest.raises(jsonschema.ValidationError):
            VALIDATOR.validate(bad)
