"""Batch generation of many trials with ``mujoco.rollout`` (one thread per core).

A trial is ``params.timing.nstep`` gauge samples (1 ms each); the physics steps every
``timing.physics_dt`` (2 ms) and the samples between its steps are interpolated (resample.py)::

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
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from . import _gl  # noqa: F401
from .model import (
    RigModel,
    check_stable,
    equilibrium_jacobian,
    set_holding_masses,
    static_equilibrium,
    static_equilibrium_chord,
)
from .params import SimParams, TrialSpec, check
from .resample import hermite, linear, step_position
from .sensors import GaugeModel, PinholeCamera, marker_order
from .variability import BuildDraws, TrialDraws, build_draws, nominal_draws, reshake_draws, trial_draws

import mujoco
from mujoco import rollout as mj_rollout

#: trials of this many chunks are rolled out in the order of their grasp-to-shake times
SORT_CHUNKS = 4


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
        """The readout window's steps within the trial (window_start_step:window_end_step)."""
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
        self._prep_data = mujoco.MjData(self.rig.model)   # the main thread's (rest poses, states)
        self._bufs: dict = {}   # reused rollout output buffers, two slots (see _buffer)
        self.marker_perm = self._reference_marker_order()
        # the sensordata columns read at every sample: shake, jaw, container x axis, object COM
        lay = self.rig.layout
        self._aux_cols = np.r_[lay.shake, lay.jaw, np.arange(lay.container_x.start, lay.container_x.stop),
                               np.arange(lay.com.start, lay.com.stop)]

    def close(self) -> None:
        """Shut the rollout thread pool down (leaving a ``with`` block does); again does nothing."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None

    def __enter__(self) -> BatchSimulator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):  # pragma: no cover
        try:
            self.close()
        except Exception:
            pass

    # ------------------------------------------------------------------ helpers
    def rest_ctrl(self) -> np.ndarray:
        """Actuator controls of the rig at rest: shake and side servos at 0, gripper closed."""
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
        """Rest qpos of a trial model, holding the container's weight or before the grasp.

        Chord Newton from the nominal rig's rest pose for this spec (cached; a deterministic
        function of the spec), so a trial's result never depends on which trials were simulated
        before it.

        Args:
            m: the trial model (RigModel.trial_model), holding its container. For holding=False
                it is released for the solve and given back holding: the two set_holding_masses
                calls are exact inverses, cheaper than a model copy.
            spec: the trial.
            holding: True: the arm carries the container; False: before the grasp, the
                container weightless in the open fingers.

        Returns:
            The rest qpos (nq,).
        """
        key = (holding, spec.payload_mass_g if holding else 0.0, spec.label, spec.grasp_cell, spec.radius)
        d = self._prep_data
        hit = self._eq_cache.get(key)
        if hit is None:
            m0 = self.rig.trial_model(spec)
            if not holding:
                set_holding_masses(self.rig, m0, False, spec)
            q0 = static_equilibrium(m0, d, self.rest_ctrl())
            hit = self._eq_cache[key] = (q0, equilibrium_jacobian(m0, d, self.rest_ctrl(), q0))
        q0, j0 = hit
        if holding:
            return static_equilibrium_chord(m, d, self.rest_ctrl(), q0, j0)
        set_holding_masses(self.rig, m, False, spec)
        try:
            # chord Newton with the nominal rig's Jacobian (the trial's build/grasp variations are
            # small): one forward pass per iteration instead of nv + 1
            return static_equilibrium_chord(m, d, self.rest_ctrl(), q0, j0)
        finally:
            set_holding_masses(self.rig, m, True, spec)

    def _lift(self, models: list, states: np.ndarray) -> tuple[np.ndarray, int]:
        """Roll the trials through the lift stages in which the table carries part of the weight.

        The table's share is gravity compensation of the container (TimingParams.lift_support).
        Returns the states after them and how many physics steps they took (every trial the
        same).
        """
        t = self.params.timing
        n = int(round(t.lift_s / t.physics_dt))
        support = t.lift_support(np.arange(n) * t.samples_per_step)
        b = self.rig.container_body
        done = 0
        while done < n and support[done] > 0:
            k = done + int(np.sum(support[done:] == support[done]))   # end of this stage
            for m in models:   # in place (copies cost more than the stage's physics)
                m.body_gravcomp[b] = support[done]
            out = np.empty((len(models), k - done, self.rig.nstate))
            ctrl = np.tile(self.rest_ctrl(), (len(models), k - done, 1))
            self._pool.rollout(models, self._datas, states, ctrl, nstep=k - done, state=out)
            check_stable(self._datas, t.physics_dt)
            states = out[:, -1].copy()
            done = k
        for m in models:   # lifted: the arm carries all of it
            m.body_gravcomp[b] = 0.0
        return states, done

    def grasp_steps(self, dr: TrialDraws) -> int:
        """Steps from the grasp (the payload's weight comes on the arm) to the trial's first sample.

        That is the grasp-to-shake time of the primitives (timing.load_age_s, the draw's).

        Args:
            dr: the trial's draws (its load_age_s; None means timing.load_age_s).

        Returns:
            The time in gauge samples (the age capped at max_load_age_s).
        """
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
        """Yield TrialData for each spec (in order), rolling out ``chunk`` trials at a time.

        seed         dataset seed; trial i's variability comes from (seed, first_index + i)
        nominal      no variability at all (ideal rig, noise-free sensors; for physics tests)
        sensors      subset of {"gauges", "markers"} to compute
        progress     called with the number of trials finished after each chunk

        A trial's result depends only on (seed, index, spec), never on the chunking: the trials
        of up to SORT_CHUNKS chunks are rolled out in the order of their grasp-to-shake times
        (a rollout runs as long as its longest trial), and the next chunk's physics runs in a
        worker thread while this one's sensors are computed (the rollout releases the GIL).
        """
        for shakes in self._iter_grasps(specs, seed, first_index, start_sample, chunk, nominal, sensors,
                                        progress, 1):
            yield shakes[0]

    def iter_reshake(self, specs: Sequence[TrialSpec], seed: int, shakes: int, first_index: int = 0,
                     start_sample: int = 0, chunk: int = 16, nominal: bool = False,
                     sensors: Iterable[str] = ("gauges", "markers"),
                     progress: Callable[[int], None] | None = None) -> Iterator[list[TrialData]]:
        """Yield, for each spec (in order), ``shakes`` trials of one grasp: the sequencer's re-shake.

        The container is grasped once; shake k (0-based) starts k trial lengths
        (``timing.nstep`` samples) after the first one, which is trial i of :meth:`iter_simulate`
        (the same gauges; the same camera frames as long as a trial is a whole number of frame
        periods, as the default 3.3 s at 30 Hz). In between the arm keeps holding it: the previous shake's ringdown,
        the crease creep and the gauges' drift carry on in the one simulation. Every shake has
        its own impulse draws and sensor noise (variability.reshake_draws); what belongs to the
        grasp is the trial's.

        Args:
            specs: one spec per grasp.
            seed: the dataset seed.
            shakes: shakes per grasp (>= 1).
            first_index: grasp i's variability comes from (seed, first_index + i).
            start_sample: shake k of grasp i occupies global samples
                ``start_sample + (i * shakes + k) * nstep``.
            chunk: grasps rolled out at a time (smaller than iter_simulate's: each is longer).
            nominal: no variability at all (ideal rig, noise-free sensors).
            sensors: subset of {"gauges", "markers"} to compute.
            progress: called with the number of grasps finished after each chunk.

        Yields:
            A list of ``shakes`` TrialData per spec (their ``index`` is the grasp's).

        Raises:
            ValueError: shakes < 1.
        """
        check(int(shakes) >= 1, f"shakes must be >= 1, got {shakes}")
        yield from self._iter_grasps(specs, seed, first_index, start_sample, chunk, nominal, sensors,
                                     progress, int(shakes))

    def _iter_grasps(self, specs, seed, first_index, start_sample, chunk, nominal, sensors, progress,
                     shakes: int) -> Iterator[list[TrialData]]:
        sensors = set(sensors)
        check(sensors <= {"gauges", "markers"}, f"unknown sensors {sensors - {'gauges', 'markers'}}")
        specs = list(specs)
        for spec in specs:
            check(spec.container == self.container,
                   f"trial container {spec.container!r} != simulator's {self.container!r}")
        p = self.params
        chunk = max(1, int(chunk))
        draws = [nominal_draws(p) if nominal else trial_draws(p, self.build, seed, first_index + i, self.container)
                 for i in range(len(specs))]
        shake_draws = [[dr if nominal else reshake_draws(p, dr, seed, first_index + i, k) for k in range(shakes)]
                       for i, dr in enumerate(draws)]
        pres = np.array([self.grasp_steps(dr) for dr in draws], np.int64)
        window = chunk * SORT_CHUNKS
        order = np.concatenate([w0 + np.argsort(pres[w0:w0 + window], kind="stable")
                                for w0 in range(0, len(specs), window)]) if specs else np.array([], int)
        groups = [order[c0:c0 + chunk] for c0 in range(0, len(specs), chunk)]
        done: dict[int, list[TrialData]] = {}
        nxt = 0
        nstep = p.timing.nstep

        def prepare(members):
            return self._prepare([specs[i] for i in members], [shake_draws[i] for i in members], pres[members])

        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="s2l-rollout") as worker:
            jobs = [None, None]   # (future, prepared) per output buffer slot
            if groups:
                prep = prepare(groups[0])
                jobs[0] = (worker.submit(self._physics, prep, 0), prep)
            for g, members in enumerate(groups):
                fut, prep = jobs[g % 2]
                nprep = prepare(groups[g + 1]) if g + 1 < len(groups) else None   # rolled out while this chunk is read
                phys = fut.result()
                if nprep is not None:
                    jobs[(g + 1) % 2] = (worker.submit(self._physics, nprep, (g + 1) % 2), nprep)
                for j, i in enumerate(members):
                    i = int(i)
                    done[i] = [self._read(first_index + i, specs[i], shake_draws[i][k], int(pres[i]) + k * nstep,
                                          prep, phys, j, start_sample + (i * shakes + k) * nstep, sensors, nominal)
                               for k in range(shakes)]
                if progress is not None:
                    progress(len(members))
                while nxt in done:
                    yield done.pop(nxt)
                    nxt += 1

    def _prepare(self, part: list, draws: list, pres: np.ndarray) -> dict:
        """The trial models, their states at the grasp and their controls (main thread).

        ``draws`` holds per trial the draws of each of its shakes (the first is the grasp's).
        """
        p = self.params
        nstep = p.timing.nstep
        npre = int(pres.max())
        nshake = len(draws[0])
        models, states, ctrls = [], [], []
        d = self._prep_data
        for spec, shake_draws, pre in zip(part, draws, pres):
            dr = shake_draws[0]
            m = self.rig.trial_model(spec, dr.stiffness_scale, dr.grasp_scale,
                                     dr.grasp_offset, dr.yaw_rad)
            # The trial starts where the live one does: at the grasp, the arm at its unloaded
            # rest with the container level in the fingers, the sway the approach left, and
            # the creases unloaded; the payload's weight comes on and the arm swings, sags and
            # creeps for the grasp-to-shake time (pre) before the trial's first sample.
            q = self.rest_pose(m, spec, holding=False)
            d.qpos[:] = q
            d.qvel[:] = 0
            d.qpos[self.rig.module_qpos.ravel()] += dr.dq0.ravel()
            d.qvel[self.rig.module_dofs.ravel()] += dr.dv0.ravel()
            d.time = 0.0
            d.ctrl[:] = self.rest_ctrl()
            st = np.empty(self.rig.nstate)
            mujoco.mj_getState(m, d, st, mujoco.mjtState.mjSTATE_FULLPHYSICS)
            ctrl = np.empty((npre + nshake * nstep, m.nu))
            ctrl[:] = self.rest_ctrl()
            for k, drk in enumerate(shake_draws):
                a = pre + k * nstep
                ctrl[a:a + nstep, 0] = impulse_command(p, drk, nstep)[0]
            models.append(m)
            states.append(st)
            ctrls.append(ctrl)
        return {"models": models, "states": np.asarray(states), "ctrls": ctrls, "npre": npre,
                "nsamples": nshake * nstep}

    def _physics(self, prep: dict, slot: int) -> dict:
        """The lift, then every trial to the physics step after its last sample.

        The trial with the longest grasp-to-shake time sets the length; physics step
        `lifted + k` applies the control of its first sample. Runs in the worker thread; writes
        output buffer slot.
        """
        t = self.params.timing
        r = t.samples_per_step
        models = prep["models"]
        states, lifted = self._lift(models, prep["states"])
        n, last = len(models), prep["npre"] + prep["nsamples"] - 1
        nphys = last // r + 2 - lifted
        at = np.minimum((lifted + np.arange(nphys)) * r, last)
        ctrl = np.asarray([c[at] for c in prep["ctrls"]])
        state_out = self._buffer(slot, 0, (n, nphys, self.rig.nstate))
        sens = self._buffer(slot, 1, (n, nphys, models[0].nsensordata))
        self._pool.rollout(models, self._datas, states, ctrl, nstep=nphys, state=state_out,
                           sensordata=sens)
        check_stable(self._datas, t.physics_dt)
        return {"lifted": lifted, "state": state_out, "sens": sens}

    def _buffer(self, slot: int, which: int, shape: tuple) -> np.ndarray:
        """A C-contiguous view of the reusable output buffer.

        Fresh arrays of ~100 MB per chunk cost more in page faults than a good part of the
        physics.
        """
        size = int(np.prod(shape))
        key = (slot, which)
        if key not in self._bufs or self._bufs[key].size < size:
            self._bufs[key] = np.empty(size)
        return self._bufs[key][:size].reshape(shape)

    def _read(self, index: int, spec: TrialSpec, dr: TrialDraws, pre: int, prep: dict,
              phys: dict, j: int, s0: int, sensors: set, nominal: bool) -> TrialData:
        """Trial j of a rolled-out chunk: its samples read between the physics states."""
        t = self.params.timing
        r, h, nstep = t.samples_per_step, t.physics_dt, t.nstep
        nq = self.rig.model.nq
        k, u = step_position(pre + np.arange(nstep), r)
        k -= phys["lifted"]   # index into the rollout: its step k starts from state k
        check(k[0] >= 1, f"the grasp-to-shake time ({pre} samples) is shorter than the lift")
        # the states the trial's samples lie between: state k + 1 is the rollout's state[k]
        k0, k1 = k[0], k[-1] + 1
        st = phys["state"][j, k0 - 1:k1]
        gmap = self.rig.gauge_qpos_map.T
        gq, gv = st[:, 1:1 + nq] @ gmap, st[:, 1 + nq:1 + 2 * nq] @ gmap
        sd = phys["sens"][j, k0:k1 + 1]
        k = k - k0
        uu = u[:, None]
        q = hermite(gq[k], gv[k], gq[k + 1], gv[k + 1], h, uu)
        ax = sd[:, self._aux_cols]
        aux = linear(ax[k], ax[k + 1], uu)
        frames, fsteps = self.frame_grid(s0, nstep)
        mk = self.rig.layout.markers
        kf, uf = k[fsteps], u[fsteps, None]
        pts = linear(sd[kf, mk], sd[kf + 1, mk], uf)
        return self._postprocess(index, spec, dr, q, aux, frames, fsteps, pts, s0, sensors, nominal, pre)

    # ------------------------------------------------------------------ sensors
    def _postprocess(self, index: int, spec: TrialSpec, dr: TrialDraws, q: np.ndarray,
                     aux: np.ndarray, frames: np.ndarray, fsteps: np.ndarray, pts: np.ndarray,
                     s0: int, sensors: set, nominal: bool, pre: int = 0) -> TrialData:
        """The sensors' view of one trial.

        q (nstep, 3 n_modules) gauge coordinates, aux (nstep, 8) the _aux_cols, pts (frames,
        3 n_markers) marker positions at the frames.
        """
        p = self.params
        t = p.timing
        nstep = q.shape[0]
        dt = t.timestep
        tt = (np.arange(nstep) + pre) * dt   # sensor drift counts from the grasp (as live)
        rng = np.random.default_rng(dr.noise_seed)
        n = p.arm.n_modules
        gauges = None
        if "gauges" in sensors:
            e = self.gauge_model.strain(q.reshape(nstep, n, 3))
            noise = (0.0 if nominal else
                     p.gauges.noise_v * rng.standard_normal(e.shape, dtype=np.float32))
            gauges = self.gauge_model.volts(e, tt, dr.gauge_offset, dr.gauge_drift, dr.gauge_gain, noise)
        xy = vis = None
        if "markers" in sensors:
            uv, front = self.camera.project(pts.reshape(len(fsteps), -1, 3)[:, self.marker_perm])
            ft = (fsteps + pre) * dt   # the tracker's drift counts from the grasp (as live)
            uv = uv + dr.cam_shift + dr.cam_drift * ft[:, None, None] + dr.cam_marker_offset[self.marker_perm]
            if not nominal:
                uv = uv + p.camera.pixel_noise_px * rng.standard_normal(uv.shape)
            vis = self.camera.visible(uv, front)
            uv = np.where(vis[..., None], uv, np.nan)
            xy = uv.reshape(len(fsteps), -1).astype(np.float32)
        a = p.arm
        servo = np.empty((nstep, 4), np.float32)
        servo[:, 0] = aux[:, 0]
        servo[:, 1] = 0.0  # side servos at their rest angle (tendons slack)
        servo[:, 2] = 0.0
        servo[:, 3] = aux[:, 1] / a.jaw_travel * a.gripper_closed_angle
        cx = aux[:, 2:5]
        tilt = np.degrees(np.arcsin(np.clip(-cx[:, 2], -1, 1))).astype(np.float32)
        shake_start = int(round(t.rest_s / dt))
        shake_end = shake_start + int(round(t.impulse_s / dt))
        w0 = shake_end + int(round(t.window_delay_s / dt))
        w1 = w0 + int(round(t.window_s / dt))
        return TrialData(index, spec, s0, nstep, dt, gauges, frames, fsteps, xy, vis, servo,
                         aux[:, 5:8].astype(np.float32), tilt, shake_start, shake_end, w0, w1,
                         spec.grasp_cell, dr)
