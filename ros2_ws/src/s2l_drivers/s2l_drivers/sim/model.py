"""MJCF generation for the simulated rig and per-trial model instances.

Kinematic tree (world z up, the arm hangs along -z from the mount point at the origin)::

    world ── frame (static: aluminium bars, side servos = tendon anchors, camera)
      └ shake_link   hinge "shake" (horizontal axis at arm.shake_axis_deg): MG996R horn + mount
         └ module_1  hinges bend_x_1, bend_y_1, twist_1 at the module's top (origami module 1)
            └ ...    module_N
               └ gripper      palm + fixed jaw; slide "jaw" (MG90S moving jaw)
                  └ grasp     hinges grasp_pitch (about y), grasp_roll (about x): compliant grasp
                     └ container  bar or cross; its frame origin is its geometric centre
                        └ payload the hidden mass (a sphere) at its cell / coor position

Each origami module is one body with two bending hinges and one torsion hinge, each with a
stiffness and a damping. With ``arm.creep_fraction > 0`` each bending hinge has a viscoelastic
creep hinge in series (same axis, same body; stiffness bend_stiffness / creep_fraction, damping
stiffness * creep_tau_s: a standard linear solid), and the bending sensors read the sum of both
(fixed tendons ``bending_<x|y>_<k>``), i.e. the module's total, creeping bending. Two spatial
tendons (Kevlar) run from the side servos on the frame to the sides of the lowest module. The
hidden payload enters the physics only as a mass at the ``payload`` body's position in the
container (Delta M = m J^T J, Delta V = m g h arise from it in MuJoCo's own dynamics); nothing
label-dependent is anywhere else. Because the payload is rigidly inside the container, its mass
and inertia are folded into the container body as one composite rigid body (exactly what MuJoCo
does with welded bodies), so that it gets no drag of its own.

Contacts are disabled (the arm never touches anything in a trial); the integrator is Euler
at ``timing.physics_dt`` (2 ms) with implicit joint damping (``eulerdamp``); the gauge samples at
1 ms between the steps are interpolated (resample.py). Ringdown damping is the joint damping plus
MuJoCo's viscous medium (``option viscosity``), which drags every body in proportion to its size
and so damps the ~1 Hz pendulum mode and the bending modes alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _gl  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from .params import SimParams, TrialSpec, check

import mujoco

MARKER_RGBA = "0.1 1 0.1 1"  # bright green, emissive: found by an HSV threshold


def _f(*v: float) -> str:
    return " ".join(f"{x:.6g}" for x in v)


def look_at_axes(pos, target) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Camera axes (x right, y up, z backwards) for a camera at pos looking at target."""
    pos = np.asarray(pos, float)
    f = np.asarray(target, float) - pos
    f /= np.linalg.norm(f)
    x = np.cross(f, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    z = -f
    y = np.cross(z, x)
    return x, y, z


def marker_layout(p: SimParams) -> list[tuple[int, float, float]]:
    """(module index 0-based or -1 for the gripper, height below the module top, surface angle).

    n_markers - 1 markers in pairs on the camera-facing surface of the modules (pairs at equal
    heights, one each side of the camera direction), the last one on the gripper.
    """
    a, c = p.arm, p.camera
    n_arm = c.n_markers - 1
    levels = (n_arm + 1) // 2
    total = a.n_modules * a.module_length
    cam_az = math.atan2(c.position[1], c.position[0])
    out = []
    for j in range(n_arm):
        lev = j // 2
        s = (lev + 0.5) / levels * total
        mod = min(int(s // a.module_length), a.n_modules - 1)
        h = s - mod * a.module_length
        side = -1.0 if j % 2 == 0 else 1.0
        out.append((mod, h, cam_az + side * math.radians(52.0)))
    out.append((-1, 0.0, cam_az))
    return out


def build_mjcf(p: SimParams, container: str, payload_mass_g: float = 60.0) -> str:
    """The MJCF text of the rig holding ``container`` ("cross" or "bar")."""
    p.validate()
    check(container in ("cross", "bar"), f"unknown container {container!r}; expected cross or bar")
    a, cp, cam, g = p.arm, p.container, p.camera, p.gauges
    L, R = a.module_length, a.module_radius
    ax = math.radians(a.shake_axis_deg)
    cx, cy, cz = look_at_axes(cam.position, cam.target)
    markers = marker_layout(p)

    def inertial(mass: float, pos, size) -> str:
        # box inertia of the given full size (robust for any mass > 0)
        m = max(mass, 1e-9)
        sx, sy, sz = size
        i = (m * (sy**2 + sz**2) / 12, m * (sx**2 + sz**2) / 12, m * (sx**2 + sy**2) / 12)
        return f'<inertial pos="{_f(*pos)}" mass="{m:.6g}" diaginertia="{_f(*i)}"/>'

    lines: list[str] = []
    w = lines.append
    w(f'<mujoco model="s2l_rig_{p.arm_variant}_{container}">')
    w('  <compiler angle="radian" autolimits="true"/>')
    w(f'  <option timestep="{p.timing.physics_dt:.6g}" integrator="Euler" gravity="0 0 -9.81"'
      f' viscosity="{a.drag_rate:.6g}" density="0">')
    w('    <flag contact="disable" warmstart="disable" constraint="disable" limit="disable"/>')
    w('  </option>')
    w(f'  <visual><global offwidth="{cam.width}" offheight="{cam.height}"/>'
      '<quality shadowsize="0"/><headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/></visual>')
    w('  <default><geom contype="0" conaffinity="0" mass="0"/></default>')
    w('  <asset><material name="marker" rgba="' + MARKER_RGBA + '" emission="1"/>'
      '<material name="origami" rgba="0.93 0.9 0.82 1"/><material name="alu" rgba="0.55 0.57 0.6 1"/>'
      '<material name="dark" rgba="0.15 0.15 0.17 1"/><material name="box" rgba="0.3 0.45 0.8 1"/>'
      '<material name="payload" rgba="0.8 0.2 0.2 1"/></asset>')
    w('  <worldbody>')
    w('    <light pos="0.3 -0.6 0.5" dir="-0.3 0.6 -0.6" diffuse="0.6 0.6 0.6"/>')
    w(f'    <camera name="tracker" pos="{_f(*cam.position)}" fovy="{cam.fovy_deg:.6g}"'
      f' xyaxes="{_f(*cx, *cy)}"/>')
    w('    <geom name="backdrop" type="box" pos="-0.35 0.45 -0.2" size="0.8 0.01 0.6" rgba="0.08 0.08 0.1 1"/>')
    # the frame: a top beam carrying the servos
    w('    <geom name="frame_beam" type="box" pos="0 0 0.03" size="0.14 0.02 0.01" material="alu"/>')
    for side, sx in (("left", -a.tendon_anchor_x), ("right", a.tendon_anchor_x)):
        w(f'    <geom name="servo_{side}" type="box" pos="{_f(sx, 0, 0.005)}" size="0.01 0.02 0.015" material="dark"/>')
        w(f'    <site name="anchor_{side}" pos="{_f(sx, 0, -0.01)}" size="0.003"/>')
    w('    <geom name="servo_shake" type="box" pos="0 0 0.012" size="0.02 0.01 0.01" material="dark"/>')
    # shake link
    w('    <body name="shake_link" pos="0 0 0">')
    w(f'      <joint name="shake" type="hinge" axis="{_f(math.cos(ax), math.sin(ax), 0)}"'
      f' armature="{a.shake_armature:.6g}" range="-1.2 1.2" damping="{a.shake_back_emf_damping:.6g}"/>')
    w('      ' + inertial(a.mount_mass, (0, 0, -a.mount_length / 2), (0.04, 0.04, a.mount_length)))
    w(f'      <geom type="cylinder" pos="{_f(0, 0, -a.mount_length / 2)}"'
      f' size="{_f(R * 0.9, a.mount_length / 2)}" material="alu"/>')
    indent = "      "
    z0 = -a.mount_length
    for i in range(a.n_modules):
        k = i + 1
        w(f'{indent}<body name="module_{k}" pos="{_f(0, 0, z0)}">')
        ind = indent + "  "
        w(f'{ind}<joint name="bend_x_{k}" type="hinge" axis="1 0 0" stiffness="{a.bend_stiffness:.6g}"'
          f' damping="{a.bend_damping:.6g}"/>')
        w(f'{ind}<joint name="bend_y_{k}" type="hinge" axis="0 1 0" stiffness="{a.bend_stiffness:.6g}"'
          f' damping="{a.bend_damping:.6g}"/>')
        w(f'{ind}<joint name="twist_{k}" type="hinge" axis="0 0 1" stiffness="{a.torsion_stiffness:.6g}"'
          f' damping="{a.torsion_damping:.6g}"/>')
        if k <= a.n_creep_modules:  # viscoelastic creep hinges in series with the bending hinges
            kc = a.bend_stiffness / a.creep_fraction
            for c, axis in (("x", "1 0 0"), ("y", "0 1 0")):
                w(f'{ind}<joint name="creep_{c}_{k}" type="hinge" axis="{axis}" stiffness="{kc:.6g}"'
                  f' damping="{kc * a.creep_tau_s:.6g}" armature="{a.creep_armature:.6g}"/>')
        w(ind + inertial(a.module_mass, (0, 0, -L / 2), (1.6 * R, 1.6 * R, L)))
        w(f'{ind}<geom type="cylinder" pos="{_f(0, 0, -L / 2)}" size="{_f(R * 0.92, L / 2 * 0.96)}"'
          ' material="origami"/>')
        for j, ang in enumerate(g.angles_deg):
            t = math.radians(ang)
            w(f'{ind}<site name="gauge_{k}_{j}" type="box" pos="{_f(R * math.cos(t), R * math.sin(t), -L / 2)}"'
              f' size="{_f(0.001, 0.001, L * 0.3)}" rgba="0.1 0.1 0.1 1"/>')
        for mj, (mod, h, ang) in enumerate(markers):
            if mod == i:
                w(f'{ind}<site name="marker_{mj}" type="sphere" pos="{_f(R * math.cos(ang), R * math.sin(ang), -h)}"'
                  f' size="{cam.marker_radius:.6g}" material="marker"/>')
        if i == a.n_modules - 1:
            w(f'{ind}<site name="tendon_left" pos="{_f(-R, 0, -0.8 * L)}" size="0.002"/>')
            w(f'{ind}<site name="tendon_right" pos="{_f(R, 0, -0.8 * L)}" size="0.002"/>')
        indent = ind
        z0 = -L
    # gripper
    gl = a.gripper_length
    w(f'{indent}<body name="gripper" pos="{_f(0, 0, -L)}">')
    ind = indent + "  "
    w(ind + inertial(a.gripper_mass, (0, 0, -gl / 2), (0.04, 0.03, gl)))
    w(f'{ind}<geom type="box" pos="{_f(0, 0, -gl * 0.3)}" size="{_f(0.018, 0.014, gl * 0.3)}" material="dark"/>')
    w(f'{ind}<geom type="box" pos="{_f(0, 0.014, -gl * 0.8)}" size="{_f(0.01, 0.003, gl * 0.2)}" material="dark"/>')
    mk = len(markers) - 1
    w(f'{ind}<site name="marker_{mk}" type="sphere"'
      f' pos="{_f(0.019 * math.cos(markers[-1][2]), 0.019 * math.sin(markers[-1][2]), -gl * 0.3)}"'
      f' size="{cam.marker_radius:.6g}" material="marker"/>')
    w(f'{ind}<body name="jaw" pos="{_f(0, -0.014 - a.jaw_travel, -gl * 0.8)}">')
    w(f'{ind}  <joint name="jaw" type="slide" axis="0 1 0" range="0 {a.jaw_travel * 1.05:.6g}" damping="0.5"/>')
    w(f'{ind}  ' + inertial(a.jaw_mass, (0, 0, 0), (0.02, 0.006, gl * 0.4)))
    w(f'{ind}  <geom type="box" size="{_f(0.01, 0.003, gl * 0.2)}" material="dark"/>')
    w(f'{ind}</body>')
    # compliant grasp + container + payload
    w(f'{ind}<body name="grasp" pos="{_f(0, 0, -gl)}">')
    i2 = ind + "  "
    w(f'{i2}<joint name="grasp_pitch" type="hinge" axis="0 1 0" stiffness="{a.grasp_pitch_stiffness:.6g}"'
      f' damping="{a.grasp_damping:.6g}"/>')
    w(f'{i2}<joint name="grasp_roll" type="hinge" axis="1 0 0" stiffness="{a.grasp_roll_stiffness:.6g}"'
      f' damping="{a.grasp_damping:.6g}"/>')
    w(f'{i2}<body name="container" pos="{_f(0, 0, -a.grasp_drop)}">')
    i3 = i2 + "  "
    if container == "bar":
        bl = cp.bar_length
        w(i3 + inertial(cp.bar_mass, (0, 0, 0), (bl, 0.024, 0.02)))
        w(f'{i3}<geom type="box" size="{_f(bl / 2, 0.012, 0.01)}" material="box"/>')
        for c in range(-cp.bar_half_cells, cp.bar_half_cells + 2):
            xx = (c - 0.5) * cp.bar_cell_pitch
            w(f'{i3}<geom type="box" pos="{_f(xx, 0, 0)}" size="{_f(0.0008, 0.0125, 0.0105)}" rgba="0.9 0.9 0.95 1"/>')
    else:
        al = cp.cross_arm_length
        w(i3 + inertial(cp.cross_mass, (0, 0, 0), (2 * al * 0.75, 2 * al * 0.75, 0.02)))
        w(f'{i3}<geom type="box" size="{_f(al, 0.012, 0.01)}" material="box"/>')
        w(f'{i3}<geom type="box" size="{_f(0.012, al, 0.01)}" material="box"/>')
    w(f'{i3}<site name="container_centre" size="0.002"/>')
    pr = cp.payload_radius
    pm = max(payload_mass_g / 1000.0, 1e-9)
    ip = 0.4 * pm * pr * pr
    # gravcomp 1e-12 only makes MuJoCo compile gravity compensation in (ngravcomp > 0), so the
    # stepper can switch it on for a released container (set_holding_masses); no effect here
    w(f'{i3}<body name="payload" pos="0 0 0" gravcomp="1e-12">')
    w(f'{i3}  <inertial pos="0 0 0" mass="{pm:.6g}" diaginertia="{_f(ip, ip, ip)}"/>')
    w(f'{i3}  <geom type="sphere" size="{pr:.6g}" material="payload" group="3"/>')
    w(f'{i3}</body>')
    w(f'{i2}</body>')  # container
    w(f'{ind}</body>')  # grasp
    w(f'{indent}</body>')  # gripper
    for i in range(a.n_modules):
        lines.append("      " + "  " * (a.n_modules - 1 - i) + "</body>")
    w('    </body>')  # shake_link
    w('  </worldbody>')
    w('  <tendon>')
    for side in ("left", "right"):
        w(f'    <spatial name="kevlar_{side}" width="0.0008" rgba="0.9 0.8 0.2 1">'
          f'<site site="anchor_{side}"/><site site="tendon_{side}"/></spatial>')
    if a.n_creep_modules:  # total module bending = elastic hinge + creep hinge (what a gauge sees)
        for k in range(1, a.n_creep_modules + 1):
            for c in ("x", "y"):
                w(f'    <fixed name="bending_{c}_{k}"><joint joint="bend_{c}_{k}" coef="1"/>'
                  f'<joint joint="creep_{c}_{k}" coef="1"/></fixed>')
    w('  </tendon>')
    w('  <actuator>')
    w(f'    <position name="shake" joint="shake" kp="{a.shake_kp:.6g}"'
      f' forcerange="{_f(-a.shake_torque, a.shake_torque)}" ctrlrange="-1.2 1.2"/>')
    for side in ("left", "right"):
        w(f'    <position name="bend_{side}" tendon="kevlar_{side}" kp="{a.tendon_kp:.6g}"'
          f' forcerange="{_f(-a.tendon_force, 0)}" ctrlrange="0 1"/>')
    w(f'    <position name="gripper" joint="jaw" kp="{a.jaw_kp:.6g}" dampratio="1"'
      f' ctrlrange="0 {a.jaw_travel * 1.05:.6g}"/>')
    w('  </actuator>')
    w('  <sensor>')
    for i in range(a.n_modules):
        k = i + 1
        for jn in (f"bend_x_{k}", f"bend_y_{k}", f"twist_{k}"):
            if k <= a.n_creep_modules and not jn.startswith("twist"):
                w(f'    <tendonpos name="q_{jn}" tendon="bending_{jn[5]}_{k}"/>')
            else:
                w(f'    <jointpos name="q_{jn}" joint="{jn}"/>')
    w('    <jointpos name="q_shake" joint="shake"/>')
    w('    <jointpos name="q_jaw" joint="jaw"/>')
    for mj in range(len(markers)):
        w(f'    <framepos name="p_marker_{mj}" objtype="site" objname="marker_{mj}"/>')
    w('    <framexaxis name="container_x" objtype="body" objname="container"/>')
    w('    <subtreecom name="object_com" body="container"/>')
    w('    <tendonpos name="len_left" tendon="kevlar_left"/>')
    w('    <tendonpos name="len_right" tendon="kevlar_right"/>')
    w('  </sensor>')
    w('</mujoco>')
    return "\n".join(lines) + "\n"


@dataclass
class SensorLayout:
    """Column slices of MjData.sensordata."""

    joints: slice       # 3 per module: bend_x, bend_y, twist
    shake: int
    jaw: int
    markers: slice      # 3 per marker (world xyz)
    container_x: slice
    com: slice
    tendons: slice


class RigModel:
    """A compiled rig (one arm variant holding one container) and its per-trial variants."""

    def __init__(self, params: SimParams, container: str):
        self.params = params.validate()
        self.container = container
        self.xml = build_mjcf(params, container)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        m = self.model
        a = params.arm
        n = a.n_modules
        self.nm = params.camera.n_markers
        self.layout = SensorLayout(
            joints=slice(0, 3 * n), shake=3 * n, jaw=3 * n + 1,
            markers=slice(3 * n + 2, 3 * n + 2 + 3 * self.nm),
            container_x=slice(3 * n + 2 + 3 * self.nm, 3 * n + 5 + 3 * self.nm),
            com=slice(3 * n + 5 + 3 * self.nm, 3 * n + 8 + 3 * self.nm),
            tendons=slice(3 * n + 8 + 3 * self.nm, 3 * n + 10 + 3 * self.nm))
        assert m.nsensordata == self.layout.tendons.stop, (m.nsensordata, self.layout)
        jid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
        self.bend_joint_ids = np.array([[jid(f"bend_x_{k}"), jid(f"bend_y_{k}"), jid(f"twist_{k}")]
                                        for k in range(1, n + 1)])
        self.grasp_joint_ids = np.array([jid("grasp_pitch"), jid("grasp_roll")])
        self.module_dofs = m.jnt_dofadr[self.bend_joint_ids]  # (n, 3)
        self.module_qpos = m.jnt_qposadr[self.bend_joint_ids]
        nc = a.n_creep_modules
        if nc:
            self.creep_joint_ids = np.array([[jid(f"creep_x_{k}"), jid(f"creep_y_{k}")]
                                             for k in range(1, nc + 1)])
            self.creep_qpos = m.jnt_qposadr[self.creep_joint_ids]  # (n, 2)
        else:
            self.creep_joint_ids = self.creep_qpos = None
        self.shake_qpos = m.jnt_qposadr[jid("shake")]
        self.jaw_qpos = m.jnt_qposadr[jid("jaw")]
        bid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731
        self.container_body = bid("container")
        self.payload_body = bid("payload")
        self.camera_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "tracker")
        # the container's inertial frame moves with the payload (load_object): make MuJoCo use
        # body_ipos / body_iquat instead of the compile-time "same frame" shortcut
        m.body_sameframe[self.container_body] = 0
        m.body_simple[self.container_body] = 0
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        self.tendon_rest = d.ten_length.copy()  # both tendons at the straight arm
        self.container_pos0 = m.body_pos[self.container_body].copy()
        self.nstate = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self.gauge_qpos_map = _sensor_qpos_map(m, self.layout.joints)

    def gauge_coordinates(self, qpos: np.ndarray) -> np.ndarray:
        """The gauge coordinates of joint positions: bend_x, bend_y, twist of each module.

        That is what the gauges see: the total bending, elastic + creep hinge; the same values
        as the sensors layout.joints, but at any (interpolated) state.

        Args:
            qpos: (..., nq) joint positions.

        Returns:
            (..., 3 n_modules) gauge coordinates [rad].
        """
        return qpos @ self.gauge_qpos_map.T

    # ------------------------------------------------------------------ servo -> ctrl
    def load_object(self, m: mujoco.MjModel, payload_kg: float, payload_pos, holding: bool = True):
        """Put the container (+ payload) mass into a model of this rig, in place.

        Args:
            m: a model of this rig (e.g. a trial model).
            payload_kg: payload mass [kg].
            payload_pos: payload centre (x, y, z) in the container frame [m].
            holding: False: no payload, and the container gravity-compensated (set down).
        """
        _load_object(self, m, payload_kg, payload_pos, holding)

    def ctrl_from_servo(self, shake, bend_left, bend_right, gripper):
        """Map servo angles [rad] to actuator controls (arrays broadcast)."""
        a = self.params.arm
        shake = np.asarray(shake, float)
        tl = self.tendon_rest[0] + a.tendon_slack - a.bend_horn_radius * np.asarray(bend_left, float)
        tr = self.tendon_rest[1] + a.tendon_slack - a.bend_horn_radius * np.asarray(bend_right, float)
        jaw = a.jaw_travel * np.clip(np.asarray(gripper, float) / a.gripper_closed_angle, 0, 1)
        return np.stack(np.broadcast_arrays(shake, np.clip(tl, 0, 1), np.clip(tr, 0, 1), jaw), axis=-1)

    # ------------------------------------------------------------------ per-trial model
    def trial_model(self, spec: TrialSpec, stiffness_scale=None, grasp_scale=1.0,
                    grasp_offset=(0.0, 0.0), yaw_rad=0.0) -> mujoco.MjModel:
        """A copy of the model with the trial's payload, grasp and stiffness variations.

        stiffness_scale: (n_modules, 3) multipliers on (bend_x, bend_y, twist) stiffness
        grasp_scale:     multiplier on both grasp stiffnesses
        grasp_offset:    (along, across) offset of the grasp point on the container [m]
        yaw_rad:         container yaw in the gripper [rad]
        """
        check(spec.container == self.container,
               f"trial container {spec.container!r} does not match the model's {self.container!r}")
        spec.validate(self.params)
        m = self.model.__copy__()
        cp = self.params.container
        a = self.params.arm
        # grasp: the container frame sits so that the grasp point is under the gripper
        gx = spec.grasp_cell * cp.bar_cell_pitch if spec.container == "bar" else 0.0
        gx += grasp_offset[0]
        gy = grasp_offset[1]
        cyaw, syaw = math.cos(yaw_rad), math.sin(yaw_rad)
        # container origin = -R(yaw) @ (gx, gy) so that container point (gx, gy) is at the axis
        m.body_pos[self.container_body] = [-(cyaw * gx - syaw * gy), -(syaw * gx + cyaw * gy),
                                           self.container_pos0[2]]
        m.body_quat[self.container_body] = [math.cos(yaw_rad / 2), 0, 0, math.sin(yaw_rad / 2)]
        px, py = spec.payload_position(cp)
        mass = spec.payload_mass_g / 1000.0
        m.body_pos[self.payload_body] = [px, py, 0.0]
        self.load_object(m, mass, (px, py, 0.0), holding=True)
        if stiffness_scale is not None:
            s = np.asarray(stiffness_scale, float).reshape(a.n_modules, 3)
            base = np.array([a.bend_stiffness, a.bend_stiffness, a.torsion_stiffness])
            m.jnt_stiffness[self.bend_joint_ids] = base[None, :] * s
            if self.creep_joint_ids is not None:  # the creep compliance scales with the module's
                kc = base[None, :2] * s[:len(self.creep_joint_ids), :2] / a.creep_fraction
                m.jnt_stiffness[self.creep_joint_ids] = kc
                m.dof_damping[m.jnt_dofadr[self.creep_joint_ids]] = kc * a.creep_tau_s
        m.jnt_stiffness[self.grasp_joint_ids] = np.array(
            [a.grasp_pitch_stiffness, a.grasp_roll_stiffness]) * grasp_scale
        return m


def _composite(m1, c1, I1, m2, c2, I2):
    """Mass, COM and (principal inertia, quat) of two rigid parts in one body frame."""
    M = m1 + m2
    c = (m1 * c1 + m2 * c2) / M
    J = np.zeros((3, 3))
    for mm, cc, II in ((m1, c1, I1), (m2, c2, I2)):
        r = cc - c
        J += II + mm * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    w, V = np.linalg.eigh(J)
    if np.linalg.det(V) < 0:
        V[:, 0] = -V[:, 0]
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, V.reshape(-1))
    return M, c, w, q


def _load_object(rig: RigModel, m: mujoco.MjModel, payload_kg: float, payload_pos, holding: bool):
    """Put the container (+ payload) mass into model m.

    The payload is rigidly inside the container, so MuJoCo treats the two as one composite body
    anyway; the composite mass, COM and inertia are written into the container body and the
    payload body itself keeps zero mass. (A separate payload body would also get its own drag
    from the viscous medium at its position, whatever its mass: a label-dependent artefact.)
    Released (holding=False): no payload, and the container is gravity-compensated.
    """
    cp = rig.params.container
    b, pb = rig.container_body, rig.payload_body
    mc = cp.bar_mass if rig.container == "bar" else cp.cross_mass
    Ic = np.diag(rig.model.body_inertia[b] * (mc / rig.model.body_mass[b]))
    pk = max(float(payload_kg), 0.0) if holding else 0.0
    ip = 0.4 * pk * cp.payload_radius ** 2
    M, c, w, q = _composite(mc, np.zeros(3), Ic, pk, np.asarray(payload_pos, float), np.eye(3) * ip)
    m.body_mass[b] = M
    m.body_ipos[b] = c
    m.body_inertia[b] = w
    m.body_iquat[b] = q
    m.body_mass[pb] = 0.0
    m.body_inertia[pb] = 0.0
    m.body_gravcomp[b] = 0.0 if holding else 1.0


def set_holding_masses(rig: RigModel, m: mujoco.MjModel, holding: bool, spec: TrialSpec | None):
    """Container + payload on the arm (holding) or set down on the table (released).

    A released container keeps the empty container's inertia (a near-massless body in the
    viscous medium would make the explicit 1 ms step unstable) but is gravity-compensated:
    the arm carries none of its weight.
    """
    pk = (spec.payload_mass_g / 1000.0) if (spec is not None and holding) else 0.0
    pos = m.body_pos[rig.payload_body].copy()
    _load_object(rig, m, pk, pos, holding)


def _sensor_qpos_map(m: mujoco.MjModel, sensors: slice) -> np.ndarray:
    """The (n, nq) matrix G with sensordata[sensors] = G @ qpos.

    For jointpos sensors and tendonpos sensors of fixed tendons (linear in qpos).
    """
    ids = range(sensors.start, sensors.stop)
    g = np.zeros((len(ids), m.nq))
    for row, sid in enumerate(ids):
        check(m.sensor_dim[sid] == 1 and m.sensor_adr[sid] == sid, "gauge sensors must be scalar, in order")
        typ, obj = m.sensor_type[sid], m.sensor_objid[sid]
        if typ == mujoco.mjtSensor.mjSENS_JOINTPOS:
            g[row, m.jnt_qposadr[obj]] = 1.0
        elif typ == mujoco.mjtSensor.mjSENS_TENDONPOS:
            for w in range(m.tendon_adr[obj], m.tendon_adr[obj] + m.tendon_num[obj]):
                check(m.wrap_type[w] == mujoco.mjtWrap.mjWRAP_JOINT, "gauge tendons must be fixed tendons")
                g[row, m.jnt_qposadr[m.wrap_objid[w]]] += m.wrap_prm[w]
        else:
            raise ValueError(f"gauge sensor {sid} has type {typ}: expected jointpos or tendonpos")
    return g


#: MuJoCo's warnings for a state it had to reset because it diverged (non-finite or huge)
_DIVERGED = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL)


