"""Rewrite the build-machine include paths baked into the ROS 2 PyPI wheels' CMake exports.

The `ros-jazzy-*` message wheels export `*__rosidl_generator_pyExport.cmake` files that name the
Python and numpy include directories of the machine the wheels were built on
(`/opt/python/cp311-cp311/include/python3.11`, `.../site-packages/numpy/_core/include`). Building
our own interface package (s2l_msgs) against them fails until those paths point at this venv's
Python and numpy. Idempotent: run after every (re)install of message wheels.

Usage: python tools/fix_wheel_cmake.py PREFIX   (PREFIX = the venv)
"""
from __future__ import annotations

import pathlib
import re
import sys
import sysconfig

import numpy

# A foreign build prefix such as /opt/python/cp311-cp311 followed by its include or numpy dir.
_NUMPY_RE = re.compile(r"/opt/python/cp\d+-cp\d+t?/lib/python3\.\d+t?/site-packages/numpy/(?:_core|core)/include")
_PYINC_RE = re.compile(r"/opt/python/cp\d+-cp\d+t?/include/python3\.\d+t?")


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    prefix = pathlib.Path(argv[0])
    py_include = sysconfig.get_paths()["include"]
    np_include = numpy.get_include()
    changed = 0
    for path in (prefix / "share").glob("*/cmake/*.cmake"):
        text = path.read_text()
        new = _PYINC_RE.sub(py_include, _NUMPY_RE.sub(np_include, text))
        if new != text:
            path.write_text(new)
            changed += 1
    print(f"fix_wheel_cmake: {changed} CMake file(s) rewritten to {py_include} and {np_include}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
