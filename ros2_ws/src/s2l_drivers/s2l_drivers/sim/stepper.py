"""Step-wise real-time API of the simulated rig (for the live sim node of a later issue).

    sim = RigSim(SimParams.default("bending"), "bar", seed=0)
    sim.set_object(payload_mass_g=60, label="+4")   # what is in the bar (the hidden truth)
    sim.set_targets(gripper=sim.gripper_closed)     # close the gripper: it grasps at grasp_cell
    out = sim.step(500)                              # 0.5 s: lift and settle
    ev = sim.start_impulse()                         # the fixed shake; ev.shake_end_sample ...
    out = sim.step(3200)                             # ringdown
    out.gauges            # (n, 12) float32 [V], out.first_sample_index
    out.frames            # camera frames that fell into these steps (MarkerFrame content)
    sim.servo_positions() # {"shake":..., "bend_left":..., "bend_right":..., "gripper":...} [rad]
    sim.truth()           # COM, tilt, label, grasp cell
    sim.set_targets(gripper=0.0); sim.step(300)     # release: the bar is set down
    table = side_servo_table()                       # {n: {"servo": ..., "angle": rad}}
    sim.set_targets(bend_right=table[2]["angle"]); sim.step(1500)  # bend the arm 2 cells over ...
    sim.set_targets(gripper=sim.gripper_closed); sim.step(800)  # regrasp: tilt ~43 -> ~21.5 deg
    # (or teleport: sim.grasp_cell += 2.0 before closing)

Servo commands are angles [rad]; each hobby servo slews toward its command at its rated speed
(the JointState reports the servo angle). Closing the gripper beyond 90 % of its closed angle
grasps the container at ``grasp_cell`` (the bar's cell under the gripper; o = payload cell -
grasp cell); opening it below that sets the container down (its weight is then carried by the
table: the arm no longer carries its weight). The set-down bar stays where it was released (on a
support under the unloaded arm's gripper): when the gripper closes again, ``grasp_cell`` moves by
the gripper's sideways displacement since the release (the world x of the grasp point, e.g. from
bending the arm with a side servo), snapped to whole cells (the bar has a grasp adapter per cell)
and clamped to the bar. ``side_servo_table()`` tabulates the side-servo angle that displaces the
gripper by n cells.
(Simplification: the released container stays attached to the gripper in the MuJoCo model,
gravity-compensated, so it moves with the arm on rendered images while it is "set down".)
Each grasp draws new grasp and sensor variability from (seed, grasp count), the same generator as
the batch trials, and uses all of it as a batch trial does: the shake servo's throw is scaled by
the draw's impulse_gain, and the grasp adds the draw's residual sway dq0/dv0 (a batch trial starts
at its grasp too: batch.py). A further shake of the same grasp (the sequencer's re-shake) draws
the servo command's scatter again (variability.reshake_draws, as BatchSimulator.iter_reshake):
a shake is the shake servo's command leaving its rest (set_targets, as rig_sim drives it) or
start_impulse.
One sample = 1 ms = one gauge sample; the physics steps every 2 ms (timing.physics_dt) on the global
sample grid and the samples in between are interpolated as in batch.py; the camera samples the
global 30 Hz grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import _gl  # noqa: F401
from .batch import BatchSimulator  # noqa: F401  (re-exported convenience)
from .model import RigModel, check_stable, set_holding_masses, static_equilibrium
from .params import SERVO_NAMES, SimParams, TrialSpec, bar_label, check
from .resample import hermite, linear
from .sensors import GaugeModel, PinholeCamera, Renderer, marker_order
from .variability import build_draws, nominal_draws, reshake_draws, trial_draws

import mujoco

#: a shake servo command beyond this [rad] has left the rest: a shake starts (the rest is 0 up to
#: the servo map's quarter-microsecond rounding)
SHAKE_REST_RAD = 1e-3


@dataclass
class CameraFrame:
    """One camera frame of the live rig: the projected markers (MarkerFrame content), an image."""

    frame_index: int
    sample_index: int       # exposure at this sample (stamp = epoch + sample * dt)
    stamp_ns: int
    xy: np.ndarray          # (2 * n_markers,) float32 [px], NaN when not visible
    visible: np.ndarray     # (n_markers,) bool
    image: np.ndarray | None = None   # (H, W, 3) uint8 RGB of this exposure (step(render=True))


@dataclass
class StepOutput:
    """What RigSim.step returns: the steps' gauge samples and camera frames, the servo angles."""

    first_sample_index: int
    gauges: np.ndarray      # (n, n_gauges) float32 [V]
    frames: list = field(default_factory=list)   # CameraFrame
    servo: np.ndarray | None = None              # (4,) servo angles at the end [rad]


