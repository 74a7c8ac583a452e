"""Sensor models: bending gauges -> NI 9205 volts, pinhole projection of the markers, rendering.

Bending gauges
    Module k has 3 gauges on its surface at angles phi_j (params.gauges.angles_deg, 120 deg
    apart). A module's bending angles (theta_x, theta_y: elastic hinge + viscoelastic creep hinge,
    read as one fixed-tendon length, see model.py) and torsion (theta_z) give the gauge's strain
    proxy (positive = tension)::

        e = (r / L) * (cos(phi) * theta_y - sin(phi) * theta_x) + c_t * theta_z

    The bridge amplifier + NI 9205 then give ``v = b + G * (e + a * e^2 / e_ref)`` plus the
    per-trial offset, slow drift and gain change (variability.py), white noise, clipping to
    +-range_v and 16-bit quantisation over [-range_v, +range_v]. G and b have a build spread
    drawn once per rig (params.rig_seed).

Camera
    An ideal pinhole camera (the MJCF camera "tracker" has the same pose and fovy) maps the
    marker centres to pixels (x right, y down, origin top-left). The tracker adds a per-trial
    image shift and drift, per-marker centroid biases and white jitter; markers outside the image
    or behind the camera are reported invisible (NaN).

Rendering (optional)
    ``Renderer`` renders the "tracker" camera offscreen (EGL or OSMesa, see _gl.py) with bright
    emissive green markers, for the camera tracker of a later issue.
"""

from __future__ import annotations

import math

import numpy as np

from . import _gl
from .model import look_at_axes
from .params import SimParams

import mujoco


