"""Physics analysis helpers: rest state, linear modes and ringdown time constants, static tilt."""

from __future__ import annotations

import math

import numpy as np

from . import _gl  # noqa: F401
from .model import RigModel, static_equilibrium
from .params import TrialSpec

import mujoco


def rest_state(rig: RigModel, spec: TrialSpec, **trial_kw):
    """(model, data, qpos) of the rig holding ``spec`` at rest (static equilibrium)."""
    m = rig.trial_model(spec, **trial_kw)
    d = mujoco.MjData(m)
    ctrl = rig.ctrl_from_servo(0.0, 0.0, 0.0, rig.params.arm.gripper_closed_angle)
    q = static_equilibrium(m, d, ctrl)
    d.qpos[:] = q
    d.qvel[:] = 0
    d.ctrl[:] = ctrl
    mujoco.mj_forward(m, d)
    return m, d, q


def linear_modes(rig: RigModel, m, d, q) -> tuple[np.ndarray, np.ndarray]:
    """Damped natural frequencies [Hz] and decay time constants [s] about qpos q (ascending f)."""
    nv = m.nv
    ctrl = d.ctrl.copy()
    dd = mujoco.MjData(m)

    def acc(x):
        dd.qpos[:] = x[:nv]
        dd.qvel[:] = x[nv:]
        dd.ctrl[:] = ctrl
        mujoco.mj_forward(m, dd)
        return dd.qacc.copy()

    x0 = np.concatenate([q, np.zeros(nv)])
    a0 = acc(x0)
    A = np.zeros((2 * nv, 2 * nv))
    A[:nv, nv:] = np.eye(nv)
    eps = 1e-6
    for i in range(2 * nv):
        x = x0.copy()
        x[i] += eps
        A[nv:, i] = (acc(x) - a0) / eps
    ev = np.linalg.eigvals(A)
    ev = ev[ev.imag > 1e-6]
    f = np.abs(ev) / (2 * math.pi)
    tau = -1.0 / ev.real
    o = np.argsort(f)
    return f[o], tau[o]


def static_tilt_deg(rig: RigModel, spec: TrialSpec, **trial_kw) -> float:
    """Tilt of the container's long axis at rest [deg], positive when its +x end is lower."""
    _, d, _ = rest_state(rig, spec, **trial_kw)
    cx = d.sensordata[rig.layout.container_x]
    return math.degrees(math.asin(max(-1.0, min(1.0, -cx[2]))))