def check_stable(datas, physics_dt: float) -> None:
    """Raise if the physics diverged in any of ``datas`` since the last check (and clear it).

    MuJoCo does not stop a diverging integration: it resets the state to the model's rest pose
    and goes on, so an unstable rig gives finite, plausible-looking garbage. Its warning counters
    are the one trace; they are cleared here so that each check sees only its own steps.

    Raises:
        SimParamError: naming the step and what to change.
    """
    bad = 0
    for d in datas:
        for w in _DIVERGED:
            bad += d.warning[w].number
            d.warning[w].number = 0
    check(bad == 0, f"the physics diverged ({bad} state reset(s) by MuJoCo): timing.physics_dt = "
                    f"{physics_dt * 1000:g} ms is too large for this rig's stiffest lightly damped mode "
                    "(the modules' torsion at ~118 Hz needs < 2.7 ms with the default arm.torsion_damping; "
                    "the defaults use 2 ms)")


def static_equilibrium(m: mujoco.MjModel, d: mujoco.MjData, ctrl, qpos0=None,
                       iters: int = 60, tol: float = 1e-9, max_step: float = 0.1) -> np.ndarray:
    """Joint positions at rest (qvel = 0, qacc = 0) under gravity and the controls (Newton's method).

    Args:
        m: the model (hinge and slide joints only: nq == nv).
        d: scratch data of m; its qpos, qvel, ctrl (and act) are overwritten.
        ctrl: the actuator controls (nu,).
        qpos0: the starting point (default m.qpos0).
        iters: Newton iterations at most.
        tol: convergence threshold on max |qacc|.
        max_step: largest joint change of one iteration (damped Newton) [rad or m].

    Returns:
        The rest qpos (nq,).

    Raises:
        RuntimeError: if it has not converged after ``iters`` iterations.
    """
    nv = m.nv
    assert m.nq == nv, "only hinge/slide joints are expected"
    q = np.array(m.qpos0 if qpos0 is None else qpos0, float)
    d.ctrl[:] = ctrl
    d.qvel[:] = 0
    d.act[:] = 0 if m.na else d.act

    def acc(qq):
        d.qpos[:] = qq
        mujoco.mj_forward(m, d)
        return d.qacc.copy()

    eps = 1e-6
    for _ in range(iters):
        r = acc(q)
        if np.max(np.abs(r)) < tol:
            break
        J = np.empty((nv, nv))
        for i in range(nv):
            qq = q.copy()
            qq[i] += eps
            J[:, i] = (acc(qq) - r) / eps
        dq = -np.linalg.solve(J, r)
        big = np.max(np.abs(dq))
        if big > max_step:  # damped Newton: large tilts are far from linear
            dq *= max_step / big
        q = q + dq
    else:
        raise RuntimeError(f"static equilibrium did not converge (|qacc| = {np.max(np.abs(r)):.3g})")
    return q