# --------------------------------------------------------------------------------------------
# gauges
# --------------------------------------------------------------------------------------------
class GaugeModel:
    """Bending gauges of one rig build (gains and bridge offsets drawn from the rig seed)."""

    def __init__(self, params: SimParams):
        self.p = params
        g, a = params.gauges, params.arm
        n = a.n_modules
        ang = np.radians(np.asarray(g.angles_deg, float))
        # (3 joints) -> (n_gauges per module): e = M @ [theta_x, theta_y, theta_z]
        k = a.module_radius / a.module_length
        self.M = np.stack([-k * np.sin(ang), k * np.cos(ang), np.full_like(ang, g.torsion_coupling)],
                          axis=0)  # (3, ng)
        rng = np.random.default_rng(np.random.SeedSequence(params.rig_seed, spawn_key=(1,)))
        nch = n * len(ang)
        self.gain = g.gain_v * (1.0 + g.gain_spread * rng.standard_normal(nch))
        self.bias = g.offset_v + g.offset_spread_v * rng.standard_normal(nch)
        dr = params.drift
        if dr.session_h > 0:   # hours of use: each zero drifts; a re-mounted gauge reads differently
            rates = np.random.default_rng(np.random.SeedSequence(params.rig_seed, spawn_key=(5,))).standard_normal(nch)
            self.bias = self.bias + dr.gauge_zero_v_per_h * rates * dr.session_h
            if dr.remounted:
                self.gain[dr.remount_channel] *= dr.remount_gain
                self.bias[dr.remount_channel] += dr.remount_offset_v
        self.lsb = 2.0 * g.range_v / (2 ** int(g.bits) - 1)
        self.channel_names = params.gauge_channel_names()

    def strain(self, q_joints: np.ndarray) -> np.ndarray:
        """q_joints (..., n_modules, 3) -> strain proxy (..., n_modules * 3)."""
        e = q_joints @ self.M  # (..., n, ng)
        return e.reshape(*e.shape[:-2], -1)

    def quantise(self, v: np.ndarray) -> np.ndarray:
        """Clip to the NI 9205 range and quantise to its 16-bit codes (returned as float32 V)."""
        r = self.p.gauges.range_v
        codes = np.round((np.clip(v, -r, r) + r) / self.lsb)
        return (codes * self.lsb - r).astype(np.float32)

    def volts(self, strain: np.ndarray, t: np.ndarray, trial_offset: np.ndarray,
              drift: np.ndarray, gain_factor: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """The NI 9205's quantised volts of a strain-proxy signal.

        Args:
            strain: (T, nch) strain proxy (strain()).
            t: (T,) time of each sample [s], counted from the grasp (the drift's clock).
            trial_offset: (nch,) the trial's offset per channel [V].
            drift: (nch,) the trial's drift rate per channel [V/s].
            gain_factor: (nch,) the trial's gain multiplier per channel.
            noise: (T, nch) white noise [V], or 0.

        Returns:
            (T, nch) float32 volts, clipped to the input range and quantised (quantise()).
        """
        g = self.p.gauges
        e = strain
        v = self.bias + self.gain * gain_factor * (e + g.nonlinearity * e * e / g.nonlin_ref)
        v = v + trial_offset + drift * t[:, None] + noise
        return self.quantise(v)


# --------------------------------------------------------------------------------------------
# camera
# --------------------------------------------------------------------------------------------
class PinholeCamera:
    """Projection of world points to pixels, identical to MuJoCo's camera "tracker"."""

    def __init__(self, params: SimParams):
        c = params.camera
        self.p = params
        self.width, self.height = int(c.width), int(c.height)
        self.pos = np.asarray(c.position, float)
        x, y, z = look_at_axes(c.position, c.target)
        self.R = np.stack([x, y, z], axis=1)  # columns: camera axes in world
        self.f = 0.5 * self.height / math.tan(math.radians(c.fovy_deg) / 2)
        self.cx, self.cy = self.width / 2.0, self.height / 2.0

    def project(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points to pixels.

        Args:
            pts: (..., 3) points in the world [m].

        Returns:
            (uv, in_front): (..., 2) pixel coordinates [px] (x right, y down, origin top-left)
            and a (...,) bool mask of the points in front of the camera.
        """
        pc = (pts - self.pos) @ self.R
        depth = -pc[..., 2]
        ok = depth > 1e-6
        dz = np.where(ok, depth, 1.0)
        u = self.cx + self.f * pc[..., 0] / dz
        v = self.cy - self.f * pc[..., 1] / dz
        return np.stack([u, v], axis=-1), ok

    def visible(self, uv: np.ndarray, in_front: np.ndarray) -> np.ndarray:
        """Which projected points the camera sees.

        Args:
            uv: (..., 2) pixel coordinates [px] (project()).
            in_front: (...,) bool, project()'s in-front mask.

        Returns:
            (...,) bool: in front of the camera and inside the image.
        """
        return (in_front & (uv[..., 0] >= 0) & (uv[..., 0] < self.width)
                & (uv[..., 1] >= 0) & (uv[..., 1] < self.height))


def marker_order(camera: PinholeCamera, ref_points: np.ndarray) -> np.ndarray:
    """Permutation: id j ("m%02d") -> marker site index, ordered top to bottom of the image."""
    uv, _ = camera.project(ref_points)
    return np.lexsort((uv[:, 0], np.round(uv[:, 1], 3)))


# --------------------------------------------------------------------------------------------
# rendering
# --------------------------------------------------------------------------------------------
class RenderUnavailable(RuntimeError):
    """Offscreen rendering is not available on this machine (no EGL / OSMesa)."""


class Renderer:
    """Offscreen RGB images of the "tracker" camera (use as a context manager or call close())."""

    def __init__(self, model: mujoco.MjModel, width: int | None = None, height: int | None = None,
                 camera: str = "tracker"):
        if _gl.GL_BACKEND is None:
            raise RenderUnavailable(
                "offscreen rendering unavailable: neither libEGL nor libOSMesa was found and "
                "MUJOCO_GL is not set (install e.g. libegl1 libegl-mesa0 libgl1-mesa-dri or "
                "libosmesa6)")
        w = width or model.vis.global_.offwidth
        h = height or model.vis.global_.offheight
        try:
            self._r = mujoco.Renderer(model, h, w)
        except Exception as exc:  # any GL failure means "unavailable"
            raise RenderUnavailable(f"offscreen rendering unavailable ({_gl.GL_BACKEND}): {exc}") from exc
        self._opt = mujoco.MjvOption()
        self._opt.sitegroup[:] = 1
        self.camera = camera

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """(height, width, 3) uint8 RGB of the current state (mj_forward must have run)."""
        self._r.update_scene(data, camera=self.camera, scene_option=self._opt)
        return self._r.render()

    def close(self) -> None:
        """Free the GL renderer; closing it again does nothing."""
        r, self._r = getattr(self, "_r", None), None
        if r is not None:
            r.close()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass


def rendering_available() -> tuple[bool, str]:
    """(ok, message): try a tiny offscreen render."""
    if _gl.GL_BACKEND is None:
        return False, "no EGL/OSMesa library found and MUJOCO_GL not set"
    try:
        m = mujoco.MjModel.from_xml_string(
            '<mujoco><worldbody><geom type="sphere" size=".1"/></worldbody></mujoco>')
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        r = mujoco.Renderer(m, 32, 32)
        r.update_scene(d)
        r.render()
        r.close()
        return True, f"MUJOCO_GL={_gl.GL_BACKEND}"
    except Exception as exc:
        return False, f"MUJOCO_GL={_gl.GL_BACKEND}: {exc}"


def find_markers(rgb: np.ndarray, min_area: int = 4) -> np.ndarray:
    """Centroids (k, 2) [px] of bright green blobs (a reference colour-threshold tracker)."""
    r, g, b = (rgb[..., i].astype(np.int16) for i in range(3))
    mask = (g > 150) & (g - r > 60) & (g - b > 60)
    try:
        import cv2  # optional
    except ImportError:  # pragma: no cover
        from scipy import ndimage
        lab, n = ndimage.label(mask)
        if n == 0:
            return np.zeros((0, 2))
        idx = np.arange(1, n + 1)
        cnt = ndimage.sum(mask, lab, idx)
        cy, cx = np.array(ndimage.center_of_mass(mask, lab, idx)).T
        keep = cnt >= min_area
        return np.stack([cx[keep], cy[keep]], axis=1)
    n, _, stats, cent = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    keep = stats[1:, cv2.CC_STAT_AREA] >= min_area
    return cent[1:][keep]
