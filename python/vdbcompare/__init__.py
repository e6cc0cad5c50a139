"""vdbcompare: the vdb_compare comparison of two direct volume renderings, from Python.

    import vdbcompare
    r = vdbcompare.compare("volumes/hipip_ironProt_64x64x64_uint8.nhdr",
                           a_spec="regular:step=0.5", b_spec="cellface",
                           fail_metric="tau1.volDist>2@1%", threshold=[0.11, 0.5])
    r["diff.tau0.volDist"]        # numpy float32 array, shape (height, width)
    r.summary["gates"]["result"]  # "PASS", "WARNING" or "FAILURE"
    r.exit_code                   # 0, 1 or 2, as the command line's

Keyword options are the command line's long options with "_" for "-" (view_dir=(1, 0.6, -0.8)
is --view-dir 1,0.6,-0.8; o="dir" is -o dir) and go through the command line's own option
layer: the same defaults, the same validation, the same messages. A value True gives a switch
(no_skip=True is --no-skip); False or None leaves the option out; a list, tuple or numpy array
of numbers is joined with commas (threshold=[0.11, 0.5]); a list of strings repeats the option
(fail_metric=["tau0.volDist>2", "nSamples>10@5%"]). Numbers are written in their shortest
round-trip form, so the option layer reads the same doubles.

A volume is a path, or a 3D numpy array indexed [x, y, z] (spacing=(sx, sy, sz) gives its
voxel size; default 1): the array is written to a temporary raw file and read as
--raw-dims/--raw-type/--raw-spacing describe it (both arrays of a compare must share their
shape, type and spacing, as the command line's raw options apply to both volumes).

Without output=DIR the files are written to a temporary folder that is removed on return.
Errors raise vdbcompare.UsageError (a ValueError), InputError or OutputError (OSError), all
vdbcompare.Error, with the command line's messages.
"""

import json
import os
import shutil
import tempfile

from ._vdbcompare import Error, InputError, OutputError, UsageError, exr_channels, run, version

__all__ = ["compare", "render", "exr_channels", "Result", "Error", "UsageError", "InputError",
           "OutputError", "version"]

# the command line's short options by their long names (--a and --b are long ones)
_SHORT = {"o": "output", "q": "quiet", "h": "help"}

# numpy dtype -> --raw-type
_RAW_TYPES = {"uint8": "u8", "int8": "i8", "uint16": "u16", "int16": "i16",
              "uint32": "u32", "int32": "i32", "float32": "f32", "float64": "f64"}


class Result:
    """A finished run: every channel as a numpy array, the summary as a dict, the gates.

    result["B.tau0.volDist"] is a float32 array of shape (height, width), row 0 at the top,
    bit for bit the channel the command line writes to compare.exr / render.exr (whose A.R ...
    B.A colour channels are these rounded to half unless exr_float=True). The EXR's top-level
    R, G, B, A are copies of the candidate side's (B, or A for render) and are not repeated.
    """

    def __init__(self, native):
        self.channels = native["channels"]
        self.summary = json.loads(native["summary"])
        self.exit_code = native["exit_code"]  # 0 pass, 1 warning, 2 failure: the tool's exit code
        self.verdict = native["verdict"]      # the tool's last stdout line: "PASS (no gates)"
        self.table = native["table"]
        self.files = list(native["files"])
        self.width = native["width"]
        self.height = native["height"]

    def __getitem__(self, name):
        try:
            return self.channels[name]
        except KeyError:
            raise KeyError("no channel %r; the channels: %s"
                           % (name, ", ".join(sorted(self.channels)))) from None

    def __contains__(self, name):
        return name in self.channels

    def keys(self):
        return self.channels.keys()

    @property
    def gates(self):
        """summary["gates"]: result, exitCode, line and every gate's counts and worst pixel"""
        return self.summary["gates"]

    @property
    def result(self):
        """"PASS", "WARNING" or "FAILURE" """
        return self.gates["result"]

    def __repr__(self):
        return "<vdbcompare.Result %dx%d, %d channels: %s>" % (
            self.width, self.height, len(self.channels), self.verdict)


def _format(value):
    if isinstance(value, float):
        return repr(value)  # shortest text that reads back as the same double
    return str(value)


