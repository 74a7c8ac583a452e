"""The documented parameter set of the simulated shake-to-learn rig.

Everything the simulator does is derived from the dataclasses in this module; nothing else in
``s2l_drivers.sim`` hides a physical constant. Units are SI (m, kg, s, rad, N, N*m) unless a field
name says otherwise (``*_deg``, ``*_g``, ``*_hz``, ``*_px``, ``*_v``).

Frames: the world origin is the arm's mount point on the aluminium frame, z up. The arm hangs
along -z. At rest the container's long axis (bar) / its c1 arm (cross) points along world +x.

``SimParams.default(arm)`` gives the calibrated defaults for the two arm variants of the paper:
``"bending"`` (4 modules, 12 embedded bending gauges) and ``"camera"`` (3 modules, 19 markers).
Every parameter set can be saved/loaded as a plain dict (``to_dict``/``from_dict``), so a
dataset's exact parameters travel with it (``s2l-sim generate`` writes them into the bag
folder as ``sim_params.yaml``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from s2l_common.labels import CROSS_LABELS, bar_label

ARM_VARIANTS = ("bending", "camera")
CONTAINERS = ("cross", "bar")
#: c_k targets of the paper in the container frame (c1=[1,0], c2=[0,1], c3=[-1,0], c4=[0,-1]).
CROSS_DIRECTIONS = {"coor1": (1.0, 0.0), "coor2": (0.0, 1.0), "coor3": (-1.0, 0.0), "coor4": (0.0, -1.0)}
SERVO_NAMES = ("shake", "bend_left", "bend_right", "gripper")
LIFT_STAGES = 8   #: the lift transfers the container's weight to the arm in this many equal steps


class SimParamError(ValueError):
    """A simulation parameter or trial specification is invalid (message says which and why)."""


def check(cond: bool, msg: str) -> None:
    """The simulator's one validation rule: a bad value is a SimParamError naming the fix.

    Args:
        cond: what must hold.
        msg: what is wrong and what to do, for the user.

    Raises:
        SimParamError: when ``cond`` is false.
    """
    if not cond:
        raise SimParamError(msg)


# --------------------------------------------------------------------------------------------
# Physical rig
# --------------------------------------------------------------------------------------------
@dataclass
class ArmParams:
    """The hanging origami arm, its servos and the compliant gripper."""

    n_modules: int = 4                  #: number of origami modules (4 bending arm, 3 camera arm)
    module_length: float = 0.065        #: length of one module along the arm [m]
    module_radius: float = 0.028        #: outer radius of a module (gauge / marker radius) [m]
    module_mass: float = 0.030          #: mass of one module incl. its gauges [kg]
    #: bending stiffness of one module about each of its two bending axes [N*m/rad]
    bend_stiffness: float = 0.55
    #: torsional stiffness of one module ("slightly in torsion": stiffer than bending) [N*m/rad]
    torsion_stiffness: float = 1.6
    bend_damping: float = 0.00015       #: joint damping per bending DOF [N*m*s/rad]
    torsion_damping: float = 0.00015    #: joint damping of the torsion DOF [N*m*s/rad]
    #: mass-proportional drag rate applied to every moving body [1/s] (see model.py: it is what
    #: gives the pendulum and the bending modes a common ~2-3 s ringdown).
    drag_rate: float = 0.2
    mount_length: float = 0.025         #: servo horn / mount plate below the shake axis [m]
    mount_mass: float = 0.020           #: horn + mount plate [kg]
    #: azimuth of the shake servo's horizontal axis from world +x [deg]; 90 shakes in x-z.
    shake_axis_deg: float = 60.0
    gripper_length: float = 0.045       #: palm length below the last module [m]
    gripper_mass: float = 0.045         #: palm + fixed jaw + MG90S [kg]
    jaw_mass: float = 0.006             #: moving jaw [kg]
    jaw_travel: float = 0.018           #: jaw stroke from open to closed [m]

    # --- compliant grasp (the container pivots in the fingers) ---
    #: about the container's y axis (bar tilt) [N*m/rad]; tuned with container.bar_mass so the
    #: Task III demo tilts 43.15 deg (o=+4) -> 21.51 deg (regrasp by 2 cells), see calibrate.py
    grasp_pitch_stiffness: float = 0.042085
    grasp_roll_stiffness: float = 0.080    #: about the container's x axis [N*m/rad]
    grasp_damping: float = 0.0003          #: of both grasp hinges [N*m*s/rad]
    grasp_drop: float = 0.012              #: container centre plane below the grasp axis [m]

    # --- servos (hobby servos: P-controlled shaft, torque and speed limited) ---
    shake_kp: float = 30.0              #: MG996R position gain [N*m/rad]
    shake_torque: float = 1.1           #: MG996R stall torque (6 V) [N*m]
    #: reflected rotor inertia [kg*m^2]: the motor's mechanical time constant (~15 ms for a
    #: 130-size servo motor) times stall torque over no-load speed, 0.015 * 1.1 / 6.2
    shake_armature: float = 2.7e-3
    shake_speed: float = 6.2            #: MG996R no-load speed 0.17 s/60 deg [rad/s]
    bend_speed: float = 6.2             #: side MG996R speed [rad/s]
    bend_horn_radius: float = 0.025     #: tendon spool radius on the side servos [m]
    tendon_kp: float = 400.0            #: tendon servo stiffness (position actuator) [N/m]
    tendon_force: float = 15.0          #: max tendon tension [N]
    tendon_anchor_x: float = 0.09       #: side servos at x = -/+ this on the frame [m]
    #: tendon slack at servo angle 0 [m]: enough that neither tendon goes taut under any payload's
    #: static bend and ringdown (the arm must ring freely; at 4 mm the far tendon went taut from
    #: o = +3 on the bar and clamped the arm, a hard stop that flattened the response to the COM)
    tendon_slack: float = 0.015
    gripper_speed: float = 10.5         #: MG90S 0.1 s/60 deg [rad/s]
    gripper_closed_angle: float = 1.2   #: MG90S angle at which the jaw is closed [rad]
    jaw_kp: float = 60.0                #: jaw position gain [N/m]

    # --- viscoelastic creep of the origami (standard linear solid per bending DOF) ---
    #: delayed (creep) compliance as a fraction of the instantaneous bending compliance [-]:
    #: a creep hinge of stiffness bend_stiffness / creep_fraction and damping
    #: stiffness * creep_tau_s in series with each bending hinge (0 = no creep hinges)
    creep_fraction: float = 0.4
    creep_tau_s: float = 1.5            #: creep (retardation) time [s]
    #: creep hinges in the top this many modules (-1 = all); the top modules carry the largest
    #: bending stress and creep most, and each creep hinge pair costs ~8 % simulation speed
    creep_modules: int = 2
    #: inertia of a creep hinge [kg*m^2]; keeps its (explicit, eulerdamp off) damping stable at
    #: 1 ms: damping * timestep / armature must stay < 2 (it is ~0.5 at the defaults)
    creep_armature: float = 8.0e-3

    def validate(self) -> None:
        """Check the range of every arm parameter.

        Raises:
            SimParamError: n_modules is not an integer in 1..8 or creep_modules not one >= -1,
                a size, mass, stiffness, gain, speed, force, inertia or time constant is not
                finite and > 0, or a damping, drag_rate, grasp_drop, tendon_slack or
                creep_fraction is not finite and >= 0.
        """
        check(isinstance(self.n_modules, int) and 1 <= self.n_modules <= 8,
               f"arm.n_modules must be an integer in 1..8, got {self.n_modules!r}")
        check(isinstance(self.creep_modules, int) and self.creep_modules >= -1,
               f"arm.creep_modules must be an integer >= -1, got {self.creep_modules!r}")
        for name in ("module_length", "module_radius", "module_mass", "bend_stiffness",
                     "torsion_stiffness", "mount_length", "mount_mass", "gripper_length",
                     "gripper_mass", "jaw_mass", "jaw_travel", "grasp_pitch_stiffness",
                     "grasp_roll_stiffness", "shake_kp", "shake_torque", "shake_armature",
                     "shake_speed", "bend_speed", "bend_horn_radius", "tendon_kp",
                     "tendon_force", "tendon_anchor_x", "gripper_speed", "gripper_closed_angle",
                     "jaw_kp", "creep_tau_s", "creep_armature"):
            v = getattr(self, name)
            check(math.isfinite(v) and v > 0, f"arm.{name} must be > 0, got {v!r}")
        for name in ("bend_damping", "torsion_damping", "drag_rate", "grasp_damping",
                     "grasp_drop", "tendon_slack", "creep_fraction"):
            v = getattr(self, name)
            check(math.isfinite(v) and v >= 0, f"arm.{name} must be >= 0, got {v!r}")


    @property
    def shake_back_emf_damping(self) -> float:
        """The shake motor's back-EMF as viscous damping of the shaft [N*m*s/rad].

        At the no-load speed the stalled drive's torque is spent on it (stall torque / no-load
        speed). It acts whatever the drive does (the drive's torque limit clips the P term only), and it
        is joint damping, which the Euler integrator treats implicitly (no explicit servo
        velocity gain: that one chattered at 500 Hz on the servo's small effective inertia).
        """
        return self.shake_torque / self.shake_speed

    @property
    def n_creep_modules(self) -> int:
        """Modules (from the top) with creep hinges: 0 when creep_fraction is 0."""
        if self.creep_fraction <= 0:
            return 0
        return self.n_modules if self.creep_modules < 0 else min(self.creep_modules, self.n_modules)


@dataclass
class ContainerParams:
    """The two 3D-printed containers of the paper (Fig. 1B, C)."""

    # cross: four arms along +-x, +-y of the container frame; coor_k at the outer tip or near radius
    cross_mass: float = 0.030           #: empty cross [kg]
    cross_arm_length: float = 0.070     #: centre to tip of an arm [m]
    cross_outer_radius: float = 0.060   #: payload centre at the outer tips [m]
    cross_near_radius: float = 0.030    #: payload centre at the near radius [m]
    # bar: n_cells cells along x; cell 0 is the geometric centre; cells -4..+4 for n_cells=9
    bar_mass: float = 0.0128            #: empty bar [kg] (tuned, see grasp_pitch_stiffness)
    bar_cells: int = 9                  #: number of payload cells (odd) [-]
    bar_cell_pitch: float = 0.020       #: centre-to-centre distance of two cells [m]
    payload_radius: float = 0.008       #: payload modelled as a sphere of this radius [m]

    def validate(self) -> None:
        """Check the container geometry and masses.

        Raises:
            SimParamError: a mass or length is not finite and > 0, the cross radii are not
                near < outer <= arm length, or bar_cells is not an odd integer >= 3.
        """
        for name in ("cross_mass", "cross_arm_length", "cross_outer_radius", "cross_near_radius",
                     "bar_mass", "bar_cell_pitch", "payload_radius"):
            v = getattr(self, name)
            check(math.isfinite(v) and v > 0, f"container.{name} must be > 0, got {v!r}")
        check(self.cross_near_radius < self.cross_outer_radius <= self.cross_arm_length,
               "container: need cross_near_radius < cross_outer_radius <= cross_arm_length")
        check(isinstance(self.bar_cells, int) and self.bar_cells >= 3 and self.bar_cells % 2 == 1,
               f"container.bar_cells must be an odd integer >= 3, got {self.bar_cells!r}")

    @property
    def bar_half_cells(self) -> int:
        """Cells on either side of the bar's centre cell (4 for 9 cells: cells -4..+4)."""
        return self.bar_cells // 2

    @property
    def bar_length(self) -> float:
        """Length of the bar [m]: bar_cells * bar_cell_pitch."""
        return self.bar_cells * self.bar_cell_pitch


@dataclass
class GaugeParams:
    """Bending strain gauge + bridge amplifier + NI 9205 (12 channels, 3 per module)."""

    rate_hz: float = 1000.0             #: sample rate (= 1 / physics timestep) [Hz]
    #: gauge angular positions around the module axis [deg] (3 gauges, 120 deg apart)
    angles_deg: tuple = (90.0, 210.0, 330.0)
    gain_v: float = 60.0                #: nominal gain [V per unit strain-proxy] (see sensors.py)
    gain_spread: float = 0.05           #: build spread of the gains (relative std) [-]
    offset_v: float = 0.0               #: nominal bridge offset [V]
    offset_spread_v: float = 1.0        #: build spread of the bridge offsets (std) [V]
    nonlinearity: float = 0.05          #: quadratic term: v = g*(e + a*e^2/e_ref) [-]
    nonlin_ref: float = 0.05            #: strain-proxy reference of the quadratic term [-]
    torsion_coupling: float = 0.08      #: share of module torsion seen by every gauge [-]
    range_v: float = 10.0               #: NI 9205 input range +-[V]
    bits: int = 16                      #: NI 9205 resolution [bit]
    noise_v: float = 0.004              #: white noise (std) per sample [V]

    def validate(self) -> None:
        """Check the gauge and acquisition parameters.

        Raises:
            SimParamError: rate_hz is not > 0, angles_deg is empty, range_v is not > 0, bits is
                not in 2..24, or a spread, the noise or nonlin_ref is negative.
        """
        check(self.rate_hz > 0, f"gauges.rate_hz must be > 0, got {self.rate_hz!r}")
        check(len(self.angles_deg) >= 1, "gauges.angles_deg must not be empty")
        check(self.range_v > 0 and 2 <= int(self.bits) <= 24,
               "gauges: range_v must be > 0 and bits in 2..24")
        for name in ("gain_spread", "offset_spread_v", "noise_v", "nonlin_ref"):
            check(getattr(self, name) >= 0, f"gauges.{name} must be >= 0")


@dataclass
class CameraParams:
    """The tracking camera (Sony a7C at 30 Hz in the paper) and the 19 markers."""

    rate_hz: float = 30.0               #: frame rate [Hz]
    width: int = 640                    #: image width [px]
    height: int = 480                   #: image height [px]
    fovy_deg: float = 40.0              #: vertical field of view [deg]
    position: tuple = (0.42, -0.62, -0.16)  #: camera centre in the world [m]
    target: tuple = (0.0, 0.0, -0.19)   #: point the optical axis goes through [m]
    n_markers: int = 19                 #: markers on the arm
    marker_radius: float = 0.0045       #: emissive marker spheres [m]
    pixel_noise_px: float = 0.25        #: tracker jitter per coordinate (std) [px]

    def validate(self) -> None:
        """Check the camera parameters.

        Raises:
            SimParamError: rate_hz, width or height is not > 0, fovy_deg is not in (0, 170),
                n_markers is not an integer >= 1, or pixel_noise_px is negative.
        """
        check(self.rate_hz > 0 and self.width > 0 and self.height > 0,
               "camera: rate_hz, width and height must be > 0")
        check(0 < self.fovy_deg < 170, "camera.fovy_deg must be in (0, 170)")
        check(isinstance(self.n_markers, int) and self.n_markers >= 1, "camera.n_markers >= 1")
        check(self.pixel_noise_px >= 0, "camera.pixel_noise_px must be >= 0")


@dataclass
class TimingParams:
    """One trial: rest, the impulse, the ringdown (3.3 s by default)."""

    timestep: float = 0.001             #: gauge sample period [s]
    #: MuJoCo step [s], a whole number of gauge samples: the samples in between are read from
    #: the two neighbouring physics states (resample.py). 2 ms resolves the fastest mode
    #: (~118 Hz, strongly damped) with the Euler integrator's implicit joint damping
    physics_dt: float = 0.002
    rest_s: float = 0.08                #: rest (residual motion) before SHAKE_START [s]
    impulse_s: float = 0.20             #: SHAKE_START -> SHAKE_END (impulse profile length) [s]
    ringdown_s: float = 3.00            #: recorded ringdown after SHAKE_END (>= window) [s]
    tail_s: float = 0.02                #: extra time after the ringdown [s]
    window_delay_s: float = 0.0         #: readout window starts this long after SHAKE_END [s]
    window_s: float = 3.0               #: readout window length [s]
    #: impulse profile: servo command +amplitude for out_fraction*impulse_s, then 0 (hold)
    impulse_amplitude_deg: float = 14.0
    impulse_out_fraction: float = 0.35
    #: time from the grasp (the fingers close on the container) to the trial's first sample [s]:
    #: the lift, the swing and the creep (arm.creep_fraction) in between are simulated
    load_age_s: float = 1.0
    #: the lift takes the container off the table: its weight comes on the arm over this time,
    #: in LIFT_STAGES equal steps (the table carries the rest) [s]
    lift_s: float = 0.4

    def validate(self) -> None:
        """Check the trial timing.

        Raises:
            SimParamError: timestep is not > 0, physics_dt is not a whole number (>= 1) of
                timesteps, rest_s or window_delay_s is negative, impulse_s or window_s is not
                > 0, the ringdown does not cover the window, impulse_out_fraction is not in
                (0, 1), load_age_s is negative or lift_s is not in 0..load_age_s.
        """
        check(self.timestep > 0, "timing.timestep must be > 0")
        r = self.physics_dt / self.timestep if self.physics_dt > 0 else 0.0
        check(r >= 1 - 1e-9 and abs(r - round(r)) < 1e-6,
               f"timing.physics_dt ({self.physics_dt!r}) must be a whole number (>= 1) of "
               f"timing.timestep ({self.timestep!r})")
        check(self.rest_s >= 0 and self.impulse_s > 0, "timing: rest_s >= 0, impulse_s > 0")
        check(self.window_delay_s >= 0 and self.window_s > 0, "timing: window must be positive")
        check(self.ringdown_s + 1e-9 >= self.window_delay_s + self.window_s,
               f"timing.ringdown_s ({self.ringdown_s}) must cover window_delay_s + window_s "
               f"({self.window_delay_s + self.window_s})")
        check(0 < self.impulse_out_fraction < 1, "timing.impulse_out_fraction must be in (0,1)")
        check(self.load_age_s >= 0, "timing.load_age_s must be >= 0")
        check(0 <= self.lift_s <= self.load_age_s,
               f"timing.lift_s must be in 0..load_age_s ({self.load_age_s}), got {self.lift_s!r}")

    def lift_support(self, steps_since_grasp):
        """Share of the container's weight the table still carries, some samples after the grasp.

        The share falls in LIFT_STAGES equal steps down to 0 over lift_s; the same in batch and
        live.

        Args:
            steps_since_grasp: gauge samples (timesteps) since the grasp, a number or an array.

        Returns:
            The share in [0, 1], shaped like ``steps_since_grasp``: 1 - (k + 1) / LIFT_STAGES in
            lift stage k (k = 0 at the grasp), 0 once the lift is over.
        """
        import numpy as np
        n = max(1, int(round(self.lift_s / self.timestep)))
        stage = np.floor(np.asarray(steps_since_grasp, float) * LIFT_STAGES / n)
        return np.clip(1.0 - (stage + 1.0) / LIFT_STAGES, 0.0, 1.0)

    @property
    def samples_per_step(self) -> int:
        """Gauge samples per physics step (physics_dt / timestep)."""
        return int(round(self.physics_dt / self.timestep))

    @property
    def trial_s(self) -> float:
        """Length of one trial [s]: rest + impulse + ringdown + tail."""
        return self.rest_s + self.impulse_s + self.ringdown_s + self.tail_s

    @property
    def nstep(self) -> int:
        """Gauge samples in one trial (trial_s / timestep)."""
        return int(round(self.trial_s / self.timestep))


@dataclass
class VariabilityParams:
    """Trial-to-trial variability (all drawn from a seeded numpy Generator per trial).

    Build asymmetries (``build_*``) are drawn once per simulated rig from the dataset seed: they
    are constant over a dataset, like a real rig's. Everything else is drawn per trial.
    """

    # build (per rig)
    build_stiffness_spread: float = 0.06    #: module stiffness, relative std per DOF [-]
    build_grasp_spread: float = 0.05        #: grasp stiffness, relative std [-]
    # impulse
    impulse_amplitude_rel: float = 0.03     #: relative std of the impulse amplitude [-]
    impulse_latency_max_s: float = 0.020    #: servo PWM-frame latency, uniform in [0, max) [s]
    impulse_duration_jitter_s: float = 0.004  #: std of the outward phase length [s]
    # per-trial physics
    trial_stiffness_rel: float = 0.01       #: per-trial stiffness change (creep, temperature) [-]
    #: std of the grasp point along/across the bar [m]: the bar is grasped at its adapters
    #: (paper Sec. 3.3), which register the soft fingers to within a few millimetres
    grasp_position_jitter: float = 0.002
    #: std of the grasp point along/across the cross [m]: the cross has no adapters; where the
    #: soft fingers close on its hub varies with the container's placement on the table and how
    #: it slides while the fingers close. An offset grasp shifts the container's own mass
    #: against the payload's moment: a mass-dependent confusion (Task I: lighter is harder)
    cross_grasp_position_jitter: float = 0.002
    container_yaw_jitter_deg: float = 4.0   #: std of the container yaw in the gripper [deg]
    residual_angle_rad: float = 0.004       #: std of the initial deflection per bending DOF [rad]
    residual_rate_rad_s: float = 0.04       #: std of the initial angular rate per DOF [rad/s]
    # gauges (per trial)
    gauge_offset_v: float = 0.38            #: std of the per-trial offset per channel [V]
    gauge_common_offset_v: float = 0.015    #: std of a per-trial offset shared by all channels [V]
    gauge_drift_v_per_s: float = 0.002      #: std of a per-trial linear drift rate [V/s]
    gauge_gain_rel: float = 0.01            #: per-trial gain change (temperature) [-]
    # camera (per trial)
    camera_shift_px: float = 0.5            #: std of a per-trial image shift (tripod, tracker) [px]
    camera_marker_offset_px: float = 0.2    #: std of a per-trial per-marker centroid bias [px]
    camera_drift_px_per_s: float = 0.1      #: std of a per-trial drift of the image shift [px/s]
    # occasional bad trials (a bumped tripod, a tracker locking onto a reflection, a gauge
    # connector that moved): with this probability a trial gets an extra offset of this std
    camera_outlier_prob: float = 0.08       #: probability of a bad camera trial [-]
    camera_outlier_px: float = 5.0          #: std of the extra shift / per-marker bias [px]
    gauge_outlier_prob: float = 0.0         #: probability of a bad gauge trial [-]
    gauge_outlier_v: float = 1.0            #: std of the extra per-channel offset [V]
    load_age_jitter_s: float = 0.15         #: std of timing.load_age_s (grasp-to-shake time) [s]

    def validate(self) -> None:
        """Check that every variability parameter is finite and >= 0.

        Raises:
            SimParamError: naming the first one that is not.
        """
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            check(math.isfinite(v) and v >= 0, f"variability.{f.name} must be >= 0, got {v!r}")

    def scaled(self, factor: float) -> VariabilityParams:
        """All variability scaled by ``factor`` (0 gives the ideal, noise-free rig)."""
        return VariabilityParams(**{f.name: getattr(self, f.name) * factor
                                    for f in dataclasses.fields(self)})


@dataclass
class DriftParams:
    """How the rig changes over hours of use (issue 15's drift scenario; docs/simulation.md).

    Nothing drifts at ``session_h`` = 0 (the default: every dataset of the paper's experiments is
    simulated on the fresh rig); a dataset simulated at ``session_h`` = h sees the rig after h
    hours of use:

    * the creases creep and the polymer relaxes: every module's stiffness falls by
      ``stiffness_loss_max * (1 - exp(-h / stiffness_loss_tau_h))`` (a saturating relaxation);
    * each bending sensor's zero drifts: a per-channel rate (``gauge_zero_v_per_h`` times a
      standard normal drawn from the rig seed) times h;
    * at ``remount_at_h`` one gauge (``remount_channel``) is taken off and glued on again: from then
      on its gain is times ``remount_gain`` and its zero moves by ``remount_offset_v``.
    """

    session_h: float = 0.0              #: hours of use of the rig when the dataset is taken [h]
    stiffness_loss_max: float = 0.15    #: long-run relative loss of module stiffness [-]
    stiffness_loss_tau_h: float = 3.0   #: time constant of that loss [h]
    gauge_zero_v_per_h: float = 0.06    #: std of the per-channel zero drift rate [V/h]
    remount_at_h: float = 5.0           #: when a gauge is re-mounted [h] (inf: never)
    remount_channel: int = 4            #: which channel (0-based, gauge_channel_names order)
    remount_gain: float = 0.8           #: its gain after the re-mount (times the old one) [-]
    remount_offset_v: float = 0.4       #: its zero after the re-mount (plus this) [V]

    def validate(self) -> None:
        """Check the drift parameters.

        Raises:
            SimParamError: a negative time, rate or offset magnitude, a loss outside [0, 0.9], a
                non-positive time constant or gain.
        """
        check(math.isfinite(self.session_h) and self.session_h >= 0, f"drift.session_h must be >= 0, got "
              f"{self.session_h!r}")
        check(0 <= self.stiffness_loss_max <= 0.9, f"drift.stiffness_loss_max must be in [0, 0.9], got "
              f"{self.stiffness_loss_max!r}")
        check(self.stiffness_loss_tau_h > 0, "drift.stiffness_loss_tau_h must be > 0")
        check(math.isfinite(self.gauge_zero_v_per_h) and self.gauge_zero_v_per_h >= 0,
              "drift.gauge_zero_v_per_h must be >= 0")
        check(self.remount_at_h >= 0, "drift.remount_at_h must be >= 0 (inf: never)")
        check(self.remount_gain > 0 and math.isfinite(self.remount_offset_v),
              "drift.remount_gain must be > 0 and remount_offset_v finite")
        check(isinstance(self.remount_channel, int) and self.remount_channel >= 0,
              "drift.remount_channel must be a channel index >= 0")

    def stiffness_factor(self) -> float:
        """The modules' stiffness after session_h hours, relative to the fresh rig."""
        return 1.0 - self.stiffness_loss_max * (1.0 - math.exp(-self.session_h / self.stiffness_loss_tau_h))

    @property
    def remounted(self) -> bool:
        """Whether the gauge has been re-mounted by session_h."""
        return self.session_h >= self.remount_at_h


@dataclass
class SimParams:
    """The complete parameter set of one simulated rig."""

    arm_variant: str = "bending"
    arm: ArmParams = field(default_factory=ArmParams)
    container: ContainerParams = field(default_factory=ContainerParams)
    gauges: GaugeParams = field(default_factory=GaugeParams)
    camera: CameraParams = field(default_factory=CameraParams)
    timing: TimingParams = field(default_factory=TimingParams)
    variability: VariabilityParams = field(default_factory=VariabilityParams)
    drift: DriftParams = field(default_factory=DriftParams)
    #: stamp of sample 0 on the sim clock [ns since the Unix epoch] (2026-12-01T00:00:00Z)
    epoch_ns: int = 1_796_083_200_000_000_000
    #: regrasp displacement of the Task III demo, toward the inferred COM [cells]
    regrasp_cells: float = 2.0
    #: seed of the simulated rig's build asymmetries (stiffness spread, gauge gains/offsets);
    #: fixed so that datasets of different seeds and the live sim are the same physical rig
    rig_seed: int = 20261201

    @classmethod
    def default(cls, arm_variant: str = "bending", calibrated: bool = True) -> SimParams:
        """Calibrated defaults of one arm variant ("bending": 4 modules, "camera": 3 modules).

        The dataclass defaults overlaid with the calibrated parameter file
        (``config/sim_calibrated.yaml``, written by ``s2l-sim calibrate --fit --write``);
        ``calibrated=False`` gives the dataclass defaults alone.
        """
        check(arm_variant in ARM_VARIANTS,
               f"unknown arm variant {arm_variant!r}; expected one of {ARM_VARIANTS}")
        d = cls(arm_variant=arm_variant).to_dict()
        if calibrated:
            for sec, vals in _calibrated_overlay().items():
                d[sec].update(vals)
        p = cls.from_dict(d)
        p.arm.n_modules = 4 if arm_variant == "bending" else 3
        return p

    def validate(self) -> SimParams:
        """Check the whole parameter set, section by section.

        Returns:
            The parameter set itself, so that ``p = SimParams(...).validate()`` works.

        Raises:
            SimParamError: for an unknown arm variant, a parameter out of its range (the
                sections' validate) or a gauges.rate_hz other than 1 / timing.timestep.
        """
        check(self.arm_variant in ARM_VARIANTS,
               f"unknown arm variant {self.arm_variant!r}; expected one of {ARM_VARIANTS}")
        self.arm.validate()
        self.container.validate()
        self.gauges.validate()
        self.camera.validate()
        self.timing.validate()
        self.variability.validate()
        self.drift.validate()
        check(self.drift.remount_channel < self.n_gauges,
              f"drift.remount_channel must be < {self.n_gauges} (the arm's gauge channels)")
        check(abs(self.gauges.rate_hz * self.timing.timestep - 1.0) < 1e-9,
               "gauges.rate_hz must equal 1 / timing.timestep")
        return self

    # ---------------------------------------------------------------- (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        """The parameter set as nested dicts ({section: {field: value}}), the inverse of from_dict."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SimParams:
        """A parameter set from nested dicts such as to_dict's or a parameter YAML file's.

        Args:
            d: {section: {field: value}} for the sections (arm, container, gauges, camera,
                timing, variability) and {field: value} for the top-level fields (arm_variant,
                epoch_ns, ...). A field not given keeps its dataclass default (not the calibrated
                one); lists become tuples.

        Returns:
            The parameter set (not validated).

        Raises:
            SimParamError: for a field that no section or SimParams has.
        """
        d = dict(d)
        sub = {"arm": ArmParams, "container": ContainerParams, "gauges": GaugeParams,
               "camera": CameraParams, "timing": TimingParams, "variability": VariabilityParams,
               "drift": DriftParams}
        kw: dict[str, Any] = {}
        for k, v in d.items():
            if k in sub:
                known = {f.name for f in dataclasses.fields(sub[k])}
                bad = set(v) - known
                check(not bad, f"unknown parameter(s) {sorted(bad)} in section {k!r}")
                vals = {kk: (tuple(vv) if isinstance(vv, list) else vv) for kk, vv in v.items()}
                kw[k] = sub[k](**vals)
            else:
                check(k in {f.name for f in dataclasses.fields(cls)}, f"unknown parameter {k!r}")
                kw[k] = v
        return cls(**kw)

    def copy(self) -> SimParams:
        """An independent deep copy (through to_dict and from_dict)."""
        return SimParams.from_dict(self.to_dict())

    @property
    def n_gauges(self) -> int:
        """Gauge channels of the arm: n_modules times the gauges per module."""
        return self.arm.n_modules * len(self.gauges.angles_deg)

    def gauge_channel_names(self) -> list[str]:
        """``gauge_m<module>_<a|b|c>``: module 1 is the top one, a/b/c the gauges at angles_deg."""
        letters = "abcdefgh"
        return [f"gauge_m{i + 1}_{letters[j]}" for i in range(self.arm.n_modules)
                for j in range(len(self.gauges.angles_deg))]

    def marker_ids(self) -> list[str]:
        """Marker ids ``m00``, ``m01``, ... of the camera's n_markers markers."""
        return [f"m{j:02d}" for j in range(self.camera.n_markers)]


def calibrated_file():
    """The path of the calibrated default parameter file, sim_calibrated.yaml.

    That is share/s2l_drivers/config/sim_calibrated.yaml when installed, else the source tree's
    config/sim_calibrated.yaml.
    """
    import pathlib
    source_root = pathlib.Path(__file__).resolve().parents[2]
    try:
        from s2l_common.paths import package_file
    except ImportError:  # plain Python on the source tree without the interface package
        return source_root / "config" / "sim_calibrated.yaml"
    return package_file("s2l_drivers", "config/sim_calibrated.yaml", source_root)


_OVERLAY: dict | None = None


def _calibrated_overlay() -> dict:
    """{section: {field: value}} of the calibrated file (read once; {} if there is none)."""
    global _OVERLAY
    if _OVERLAY is None:
        import yaml
        path = calibrated_file()
        d = yaml.safe_load(path.read_text()) if path.exists() else None
        d = d or {}
        check(isinstance(d, dict) and all(isinstance(v, dict) for v in d.values()),
               f"{path}: expected a mapping of sections to {{parameter: value}}")
        _OVERLAY = d
    return _OVERLAY


# --------------------------------------------------------------------------------------------
# Trials
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrialSpec:
    """What is hidden in the container for one trial (the ground truth).

    container      "cross" or "bar"
    payload_mass_g payload mass [g] (>= 0)
    label          cross: "coor1".."coor4"; bar: offset o of the payload cell from the grasp
                   point in cells, "-4".."+4" (an int is accepted and formatted)
    grasp_cell     bar only: where the gripper closes, in cells from the bar's centre (float);
                   the payload cell is grasp_cell + o and must lie on the bar
    radius         cross only: "outer" (tips, the paper's) or "near"
    """

    container: str
    payload_mass_g: float
    label: str
    grasp_cell: float = 0.0
    radius: str = "outer"

    @staticmethod
    def make(container: str, payload_mass_g: float, label: Any, grasp_cell: float = 0.0,
             radius: str = "outer", params: SimParams | None = None) -> TrialSpec:
        """A validated trial spec, its bar label normalised.

        Args:
            container: "cross" or "bar".
            payload_mass_g: payload mass [g], 0..1000.
            label: cross: "coor1".."coor4"; bar: the offset o in cells, as "+3", "3", 3 or 3.0
                (normalised by format_bar_label).
            grasp_cell: bar only: where the gripper closes, in cells from the bar's centre.
            radius: cross only: "outer" or "near".
            params: the rig whose bar the cells must lie on (default: ContainerParams()).

        Returns:
            The spec.

        Raises:
            SimParamError: for an unknown container, label or radius, a mass out of range, or
                a grasp or payload cell off the bar.
        """
        check(container in CONTAINERS,
               f"unknown container {container!r}; expected one of {CONTAINERS}")
        if container == "bar":
            label = format_bar_label(label)
        spec = TrialSpec(container, float(payload_mass_g), str(label), float(grasp_cell), radius)
        spec.validate(params)
        return spec

    def validate(self, params: SimParams | None = None) -> None:
        """Check the spec against a rig's containers.

        Args:
            params: the rig whose bar the grasp and payload cells must lie on (default:
                ContainerParams()).

        Raises:
            SimParamError: for an unknown container, label or radius, a mass outside 0..1000 g,
                a grasp_cell on the cross, or a grasp or payload cell off the bar.
        """
        cp = params.container if params is not None else ContainerParams()
        check(self.container in CONTAINERS,
               f"unknown container {self.container!r}; expected one of {CONTAINERS}")
        check(math.isfinite(self.payload_mass_g) and self.payload_mass_g >= 0,
               f"payload mass must be >= 0 g, got {self.payload_mass_g!r}")
        check(self.payload_mass_g <= 1000, f"payload mass {self.payload_mass_g} g exceeds 1000 g")
        if self.container == "cross":
            check(self.label in CROSS_LABELS,
                  f"position {self.label!r} is not on the cross; expected one of {CROSS_LABELS}")
            check(self.radius in ("outer", "near"),
                   f"cross radius must be 'outer' or 'near', got {self.radius!r}")
            check(self.grasp_cell == 0.0, "grasp_cell applies to the bar only")
        else:
            o = parse_bar_label(self.label)
            h = cp.bar_half_cells
            check(math.isfinite(self.grasp_cell) and abs(self.grasp_cell) <= h,
                   f"grasp cell {self.grasp_cell} is outside the bar (cells -{h}..+{h})")
            cell = self.grasp_cell + o
            check(abs(cell) <= h + 1e-9,
                   f"position o={self.label} with the grasp at cell {self.grasp_cell:+g} puts the "
                   f"payload at cell {cell:+g}, outside the bar (cells -{h}..+{h})")

    @property
    def offset(self) -> float:
        """Bar: o in cells. Cross: NaN."""
        return float(parse_bar_label(self.label)) if self.container == "bar" else float("nan")

    @property
    def payload_cell(self) -> float:
        """Bar: the payload's cell from the bar's centre (grasp_cell + o). Cross: NaN."""
        return self.grasp_cell + self.offset

    def payload_position(self, cp: ContainerParams) -> tuple[float, float]:
        """Payload centre (x, y) in the container frame [m] (origin at the geometric centre)."""
        if self.container == "cross":
            r = cp.cross_outer_radius if self.radius == "outer" else cp.cross_near_radius
            dx, dy = CROSS_DIRECTIONS[self.label]
            return r * dx, r * dy
        return self.payload_cell * cp.bar_cell_pitch, 0.0


def format_bar_label(o: Any) -> str:
    """-4 -> "-4", 0 -> "0", 3 -> "+3"; accepts "+3", "3", 3, 3.0."""
    try:
        v = float(str(o).strip())
    except ValueError:
        raise SimParamError(f"bar position {o!r} is not an integer offset in -4..+4") from None
    check(v == int(v), f"bar position {o!r} must be a whole number of cells")
    return bar_label(int(v))


def parse_bar_label(label: str) -> int:
    """The offset o of a bar label.

    Args:
        label: the offset in any form format_bar_label accepts ("+3", "3", 3, 3.0).

    Returns:
        o in cells.

    Raises:
        SimParamError: if label is not a whole number.
    """
    s = format_bar_label(label)
    return int(s)
