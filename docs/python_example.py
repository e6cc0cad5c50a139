# %% [markdown]
# # vdbcompare from Python
# Why do two direct volume renderings differ? This notebook-style script (cells marked `# %%`,
# runnable as it is: `PYTHONPATH=build/python python3 docs/python_example.py` from the checkout)
# compares regular ray casting with cell-face ray casting on the HiPIP volume, looks at the
# data-level metrics as numpy arrays and gates the run as a regression harness would.

# %%
import numpy as np

import vdbcompare

hipip = "volumes/hipip_ironProt_64x64x64_uint8.nhdr"
r = vdbcompare.compare(hipip, a_spec="regular:step=0.5", b_spec="cellface",
                       view_dir=(1, 0.6, -0.8), res="128x128", threshold=[0.11, 0.5],
                       no_previews=True)
print(r)
print(sorted(r.keys())[:8], "...")

# %% [markdown]
# Every channel of `compare.exr` is a float32 array of shape (height, width), row 0 at the top.
# `diff.tau0.volDist` is where the two algorithms put the tau = 0.11 surface apart in depth
# (NaN where a ray did not reach tau on one side).

# %%
d = r["diff.tau0.volDist"]
reached_a = ~np.isnan(r["A.tau0.volDist"])
reached_b = ~np.isnan(r["B.tau0.volDist"])
print("rays reaching tau0: A", reached_a.sum(), "B", reached_b.sum(),
      "one side only", (reached_a != reached_b).sum())
print("|B - A| volume distance: mean %.4f, max %.4f voxels"
      % (np.nanmean(np.abs(d)), np.nanmax(np.abs(d))))
print("samples per ray: A %.1f, B %.1f" % (r["A.nSamples"].mean(), r["B.nSamples"].mean()))

# %% [markdown]
# ## Gates
# Fail when the tau = 0.5 surface moved by more than 2 voxels on more than 1 % of the pixels or
# a pixel's colour differs by more than 0.5, warn when it differs by more than 0.05 anywhere
# (as in idiff, an image gate given without --fail gets --fail 1e-06). The result carries the
# tool's exit code and its verdict line.

# %%
g = vdbcompare.compare(hipip, a_spec="regular:step=0.5", b_spec="cellface",
                       view_dir=(1, 0.6, -0.8), res="128x128", threshold=[0.11, 0.5],
                       fail_metric="tau1.volDist>2@1%", fail=0.5, warn=0.05, warnpercent=0,
                       no_previews=True)
print(g.verdict, "-> exit code", g.exit_code)
for gate in g.gates["gates"]:
    w = gate["worst"]
    print("%-28s %-8s %5d pixels over (%.3g %%), worst %s at %s, world A %s"
          % (gate["text"], gate["result"], gate["over"], gate["percent"], w["value"],
             w["pixel"], w["worldA"]))

# %% [markdown]
# ## A volume from numpy
# A 3D array indexed [x, y, z] is a volume; `spacing` is its voxel size. Here a sphere of
# density, against the same sphere shifted by half a voxel.

# %%
n = 32
x, y, z = np.meshgrid(*(np.arange(n, dtype=np.float32),) * 3, indexing="ij")
sphere = np.clip(1.0 - np.sqrt((x - 15.5) ** 2 + (y - 15.5) ** 2 + (z - 15.5) ** 2) / 12, 0, 1)
shifted = np.clip(1.0 - np.sqrt((x - 16.0) ** 2 + (y - 15.5) ** 2 + (z - 15.5) ** 2) / 12, 0, 1)
s = vdbcompare.compare(sphere, shifted, a_spec="regular:step=0.25", spacing=(1, 1, 1),
                       res="64x64", view_dir=(0, 0, -1), range=(0, 1), no_previews=True)
print("image RMS", s.summary["difference"]["image"]["rms"])

# %% [markdown]
# Errors carry the tool's messages:

# %%
try:
    vdbcompare.compare(hipip, b_spec="cellface", fail_metric="tau7.volDist>2")
except vdbcompare.UsageError as e:
    print("UsageError:", e)