def _options_argv(options):
    argv = []
    for key, value in options.items():
        flag = "--" + _SHORT.get(key, key).replace("_", "-")
        if value is None or value is False:
            continue
        if value is True:
            argv.append(flag)
        elif isinstance(value, (list, tuple)) or _is_array(value):
            items = list(value)
            if items and all(isinstance(v, str) for v in items):
                for v in items:
                    argv += [flag, v]
            else:
                argv += [flag, ",".join(_format(_scalar(v)) for v in items)]
        else:
            argv += [flag, _format(_scalar(value))]
    return argv


def _is_array(value):
    return type(value).__module__ == "numpy" and hasattr(value, "shape")


def _scalar(value):
    # numpy scalars as Python numbers (repr of a numpy float64 is "np.float64(...)" on numpy 2)
    if type(value).__module__ == "numpy" and hasattr(value, "item"):
        return value.item()
    return value


class _Volumes:
    """Paths for the volumes; arrays are written to raw files in a temporary folder."""

    def __init__(self, volumes, spacing):
        self.tmp = None
        self.paths = []
        self.raw = None
        try:
            for i, v in enumerate(volumes):
                if v is None:
                    continue
                if isinstance(v, (str, os.PathLike)):
                    self.paths.append(os.fspath(v))
                    continue
                self.paths.append(self._write(v, i, spacing))
            if spacing is not None and self.raw is None:
                raise UsageError("spacing=%s is the voxel size of a volume array; a file's "
                                 "comes from its header (a raw file's from raw_spacing=)"
                                 % (spacing,))
        except BaseException:
            self.close()
            raise

    def _write(self, array, i, spacing):
        import numpy as np
        a = np.asarray(array)
        if a.ndim != 3:
            raise UsageError("a volume array must have 3 dimensions [x, y, z]; this one has "
                             "shape %s" % (a.shape,))
        if a.dtype.name not in _RAW_TYPES:
            raise UsageError("a volume array's type %s is not one of %s"
                             % (a.dtype.name, ", ".join(_RAW_TYPES)))
        raw = {"raw_dims": list(a.shape), "raw_type": _RAW_TYPES[a.dtype.name],
               "raw_endian": "little"}
        if spacing is not None:
            raw["raw_spacing"] = [float(s) for s in spacing]
        if self.raw is not None and self.raw != raw:
            raise UsageError("the two volume arrays differ in shape, type or spacing (%s "
                             "against %s): the raw options apply to both volumes"
                             % (self.raw, raw))
        self.raw = raw
        if self.tmp is None:
            self.tmp = tempfile.mkdtemp(prefix="vdbcompare-")
        path = os.path.join(self.tmp, "volume%d.raw" % i)
        # x fastest (Fortran order), little-endian
        a.astype(a.dtype.newbyteorder("<"), copy=False).ravel(order="F").tofile(path)
        return path

    def close(self):
        if self.tmp:
            shutil.rmtree(self.tmp, ignore_errors=True)


def _run(command, volumes, spacing, options):
    options = dict(options)
    vols = _Volumes(volumes, spacing)
    out_tmp = None
    try:
        if vols.raw:
            for k, v in vols.raw.items():
                options.setdefault(k, v)
        if options.get("output") is None and options.get("o") is None:
            out_tmp = tempfile.mkdtemp(prefix="vdbcompare-out-")
            options["output"] = out_tmp
        return Result(run(["vdb_compare", command] + vols.paths + _options_argv(options)))
    finally:
        vols.close()
        if out_tmp:
            shutil.rmtree(out_tmp, ignore_errors=True)


def compare(a, b=None, a_spec="regular:step=0.5", b_spec="cellface", spacing=None, **options):
    """Compare two renderings of volume a (a_spec against b_spec), or of volumes a and b.
    b_spec=None renders B with a_spec (the command line's rule for --b), which compares two
    volumes with one algorithm: compare(a, b, a_spec="cellface", b_spec=None). Returns a
    Result."""
    if a_spec is not None:
        options["a"] = a_spec
    if b_spec is not None:
        options["b"] = b_spec
    return _run("compare", [a, b], spacing, options)


def render(volume, algo=None, spacing=None, **options):
    """Render one side with algorithm spec algo (None: the command line's default, regular).
    Returns a Result whose channels are "A.*"."""
    if algo is not None:
        options["algo"] = algo
    return _run("render", [volume], spacing, options)
