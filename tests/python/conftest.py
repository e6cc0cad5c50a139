"""Defaults for running these tests by hand from the checkout (`python3 -m pytest tests/python`
with the Debian interpreter that the module was built for): the module, the tool and the
volumes of the checkout's build/. ctest sets these itself (python/CMakeLists.txt)."""
import os
import sys

_SRC = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
os.environ.setdefault("VDBC_SOURCE_DIR", _SRC)
_TOOL = os.path.join(_SRC, "build", "tools", "vdb_compare")
if os.path.exists(_TOOL):
    os.environ.setdefault("VDBC_TOOL_PATH", _TOOL)
_MODULE_DIR = os.path.join(_SRC, "build", "python")
if "PYTHONPATH" not in os.environ and os.path.isdir(_MODULE_DIR):
    sys.path.insert(0, _MODULE_DIR)
