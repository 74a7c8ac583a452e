"""Batch generation of many trials with ``mujoco.rollout`` (one thread per core).

A trial is ``params.timing.nstep`` physics steps (1 ms each = one gauge sample)::

    (before 0)           the grasp: the arm at its unloaded rest with the container level in the
                         fingers (+ the approach's residual sway); the payload's weight comes on,
                         the arm swings, sags and creeps for the grasp-to-shake time
                         (timing.load_age_s, the draw's) -- simulated, not recorded
    0 .. rest            the arm still settling from the grasp
    shake_start_step     SHAKE_START: the impulse command starts (servo latency follows)
    shake_end_step       SHAKE_END: the impulse profile is over, the servo holds still
    window_start_step    shake_end_step + window_delay
    window_end_step      window_start_step + window (exclusive; WINDOW_END is stamped here)

Trials of a dataset follow each other on one sim clock (the acquisition never stops): trial j
of a ``simulate`` call occupies global samples ``start_sample + j*nstep ...``; camera frames are
taken at the global 30 Hz grid, so frame timing is continuous across trials too.

Example::

    sim = BatchSimulator(SimParams.default("bending"), "cross")
    specs = [TrialSpec.make("cross", 100, "coor1")] * 10
    trials = sim.simulate(specs, seed=1)
    trials[0].window_gauges().shape   # (3000, 12)
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Callable, Iterable, Iterator, Sequence

import numpy as np

from . import _gl  # noqa: F401
import mujoco
from mujoco import rollout as mj_rollout

from .model import (RigModel, equilibrium_jacobian, set_holding_masses, static_equilibrium,
                    static_equilibrium_chord)
from .params import SimParams, TrialSpec, _check
from .sensors import GaugeModel, PinholeCamera, marker_order
from .variability import BuildDraws, TrialDraws, build_draws, nominal_draws, trial_draws


@dataclass
class TrialData:
    """One simulated trial: what the sensors saw and the ground truth."""

    index: int                  # trial index in the dataset (seeds the variability)
    spec: TrialSpec
    start_sample: int           # global sample index of the trial's first sample
    nstep: int
    timestep: float
    gauges: np.ndarray | None   # (nstep, n_gauges) float32 [V], quantised
    frame_index: np.ndarray     # (nf,) global camera frame counter
    frame_step: np.ndarray      # (nf,) step (within the trial) of each frame's exposure
    markers_xy: np.ndarray | None  # (nf, 2 * n_markers) float32 [px], ids m00.. (top->bottom)
    markers_visible: np.ndarray | None  # (nf, n_markers) bool
    servo: np.ndarray           # (nstep, 4) float32: shake, bend_left, bend_right, gripper [rad]
    com: np.ndarray             # (nstep, 3) float32 object COM in the world [m]
    tilt_deg: np.ndarray        # (nstep,) float32 container tilt [deg]
    shake_start_step: int
    shake_end_step: int
    window_start_step: int
    window_end_step: int
    grasp_cell: float
    draws: TrialDraws | None = field(default=None, repr=False)

    @property
    def window(self) -> slice:
        return slice(self.window_start_step, self.window_end_step)

    def window_gauges(self) -> np.ndarray:
        """(T, n_gauges) gauge samples of the readout window (T = 3000 by default)."""
        return self.gauges[self.window]

    def window_frames(self) -> np.ndarray:
        """Boolean mask of the camera frames inside the readout window."""
        return (self.frame_step >= self.window_start_step) & (self.frame_step < self.window_end_step)

    def window_markers(self) -> np.ndarray:
        """(F, 38) marker coordinates of the frames in the readout window (about 90)."""
        return self.markers_xy[self.window_frames()]

    @property
    def static_tilt_deg(self) -> float:
        """Mean tilt over the rest before the shake."""
        return float(np.mean(self.tilt_deg[: max(self.shake_start_step, 1)]))


def impulse_command(params: SimParams, draws: TrialDraws, nstep: int) -> tuple[np.ndarray, int, int]:
    """Shake servo shaft target (nstep,) [rad]: the fixed impulse profile through the servo.

    The command is +A for draws.out_s after SHAKE_START, then 0 (hold still). The servo starts
    moving after its latency and slews at arm.shake_speed. Returns (target, start, end) steps.
    """
    t = params.timing
    dt = t.timestep
    start = int(round(t.rest_s / dt))
    end = start + int(round(t.impulse_s / dt))
    amp = math.radians(t.impulse_amplitude_deg) * draws.impulse_gain
    tt = np.arange(nstep) * dt
    t1 = start * dt + draws.latency_s
    t2 = t1 + draws.out_s
    s = params.arm.shake_speed
    up = np.clip((tt - t1) * s, 0.0, amp)           # slewing toward +A
    peak = min(amp, max(0.0, (t2 - t1) * s))         # reached when the command drops
    down = np.clip(peak - (tt - t2) * s, 0.0, None)   # slewing back to 0
    y = np.where(tt < t2, up, down)
    return y, start, end


class BatchSimulator:
    """Generates trials for one rig (arm variant) holding one container type."""

    def __init__(self, params: SimParams, container: str, nthread: int | None = None):
        self.params = params.validate()
        self.container = container
        self.rig = RigModel(params, container)
        self.gauge_model = GaugeModel(params)
        self.camera = PinholeCamera(params)
        self.build: BuildDraws = build_draws(params)
        self.nthread = max(1, int(nthread if nthread is not None else min(2, os.cpu_count() or 1)))
        self._datas = [mujoco.MjData(self.rig.model) for _ in range(self.nthread)]
        self._eq_cache: dict = {}
        self._pool = mj_rollout.Rollout(nthread=self.nthread if self.nthread > 1 else 0)
        self._out = None   # reused rollout output buffers (state, sensordata)
        self.marker_perm = self._reference_marker_order()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None

    def __enter__(self) -> "BatchSimulator":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):  # pragma: no cover
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass

    # ------------------------------------------------------------------ helpers
    def rest_ctrl(self) -> np.ndarray:
        return self.rig.ctrl_from_servo(0.0, 0.0, 0.0, self.params.arm.gripper_closed_angle)

    def _reference_marker_order(self) -> np.ndarray:
        """Marker ids from a reference frame: the rig at rest holding the empty container."""
        p = self.params
        lab = "coor1" if self.container == "cross" else "0"
        spec = TrialSpec.make(self.container, 0.0, lab, params=p)
        m = self.rig.trial_model(spec)
        d = mujoco.MjData(m)
        q = static_equilibrium(m, d, self.rest_ctrl())
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        pts = d.sensordata[self.rig.layout.markers].reshape(-1, 3)
        return marker_order(self.camera, pts)

    def rest_pose(self, m: mujoco.MjModel, spec: TrialSpec, holding: bool = True) -> np.ndarray:
        """Rest qpos of trial model m, holding the container's weight or (holding=False) before the
        grasp, the container weightless in the open fingers. Chord Newton from the nominal rig's
        rest pose for this spec (cached; a deterministic function of the spec), so a trial's
        result never depends on which trials were simulated before it."""
        key = (holding, spec.payload_mass_g if holding else 0.0, spec.label, spec.grasp_cell, spec.radius)
        d = self._datas[0]
        if not holding:
            m = m.__copy__()
            set_holding_masses(self.rig, m, False, spec)
        hit = self._eq_cache.get(key)
        if hit is None:
            m0 = self.rig.trial_model(spec)
            if not holding:
                set_holding_masses(self.rig, m0, False, spec)
            q0 = static_equilibrium(m0, d, self.rest_ctrl())
            hit = self._eq_cache[key] = (q0, equilibrium_jacobian(m0, d, self.rest_ctrl(), q0))
        q0, j0 = hit
        # chord Newton with the nominal rig's Jacobian (the trial's build/grasp variations are
        # small): one forward pass per iteration instead of nv + 1
        return static_equilibrium_chord(m, d, self.rest_ctrl(), q0, j0)

    def _lift(self, models: list, states: np.ndarray) -> tuple[np.ndarray, int]:
        """Roll the trials through the lift stages in which the table still carries part of the
        container's weight (gravity compensation = TimingParams.lift_support). Returns the states
        after them and how many steps they took (every trial the same)."""
        t = self.params.timing
        n = int(round(t.lift_s / t.timestep))
        support = t.lift_support(np.arange(n))
        b = self.rig.container_body
        done = 0
        while done < n and support[done] > 0:
            k = done + int(np.sum(support[done:] == support[done]))   # end of this stage
            for m in models:   # in place (copies cost more than the stage's physics)
                m.body_gravcomp[b] = support[done]
            out = np.empty((len(models), k - done, self.rig.nstate))
            ctrl = np.tile(self.rest_ctrl(), (len(models), k - done, 1))
            self._pool.rollout(models, self._datas, states, ctrl, nstep=k - done, state=out)
            states = out[:, -1].copy()
            done = k
        for m in models:   # lifted: the arm carries all of it
            m.body_gravcomp[b] = 0.0
        return states, done

    def grasp_steps(self, dr: TrialDraws) -> int:
        """Steps from the grasp (the payload's weight comes on the arm) to the trial's first
        sample: the grasp-to-shake time of the primitives (timing.load_age_s, the draw's)."""
        t = self.params.timing
        age = t.load_age_s if dr.load_age_s is None else dr.load_age_s
        return int(round(min(age, self.max_load_age_s) / t.timestep))

    @property
    def max_load_age_s(self) -> float:
        """The longest grasp-to-shake time simulated (3 std above the nominal one)."""
        t, v = self.params.timing, self.params.variability
        return t.load_age_s + 3.0 * v.load_age_jitter_s

    def frame_grid(self, start_sample: int, nstep: int) -> tuple[np.ndarray, np.ndarray]:
        """Global camera frames whose exposure step lies in [start, start + nstep)."""
        per = 1.0 / (self.params.camera.rate_hz * self.params.timing.timestep)  # steps per frame
        k0 = int(math.floor(start_sample / per)) - 1
        k1 = int(math.ceil((start_sample + nstep) / per)) + 1
        k = np.arange(max(k0, 0), k1)
        steps = np.floor(k * per + 0.5).astype(np.int64)
        ok = (steps >= start_sample) & (steps < start_sample + nstep)
        return k[ok], steps[ok] - start_sample

    # ------------------------------------------------------------------ main API
    def simulate(self, specs: Sequence[TrialSpec], seed: int, first_index: int = 0,
                 start_sample: int = 0, chunk: int = 64, nominal: bool = False,
                 sensors: Iterable[str] = ("gauges", "markers"),
                 progress: Callable[[int], None] | None = None) -> list[TrialData]:
        """Simulate trials ``first_index ...`` of dataset ``seed`` (see iter_simulate)."""
        return list(self.iter_simulate(specs, seed, first_index, start_sample, chunk, nominal,
                                       sensors, progress))

    def iter_simulate(self, specs: Sequence[TrialSpec], seed: int, first_index: int = 0,
                      start_sample: int = 0, chunk: int = 64, nominal: bool = False,
                      sensors: Iterable[str] = ("gauges", "markers"),
                      progress: Callable[[int], None] | None = None) -> Iterator[TrialData]:
        """Yield TrialData for each spec, rolling out ``chunk`` trials at a time.

        seed         dataset seed; trial i's variability comes from (seed, first_index + i)
        nominal      no variability at all (ideal rig, noise-free sensors; for physics tests)
        sensors      subset of {"gauges", "markers"} to compute
        progress     called with the number of trials finished after each chunk
        """
        sensors = set(sensors)
        _check(sensors <= {"gauges", "markers"}, f"unknown sensors {sensors - {'gauges', 'markers'}}")
        specs = list(specs)
        p = self.params
        nstep = p.timing.nstep
        for c0 in range(0, len(specs), chunk):
            part = specs[c0:c0 + chunk]
            idx = [first_index + c0 + j for j in range(len(part))]
            draws = [nominal_draws(p) if nominal else trial_draws(p, self.build, seed, i, self.container)
                     for i in idx]
            models, states, ctrls, pres = [], [], [], []
            npre = int(round(self.max_load_age_s / p.timing.timestep))
            for spec, dr in zip(part, draws):
                _check(spec.container == self.container,
                       f"trial container {spec.container!r} != simulator's {self.container!r}")
                m = self.rig.trial_model(spec, dr.stiffness_scale, dr.grasp_scale,
                                         dr.grasp_offset, dr.yaw_rad)
                # The trial starts where the live one does: at the grasp, the arm at its unloaded
                # rest with the container level in the fingers, the sway the approach left, and
                # the creases unloaded; the payload's weight comes on and the arm swings, sags and
                # creeps for the grasp-to-shake time (pre) before the trial's first sample.
                q = self.rest_pose(m, spec, holding=False)
                d = self._datas[0]
                d.qpos[:] = q
                d.qvel[:] = 0
                d.qpos[self.rig.module_qpos.ravel()] += dr.dq0.ravel()
                d.qvel[self.rig.module_dofs.ravel()] += dr.dv0.ravel()
                d.time = 0.0
                d.ctrl[:] = self.rest_ctrl()
                st = np.empty(self.rig.nstate)
                mujoco.mj_getState(m, d, st, mujoco.mjtState.mjSTATE_FULLPHYSICS)
                pre = self.grasp_steps(dr)
                shake, s0, s1 = impulse_command(p, dr, nstep)
                ctrl = np.empty((npre + nstep, m.nu))
                ctrl[:] = self.rest_ctrl()
                ctrl[pre:pre + nstep, 0] = shake
                models.append(m)
                states.append(st)
                ctrls.append(ctrl)
                pres.append(pre)
            # the lift: the container's weight comes on the arm in stages (the table carries the
            # rest), each stage a short rollout from the previous one's last state
            states, lifted = self._lift(models, np.asarray(states))
            # Output buffers are reused across calls: fresh ones (~250 MB per 64 trials) cost
            # more in page faults than a good part of the physics.
            n = len(models)
            ctrls = [c[lifted:] for c in ctrls]
            pres = [pp - lifted for pp in pres]
            ntot = npre - lifted + nstep
            if self._out is None or self._out[0].shape[0] < n or self._out[0].shape[1] != ntot:
                self._out = (np.empty((n, ntot, self.rig.nstate)), np.empty((n, ntot, models[0].nsensordata)))
            state_out, sens_out = self._out[0][:n], self._out[1][:n]
            self._pool.rollout(models, self._datas, np.asarray(states), np.asarray(ctrls), nstep=ntot,
                               state=state_out, sensordata=sens_out)
            sens = sens_out
            for j, (spec, dr) in enumerate(zip(part, draws)):
                pre = pres[j]
                yield self._postprocess(idx[j], spec, dr, sens[j, pre:pre + nstep], ctrls[j][pre:pre + nstep],
                                        start_sample + (c0 + j) * nstep, sensors, nominal, pre)
            if progress is not None:
                progress(len(part))

    # ------------------------------------------------------------------ sensors
    def _postprocess(self, index: int, spec: TrialSpec, dr: TrialDraws, sd: np.ndarray,
                     ctrl: np.ndarray, s0: int, sensors: set, nominal: bool, pre: int = 0) -> TrialData:
        p, lay, rig = self.params, self.rig.layout, self.rig
        t = p.timing
        nstep = sd.shape[0]
        dt = t.timestep
        tt = (np.arange(nstep) + pre) * dt   # sensor drift counts from the grasp (as live)
        rng = np.random.default_rng(dr.noise_seed)
        n = p.arm.n_modules
        gauges = None
        if "gauges" in sensors:
            q = sd[:, lay.joints].reshape(nstep, n, 3)
            e = self.gauge_model.strain(q)
            noise = (0.0 if nominal else
                     p.gauges.noise_v * rng.standard_normal(e.shape))
            gauges = self.gauge_model.volts(e, tt, dr.gauge_offset, dr.gauge_drift, dr.gauge_gain, noise)
        frames, fsteps = self.frame_grid(s0, nstep)
        xy = vis = None
        if "markers" in sensors:
            pts = sd[fsteps][:, lay.markers].reshape(len(fsteps), -1, 3)[:, self.marker_perm]
            uv, front = self.camera.project(pts)
            ft = (fsteps + pre) * dt   # the tracker's drift counts from the grasp (as live)
            uv = uv + dr.cam_shift + dr.cam_drift * ft[:, None, None] + dr.cam_marker_offset[self.marker_perm]
            if not nominal:
                uv = uv + p.camera.pixel_noise_px * rng.standard_normal(uv.shape)
            vis = self.camera.visible(uv, front)
            uv = np.where(vis[..., None], uv, np.nan)
            xy = uv.reshape(len(fsteps), -1).astype(np.float32)
        a = p.arm
        servo = np.empty((nstep, 4), np.float32)
        servo[:, 0] = sd[:, lay.shake]
        servo[:, 1] = 0.0  # side servos at their rest angle (tendons slack)
        servo[:, 2] = 0.0
        servo[:, 3] = sd[:, lay.jaw] / a.jaw_travel * a.gripper_closed_angle
        cx = sd[:, lay.container_x]
        tilt = np.degrees(np.arcsin(np.clip(-cx[:, 2], -1, 1))).astype(np.float32)
        shake_start = int(round(t.rest_s / dt))
        shake_end = shake_start + int(round(t.impulse_s / dt))
        w0 = shake_end + int(round(t.window_delay_s / dt))
        w1 = w0 + int(round(t.window_s / dt))
        return TrialData(index, spec, s0, nstep, dt, gauges, frames, fsteps, xy, vis, servo,
                         sd[:, lay.com].astype(np.float32), tilt, shake_start, shake_end, w0, w1,
                         spec.grasp_cell, dr)