def equilibrium_jacobian(m: mujoco.MjModel, d: mujoco.MjData, ctrl, q, eps: float = 1e-6) -> np.ndarray:
    """The Jacobian d qacc / d qpos at q (qvel = 0), by forward differences (as static_equilibrium).

    Args:
        m: the model.
        d: scratch data of m; its qpos, qvel and ctrl are overwritten.
        ctrl: the actuator controls (nu,).
        q: the joint positions (nq,).
        eps: the finite-difference step.

    Returns:
        The (nv, nv) Jacobian.
    """
    nv = m.nv
    d.ctrl[:] = ctrl
    d.qvel[:] = 0

    def acc(qq):
        d.qpos[:] = qq
        mujoco.mj_forward(m, d)
        return d.qacc.copy()

    r = acc(np.asarray(q, float))
    J = np.empty((nv, nv))
    for i in range(nv):
        qq = np.array(q, float)
        qq[i] += eps
        J[:, i] = (acc(qq) - r) / eps
    return J


def static_equilibrium_chord(m: mujoco.MjModel, d: mujoco.MjData, ctrl, qpos0, jac,
                             iters: int = 40, tol: float = 1e-9) -> np.ndarray:
    """Rest qpos near qpos0 by the chord method: Newton steps with a fixed Jacobian ``jac``.

    One mj_forward per step. Falls back to the full Newton solve (static_equilibrium) if it does
    not converge.

    Args:
        m: the model.
        d: scratch data of m; its qpos, qvel and ctrl are overwritten.
        ctrl: the actuator controls (nu,).
        qpos0: the starting point, e.g. the nominal rig's rest pose.
        jac: the (nv, nv) Jacobian of a nearby model (equilibrium_jacobian), e.g. the nominal
            rig's at qpos0.
        iters: chord steps at most.
        tol: convergence threshold on max |qacc|.

    Returns:
        The rest qpos (nq,).

    Raises:
        RuntimeError: if the fallback Newton solve does not converge either.
    """
    q = np.array(qpos0, float)
    d.ctrl[:] = ctrl
    d.qvel[:] = 0
    lu = np.linalg.inv(jac)
    for _ in range(iters):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        r = d.qacc
        if np.max(np.abs(r)) < tol:
            return q
        q = q - lu @ r
        if not np.all(np.isfinite(q)):
            break
    return static_equilibrium(m, d, ctrl, qpos0=qpos0)