@dataclass
class ImpulseEvents:
    """Samples of a shake's trial events (RigSim.start_impulse): SHAKE_START, SHAKE_END, WINDOW_END."""

    shake_start_sample: int
    shake_end_sample: int
    window_end_sample: int


class RigSim:
    """The simulated rig advanced step by step (1 ms), with servos, gauges and the camera.

    It starts at rest, the gripper open and the container set down under the straight arm.

    Args:
        params: the rig (default: the bending arm's calibrated defaults).
        container: "cross" or "bar".
        seed: seeds each grasp's variability (trial draws of (seed, 10000 + grasp count)) and
            the sensor noise.
        noise: False: nominal draws at every grasp and noise-free sensors.
        spec: the container's initial contents (default: empty, at "coor1" or o = 0).
        render_samples: multisample anti-aliasing of render(); 0 (off) renders ~4x faster
            in software GL (llvmpipe) than the MJCF's default 4, with the same marker centroids
            (bench/bench_drivers.py: 0.71 px median error either way).
    """

    def __init__(self, params: SimParams | None = None, container: str = "bar", seed: int = 0,
                 noise: bool = True, spec: TrialSpec | None = None, render_samples: int = 0):
        self.params = (params or SimParams.default("bending")).validate()
        p = self.params
        self.container = container
        self.rig = RigModel(p, container)
        self.gauge_model = GaugeModel(p)
        self.camera = PinholeCamera(p)
        self.build = build_draws(p)
        self.seed = int(seed)
        self.noise = bool(noise)
        self.render_samples = int(render_samples)
        self.dt = p.timing.timestep
        self.dt_ns = int(round(self.dt * 1e9))
        self._rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(4,)))
        self.spec = spec or TrialSpec.make(container, 0.0, "coor1" if container == "cross" else "0",
                                           params=p)
        self.grasp_cell = self.spec.grasp_cell
        self.m = self.rig.trial_model(self.spec, self.build.stiffness_scale, self.build.grasp_scale)
        set_holding_masses(self.rig, self.m, False, self.spec)
        self.d = mujoco.MjData(self.m)
        self.holding = False
        self.n_grasps = 0
        self.draws = nominal_draws(p)
        self._grasp_draws, self._shakes_this_grasp = self.draws, 0   # the grasp's; shakes since it
        self._grasp_sample = 0
        #: how long the shake servo's last command stayed out of its rest [s] (nan: none yet): the
        #: outward phase of the impulse the rig received (the primitive's is 70 ms; a live one is
        #: longer when servo_driver's return command comes late)
        self.last_shake_out_s = math.nan
        self._shake_left_sample: int | None = None
        self._lift_steps = int(round(p.timing.lift_s / self.dt))
        a = p.arm
        self.gripper_closed = a.gripper_closed_angle
        self._speed = np.array([a.shake_speed, a.bend_speed, a.bend_speed, a.gripper_speed])
        self.cmd = np.zeros(4)
        self.servo = np.zeros(4)
        self._shake_schedule: list[tuple[int, float]] = []
        self.sample = 0
        per = 1.0 / (p.camera.rate_hz * self.dt)
        self._frame_per = per
        self._next_frame = 0
        self._frame_step = 0
        q = static_equilibrium(self.m, self.d, self._ctrl())
        self.d.qpos[:] = q
        self.d.ctrl[:] = self._ctrl()
        mujoco.mj_forward(self.m, self.d)
        # marker ids from the reference frame (same as the batch generator)
        self.marker_perm = marker_order(self.camera, self.d.sensordata[self.rig.layout.markers].reshape(-1, 3))
        self._renderer = None
        # the physics step in progress (stepper.step): its first sample, the state it started
        # from (qpos, qvel) and the gauge coordinates and marker positions at both ends
        self._h = p.timing.physics_dt
        self._q0 = None
        self._step_sample = 0
        self._scratch = None
        self._g0 = self._g1 = self._gauge_state()
        self._mk0 = self._mk1 = None
        self._grasp_body = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_BODY, "grasp")
        # the container starts set down under the straight arm: the first close grasps it at
        # grasp_cell; later closes are relative to where the gripper let go of it
        self._release_x = self._unloaded_grasp_x()
        self.grasp_clamped = 0   # closes beyond the bar's end cell (clamped to it)

    # ------------------------------------------------------------------ commands
    def set_targets(self, shake: float | None = None, bend_left: float | None = None,
                    bend_right: float | None = None, gripper: float | None = None) -> None:
        """Servo commands [rad] (None keeps a command)."""
        for i, v in enumerate((shake, bend_left, bend_right, gripper)):
            if v is not None:
                check(math.isfinite(v), f"servo {SERVO_NAMES[i]} target must be finite")
                if i == 0 and self._time_shake_command(v):
                    self._new_shake()   # the shake servo leaves its rest: a shake (live: servo-driven)
                self.cmd[i] = float(v)

    def _time_shake_command(self, v: float) -> bool:
        """Time the shake command leaving its rest and coming back, as it becomes ``v``.

        Sets last_shake_out_s when it comes back; returns True when it leaves the rest now.
        """
        if abs(self.cmd[0]) <= SHAKE_REST_RAD < abs(v):
            self._shake_left_sample = self.sample
            return True
        if abs(v) <= SHAKE_REST_RAD < abs(self.cmd[0]) and self._shake_left_sample is not None:
            self.last_shake_out_s = (self.sample - self._shake_left_sample) * self.dt
            self._shake_left_sample = None
        return False

    def _new_shake(self) -> None:
        """A shake starts: a re-shake of the same grasp draws the servo command's scatter again."""
        if not self.holding:
            return
        if self._shakes_this_grasp and self.noise:
            self.draws = reshake_draws(self.params, self._grasp_draws, self.seed, 10_000 + self.n_grasps,
                                       self._shakes_this_grasp)
        self._shakes_this_grasp += 1

    def set_object(self, payload_mass_g: float, label, grasp_cell: float | None = None,
                   radius: str = "outer") -> None:
        """Put the hidden payload into the container (only while it is not held)."""
        check(not self.holding, "open the gripper (set the container down) before changing its contents")
        gc = self.grasp_cell if grasp_cell is None else grasp_cell
        self.spec = TrialSpec.make(self.container, payload_mass_g, label, grasp_cell=gc,
                                   radius=radius, params=self.params)
        self.grasp_cell = self.spec.grasp_cell

    def start_impulse(self, amplitude_rad: float | None = None, out_s: float | None = None,
                      start_s: float | None = None) -> ImpulseEvents:
        """Run the fixed impulse profile on the shake servo, starting now or at ``start_s`` (SHAKE_START).

        As a batch trial's (batch.impulse_command): the command goes to +amplitude after the
        draw's servo latency, back to 0 after the outward phase, whose length scatters by the
        draw's jitter; the servo applies the draw's impulse_gain. Live, the simulated Maestro
        calls it when the board's script starts its shake impulse (rig_sim).

        Args:
            amplitude_rad: the command's amplitude (default timing.impulse_amplitude_deg).
            out_s: the nominal outward phase (default the timing's, impulse_out_fraction *
                impulse_s); the draw's jitter is added to it.
            start_s: sim time (time_s) of SHAKE_START, now or later (default: now; a time
                already past is now).

        Returns:
            The samples of SHAKE_START, SHAKE_END and the window's end.
        """
        p = self.params
        t = p.timing
        self._new_shake()
        dr = self.draws
        s0 = self.sample if start_s is None else max(self.sample, int(round(start_s / self.dt)))
        # the draw's outward phase scatters about the timing's; a given out_s moves its centre
        shift = 0.0 if out_s is None else out_s - t.impulse_out_fraction * t.impulse_s
        lat = int(round(dr.latency_s / self.dt))
        out = max(1, int(round((dr.out_s + shift) / self.dt)))
        amp = math.radians(t.impulse_amplitude_deg) if amplitude_rad is None else float(amplitude_rad)
        # (the servo applies dr.impulse_gain)
        self._shake_schedule = [(s0 + lat, amp), (s0 + lat + out, 0.0)]
        end = s0 + int(round(t.impulse_s / self.dt))
        w1 = end + int(round((t.window_delay_s + t.window_s) / self.dt))
        return ImpulseEvents(s0, end, w1)

    @property
    def impulse_active(self) -> bool:
        """Whether start_impulse's profile is still to be played to its end."""
        return bool(self._shake_schedule)

    @property
    def stamp_ns(self) -> int:
        """Sim-clock stamp of the current sample [ns since the Unix epoch]."""
        return self.params.epoch_ns + self.sample * self.dt_ns

    @property
    def time_s(self) -> float:
        """Sim time of the current sample [s] (sample 0 at 0)."""
        return self.sample * self.dt

    # ------------------------------------------------------------------ grasp logic
    def _update_grasp(self) -> None:
        closed = self.servo[3] >= 0.9 * self.gripper_closed
        if closed and not self.holding:
            self._attach()
        elif not closed and self.holding:
            self._detach()

    def grasp_x(self) -> float:
        """World x of the grasp point (between the fingers) [m]."""
        mujoco.mj_kinematics(self.m, self.d)
        return float(self.d.xpos[self._grasp_body][0])

    def _track_grasp_cell(self) -> None:
        """Move grasp_cell by the gripper's displacement along the set-down bar since the release."""
        if self.container != "bar":
            return
        cp = self.params.container
        shift = round((self.grasp_x() - self._release_x) / cp.bar_cell_pitch)
        cell = self.grasp_cell + shift
        h = cp.bar_half_cells
        if abs(cell) > h:
            self.grasp_clamped += 1
            cell = math.copysign(h, cell)
        self.grasp_cell = float(cell)

    def _attach(self) -> None:
        p = self.params
        self._track_grasp_cell()
        self.n_grasps += 1
        self.spec = TrialSpec.make(self.container, self.spec.payload_mass_g, self._label_now(),
                                   grasp_cell=self.grasp_cell, radius=self.spec.radius, params=p)
        self.draws = (trial_draws(p, self.build, self.seed, 10_000 + self.n_grasps, self.container)
                      if self.noise
                      else nominal_draws(p))
        self._grasp_draws, self._shakes_this_grasp = self.draws, 0
        dr = self.draws
        m2 = self.rig.trial_model(self.spec, dr.stiffness_scale, dr.grasp_scale, dr.grasp_offset,
                                  dr.yaw_rad)
        # copy the changed fields into the live model (same sizes; MjData stays valid)
        for f in ("body_pos", "body_quat", "body_mass", "body_inertia", "body_ipos", "body_iquat",
                  "body_gravcomp", "jnt_stiffness", "dof_damping"):
            getattr(self.m, f)[:] = getattr(m2, f)
        gq = self.m.jnt_qposadr[self.rig.grasp_joint_ids]
        self.d.qpos[gq] = 0.0  # the container is picked up level
        self.d.qvel[self.m.jnt_dofadr[self.rig.grasp_joint_ids]] = 0.0
        # the sway the approach left, as a batch trial starts at its grasp (batch.py)
        self.d.qpos[self.rig.module_qpos.ravel()] += dr.dq0.ravel()
        self.d.qvel[self.rig.module_dofs.ravel()] += dr.dv0.ravel()
        self.holding = True
        self._grasp_sample = self.sample

    def _detach(self) -> None:
        set_holding_masses(self.rig, self.m, False, self.spec)
        self.holding = False
        self._release_x = self._unloaded_grasp_x()

    def _unloaded_grasp_x(self) -> float:
        """Grasp-point x of the arm at rest without the container's weight, at the current servos.

        Setting the bar down means lowering it onto a support that takes its weight before the
        fingers open, so the bar lies where the unloaded arm's gripper is (not where the loaded,
        leaning arm had it).
        """
        d = mujoco.MjData(self.m)
        q = static_equilibrium(self.m, d, self._ctrl(), self.d.qpos.copy())
        d.qpos[:] = q
        mujoco.mj_kinematics(self.m, d)
        return float(d.xpos[self._grasp_body][0])

    def _label_now(self) -> str:
        if self.container == "cross":
            return self.spec.label
        o = self.spec.payload_cell - self.grasp_cell
        check(abs(o - round(o)) < 1e-9, f"grasp cell {self.grasp_cell} is not a whole number of "
               "cells from the payload; o must be an integer")
        return bar_label(round(o))

    # ------------------------------------------------------------------ stepping
    def _ctrl(self) -> np.ndarray:
        return self.rig.ctrl_from_servo(*self.servo)

    def step(self, n: int = 1, render: bool = False) -> StepOutput:
        """Advance n samples (n ms); returns the gauge samples and camera frames of these steps.

        The physics steps every timing.physics_dt on the global sample grid (sample % r == 0,
        r = timing.samples_per_step); a physics step takes the servo commands, the grasp and the
        lift stage of its first sample, and the samples inside it are read from the states at
        its two ends (resample.py), as batch trials are.

        render=True also renders each camera frame at its exposure (CameraFrame.image), in the
        calling thread (raises sensors.RenderUnavailable without EGL/OSMesa).
        """
        check(int(n) >= 1, "step(n) needs n >= 1")
        n = int(n)
        lay = self.rig.layout
        r = self.params.timing.samples_per_step
        q = np.empty((n, lay.joints.stop))
        first = self.sample
        frames_raw = []
        lim = self._speed * self.dt
        for k in range(n):
            s = self.sample
            while self._shake_schedule and self._shake_schedule[0][0] <= s:
                v = self._shake_schedule.pop(0)[1]
                self._time_shake_command(v)   # start_impulse counted the shake already
                self.cmd[0] = v
            target = self.cmd.copy()
            target[0] *= self.draws.impulse_gain   # the shake servo's throw varies per grasp
            self.servo += np.clip(target - self.servo, -lim, lim)
            u = (s % r) / r
            if u == 0.0:
                self._physics_step()
            q[k] = hermite(self._g0[0], self._g0[1], self._g1[0], self._g1[1], self._h, u)
            if s == self._frame_step_of(self._next_frame):
                # the image of the state at this sample = what the frame's markers record
                image = self._render_data(self._data_at(u)) if render else None
                pts = self._mk0 if u == 0.0 else linear(self._mk0, self._marker_points_after(), u)
                frames_raw.append((self._next_frame, s, pts, image))
                self._next_frame += 1
            self.sample += 1
        gauges = self._gauges(q, first)
        frames = [self._frame(fi, s, pts, img) for fi, s, pts, img in frames_raw]
        return StepOutput(first, gauges, frames, self.servo.copy())

    def _physics_step(self) -> None:
        """One MuJoCo step from the current sample (a physics step boundary)."""
        m, d = self.m, self.d
        s = self.sample
        self._update_grasp()
        if self.holding and s - self._grasp_sample <= self._lift_steps:
            # the lift: the table carries a share of the container's weight (as in batch.py)
            m.body_gravcomp[self.rig.container_body] = float(
                self.params.timing.lift_support(s - self._grasp_sample))
        d.ctrl[:] = self._ctrl()
        self._g0 = self._gauge_state()
        self._q0 = (d.qpos.copy(), d.qvel.copy())
        self._step_sample = s
        mujoco.mj_step(m, d)
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number:
            check_stable((d,), self._h)
        self._mk0 = d.sensordata[self.rig.layout.markers].copy()   # sensors: the pre-step state
        self._mk1 = None
        self._g1 = self._gauge_state()

    def _data_at(self, u: float) -> mujoco.MjData:
        """The rig's data at the fraction u of the physics step in progress.

        That is the live data itself when that step is complete (u >= 1) or none was taken, else
        a scratch copy at the interpolated joint state.
        """
        if self._q0 is None or u >= 1.0:
            return self.d
        q0, v0 = self._q0
        qpos = q0 if u == 0.0 else hermite(q0, v0, self.d.qpos, self.d.qvel, self._h, u)
        if self._scratch is None:
            self._scratch = mujoco.MjData(self.m)
        self._scratch.qpos[:] = qpos
        self._scratch.qvel[:] = 0.0
        self._scratch.ctrl[:] = self.d.ctrl
        return self._scratch

    def _now_u(self) -> float:
        """Fraction of the physics step in progress at the current sample (1 = it is complete)."""
        return (self.sample - self._step_sample) / self.params.timing.samples_per_step

    def _gauge_state(self) -> tuple[np.ndarray, np.ndarray]:
        g = self.rig.gauge_qpos_map
        return g @ self.d.qpos, g @ self.d.qvel

    def _marker_points_after(self) -> np.ndarray:
        """Marker positions at the state after the current physics step.

        Computed on demand: MuJoCo's sensors of a step are those of the state it starts from.
        """
        if self._mk1 is None:
            mujoco.mj_fwdPosition(self.m, self.d)
            mujoco.mj_sensorPos(self.m, self.d)
            self._mk1 = self.d.sensordata[self.rig.layout.markers].copy()
        return self._mk1

    def _frame_step_of(self, k: int) -> int:
        return int(math.floor(k * self._frame_per + 0.5))

    def _gauges(self, q: np.ndarray, first: int) -> np.ndarray:
        p = self.params
        n = q.shape[0]
        e = self.gauge_model.strain(q.reshape(n, p.arm.n_modules, 3))
        dr = self.draws
        t = (np.arange(first, first + n) - self._grasp_sample) * self.dt
        noise = p.gauges.noise_v * self._rng.standard_normal(e.shape) if self.noise else 0.0
        return self.gauge_model.volts(e, t, dr.gauge_offset, dr.gauge_drift, dr.gauge_gain, noise)

    def _frame(self, fi: int, s: int, pts: np.ndarray, image: np.ndarray | None = None) -> CameraFrame:
        p = self.params
        dr = self.draws
        uv, front = self.camera.project(pts.reshape(-1, 3)[self.marker_perm])
        ft = (s - self._grasp_sample) * self.dt
        uv = uv + dr.cam_shift + dr.cam_drift * ft + dr.cam_marker_offset[self.marker_perm]
        if self.noise:
            uv = uv + p.camera.pixel_noise_px * self._rng.standard_normal(uv.shape)
        vis = self.camera.visible(uv, front)
        uv = np.where(vis[:, None], uv, np.nan)
        return CameraFrame(fi, s, p.epoch_ns + s * self.dt_ns, uv.reshape(-1).astype(np.float32), vis,
                           image)

    # ------------------------------------------------------------------ readouts
    def servo_positions(self) -> dict:
        """The servo angles now [rad] by name: shake, bend_left, bend_right, gripper."""
        return dict(zip(SERVO_NAMES, (float(x) for x in self.servo)))

    def truth(self) -> dict:
        """Ground truth now: object COM (world) [m], tilt [deg], label, grasp cell, holding."""
        # the state at the current sample (between two physics steps: interpolated)
        d = self._data_at(self._now_u())
        mujoco.mj_kinematics(self.m, d)
        mujoco.mj_comPos(self.m, d)
        b = self.rig.container_body
        xz = d.xmat[b].reshape(3, 3)[:, 0]
        return {
            "container": self.container,
            "payload_mass_g": self.spec.payload_mass_g,
            "label": self._label_now() if self.holding or self.container == "cross" else self.spec.label,
            "com_world": d.subtree_com[b].copy(),
            "tilt_deg": math.degrees(math.asin(max(-1.0, min(1.0, -xz[2])))),
            "grasp_cell": float(self.grasp_cell),
            "holding": self.holding,
            "stamp_ns": self.stamp_ns,
        }

    def render(self, width: int | None = None, height: int | None = None) -> np.ndarray:
        """RGB image of the tracker camera at the current sample.

        Args:
            width: image width [px] (default: the camera's).
            height: image height [px] (default: the camera's). The renderer is made at the first
                render, so only the first call's size counts.

        Returns:
            (height, width, 3) uint8 RGB.

        Raises:
            sensors.RenderUnavailable: without EGL/OSMesa.
        """
        return self._render_data(self._data_at(self._now_u()), width, height)

    def _render_data(self, d: mujoco.MjData, width: int | None = None,
                     height: int | None = None) -> np.ndarray:
        if self._renderer is None:
            self.m.vis.quality.offsamples = self.render_samples   # before the GL buffers exist
            self._renderer = Renderer(self.m, width, height)
        mujoco.mj_forward(self.m, d)
        return self._renderer.render(d)

    def close(self) -> None:
        """Free the renderer, if rendering made one (a later render makes a new one)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


# ------------------------------------------------------------------------------ regrasp table
def rendered_shake_clip(seconds: float = 2.0) -> list:
    """Rendered camera frames of the camera arm shaking the cross with 100 g at coor1.

    Grasp, then the fixed shake; each frame carries its projected marker truth. For checking
    the tracker on real renderings (tests, benchmark); needs offscreen rendering.

    Args:
        seconds: length of the rendered clip from the start of the shake [s].

    Returns:
        The CameraFrames, their images set.

    Raises:
        sensors.RenderUnavailable: without EGL/OSMesa.
    """
    sim = RigSim(SimParams.default("camera"), "cross", seed=0, noise=False)
    sim.set_object(100, "coor1")
    sim.set_targets(gripper=sim.gripper_closed)
    sim.step(500)
    sim.set_targets(shake=math.radians(14))
    frames = sim.step(70, render=True).frames
    sim.set_targets(shake=0.0)
    frames += sim.step(int(seconds * 1000) - 70, render=True).frames
    sim.close()
    return frames


def side_servo_table(params: SimParams | None = None, container: str = "bar",
                     cells=range(-4, 5), max_angle: float = math.pi / 2, tol_m: float = 2e-4) -> dict:
    """Side-servo angle that displaces the gripper (grasp point) by n bar cells.

    For the rig as the live sim builds it (rig seed build asymmetries included), container set
    down; the arm's elastic response (creep hinges held: the reposition is much faster than the
    creep). n < 0 moves the gripper toward -x (bend_left pulls the left tendon), n > 0 toward +x
    (bend_right). Static equilibrium, the other side servo at 0, shake at 0, gripper open.

    Args:
        params: the rig (default: the bending arm's calibrated defaults).
        container: the container the rig holds.
        cells: the displacements n to tabulate [cells].
        max_angle: the side servos' limit [rad] (the servo map's max_angle).
        tol_m: how close a found angle must bring the gripper to n cells [m] (at least 1 mm is
            accepted).

    Returns:
        {n: {"servo": name or None, "angle": rad or None, "x_m": reached displacement [m]}};
        angle None means the displacement is beyond max_angle, or beyond the last rest pose the
        long-term (crept) arm has under the pull (then x_m is None too).

    Raises:
        SimParamError: if the search does not reach a cell within that tolerance.
    """
    sim = RigSim(params, container, seed=0, noise=False)
    p = sim.params
    pitch = p.container.bar_cell_pitch
    if sim.rig.creep_joint_ids is not None:
        # the elastic (fast) response: the reposition primitive bends the arm for ~1.75 s, well
        # under the creases' retardation time, so the creep hinges stay near their unloaded rest
        sim.m.jnt_stiffness[sim.rig.creep_joint_ids] *= 1e4
    d = mujoco.MjData(sim.m)
    x0 = sim.grasp_x()
    q_rest = sim.d.qpos.copy()
    solved: dict[str, dict[float, np.ndarray]] = {}   # servo -> {angle: rest qpos}

    def dx(servo: str, angle: float) -> float:
        """Grasp-point displacement at rest with the servo at angle.

        inf where the pull bends the (creeping, long-term compliant) arm so far that no rest
        pose is found: beyond any cell.
        """
        servos = {"shake": 0.0, "bend_left": 0.0, "bend_right": 0.0, "gripper": 0.0, servo: angle}
        # start from the rest pose of the nearest angle solved so far: the tension-only tendon
        # is a kink in the forces where it goes taut, and a Newton step from the unbent rest
        # pose across that kink can fail to converge for a pose that exists
        near = min(solved.get(servo, {}).items(), key=lambda kv: abs(kv[0] - angle), default=(0.0, q_rest))
        try:
            q = static_equilibrium(sim.m, d, sim.rig.ctrl_from_servo(*(servos[n] for n in SERVO_NAMES)),
                                   near[1])
        except RuntimeError:
            return math.copysign(math.inf, 1.0 if servo == "bend_right" else -1.0)
        solved.setdefault(servo, {})[angle] = q.copy()
        d.qpos[:] = q
        mujoco.mj_kinematics(sim.m, d)
        return float(d.xpos[sim._grasp_body][0]) - x0

    table = {}
    for n in cells:
        n = int(n)
        if n == 0:
            table[n] = {"servo": None, "angle": 0.0, "x_m": 0.0}
            continue
        servo = "bend_left" if n < 0 else "bend_right"
        want = abs(n * pitch)
        reach = abs(dx(servo, max_angle))
        if reach < want:
            table[n] = {"servo": servo, "angle": None, "x_m": round(math.copysign(reach, n), 5)}
            continue
        lo, hi = 0.0, max_angle   # |dx| grows monotonically with the angle (tendon pull)
        while hi - lo > 1e-4:
            mid = 0.5 * (lo + hi)
            if abs(dx(servo, mid)) < want:
                lo = mid
            else:
                hi = mid
        angle = 0.5 * (lo + hi)
        x = dx(servo, angle)
        if not math.isfinite(x):   # the rest pose is lost before this cell: no angle reaches it
            table[n] = {"servo": servo, "angle": None, "x_m": None}
            continue
        check(abs(abs(x) - want) < max(tol_m, 1e-3), f"side servo table: cell {n} not reached ({x:.4f} m)")
        table[n] = {"servo": servo, "angle": round(angle, 4), "x_m": round(x, 5)}
    sim.close()
    return table
