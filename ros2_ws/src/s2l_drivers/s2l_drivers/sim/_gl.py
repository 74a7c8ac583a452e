"""Choose the OpenGL backend for MuJoCo offscreen rendering *before* mujoco is imported.

``MUJOCO_GL`` is respected when already set. Otherwise EGL is used when libEGL is present, else
OSMesa when libOSMesa is present; with neither, MUJOCO_GL stays unset and rendering reports
itself unavailable (physics, gauges and projected markers do not need it).
"""

from __future__ import annotations

import ctypes.util
import os
import sys


def _choose() -> str | None:
    if "MUJOCO_GL" in os.environ:
        return os.environ["MUJOCO_GL"]
    if "mujoco" in sys.modules:  # too late to choose; mujoco decided already
        return None
    for backend, lib in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if ctypes.util.find_library(lib):
            os.environ["MUJOCO_GL"] = backend
            if backend == "osmesa":
                os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
            return backend
    return None


GL_BACKEND = _choose()
