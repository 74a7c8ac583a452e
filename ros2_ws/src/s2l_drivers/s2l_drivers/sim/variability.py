"""Seeded trial-to-trial variability.

Two sources of randomness, both reproducible bit-identically:

* the rig build (``build_draws``): module stiffness asymmetries and the grasp stiffness, drawn
  from ``SeedSequence(params.rig_seed, spawn_key=(0,))``; constant over every dataset of the rig
  (the gauge gains/offsets are drawn the same way in sensors.GaugeModel, spawn_key=(1,));
* each trial (``trial_draws``): drawn from ``SeedSequence(dataset_seed, spawn_key=(2, index))``,
  so trial ``index`` of a dataset is the same whatever the batch size, the thread count or the
  trials generated before it;
* each further shake of the same grasp (``reshake_draws``, the sequencer's re-shake): the
  impulse (amplitude, latency, length of the outward phase) and the white-noise seed are drawn
  again from ``SeedSequence(dataset_seed, spawn_key=(3, index, shake))``; everything that
  belongs to the grasp (where and how the fingers hold the container, the bridges' zeros and
  gains, the camera's shift and marker biases, the build) stays the trial's.

Nothing here depends on the trial's label: the payload enters the physics only as a mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .params import SimParams, check


@dataclass
class BuildDraws:
    """The rig's build asymmetries (build_draws): module and grasp stiffness multipliers."""

    stiffness_scale: np.ndarray   # (n_modules, 3) on (bend_x, bend_y, twist)
    grasp_scale: float


@dataclass
class TrialDraws:
    """Everything random about one trial."""

    impulse_gain: float           # multiplier on the impulse amplitude
    latency_s: float              # servo latency before the impulse starts moving
    out_s: float                  # length of the outward phase of the impulse command
    stiffness_scale: np.ndarray   # (n_modules, 3) (build x per-trial)
    grasp_scale: float
    grasp_offset: tuple           # (along, across) [m]
    yaw_rad: float
    dq0: np.ndarray               # (n_modules, 3) residual deflection [rad]
    dv0: np.ndarray               # (n_modules, 3) residual rate [rad/s]
    gauge_offset: np.ndarray      # (nch,) [V]
    gauge_drift: np.ndarray       # (nch,) [V/s]
    gauge_gain: np.ndarray        # (nch,) multiplier
    cam_shift: np.ndarray         # (2,) [px]
    cam_drift: np.ndarray         # (2,) [px/s]
    cam_marker_offset: np.ndarray  # (n_markers, 2) [px]
    noise_seed: int               # for the white noise streams
    load_age_s: float | None = None  # payload on the arm before the trial [s] (None: nominal)


def build_draws(params: SimParams) -> BuildDraws:
    """Draw the rig's build asymmetries from ``params.rig_seed``.

    Args:
        params: the rig (its rig_seed, the build spreads and n_modules).

    Returns:
        The module and grasp stiffness multipliers, clipped to [0.5, 1.5]; the modules' times
        the drift's stiffness factor after ``params.drift.session_h`` hours of use.
    """
    v = params.variability
    rng = np.random.default_rng(np.random.SeedSequence(params.rig_seed, spawn_key=(0,)))
    s = 1.0 + v.build_stiffness_spread * rng.standard_normal((params.arm.n_modules, 3))
    g = 1.0 + v.build_grasp_spread * rng.standard_normal()
    # hours of use relax the creases (params.drift; 1 on the fresh rig)
    return BuildDraws(np.clip(s, 0.5, 1.5) * params.drift.stiffness_factor(), float(np.clip(g, 0.5, 1.5)))


def trial_rng(dataset_seed: int, index: int) -> np.random.Generator:
    """The random generator of one trial, independent of every other trial's.

    Args:
        dataset_seed: the dataset's seed.
        index: the trial's index in the dataset.

    Returns:
        A Generator seeded from ``SeedSequence(dataset_seed, spawn_key=(2, index))``.
    """
    return np.random.default_rng(np.random.SeedSequence(int(dataset_seed), spawn_key=(2, int(index))))


def trial_draws(params: SimParams, build: BuildDraws, dataset_seed: int, index: int,
                container: str = "bar") -> TrialDraws:
    """Everything random about trial ``index`` of dataset ``dataset_seed``.

    The grasp-point scatter is the container's: the bar has grasp adapters, the cross has none;
    the same random numbers are drawn either way.

    Args:
        params: the rig (its variability, timing, module, gauge and marker counts).
        build: the rig's build asymmetries (build_draws), scaled by the trial's own changes.
        dataset_seed: the dataset's seed.
        index: the trial's index in the dataset.
        container: "bar" or "cross", the container the rig holds.

    Returns:
        The trial's draws, from trial_rng(dataset_seed, index) in a fixed order.
    """
    v, t = params.variability, params.timing
    n = params.arm.n_modules
    nch = params.n_gauges
    nm = params.camera.n_markers
    rng = trial_rng(dataset_seed, index)
    # the order of the draws is part of the reproducibility contract: append, never reorder
    impulse_gain = 1.0 + v.impulse_amplitude_rel * rng.standard_normal()
    latency = v.impulse_latency_max_s * rng.random()
    out_s = t.impulse_out_fraction * t.impulse_s + v.impulse_duration_jitter_s * rng.standard_normal()
    out_s = float(np.clip(out_s, 0.2 * t.impulse_s, 0.8 * t.impulse_s))
    stiff = build.stiffness_scale * (1.0 + v.trial_stiffness_rel * rng.standard_normal((n, 3)))
    grasp = build.grasp_scale * (1.0 + v.trial_stiffness_rel * rng.standard_normal())
    jitter = v.cross_grasp_position_jitter if container == "cross" else v.grasp_position_jitter
    goff = tuple(jitter * rng.standard_normal(2))
    yaw = math.radians(v.container_yaw_jitter_deg) * rng.standard_normal()
    dq0 = v.residual_angle_rad * rng.standard_normal((n, 3))
    dv0 = v.residual_rate_rad_s * rng.standard_normal((n, 3))
    dq0[:, 2] *= 0.3
    dv0[:, 2] *= 0.3
    g_off = v.gauge_offset_v * rng.standard_normal(nch) + v.gauge_common_offset_v * rng.standard_normal()
    g_drift = v.gauge_drift_v_per_s * rng.standard_normal(nch)
    g_gain = 1.0 + v.gauge_gain_rel * rng.standard_normal(nch)
    cam_shift = v.camera_shift_px * rng.standard_normal(2)
    cam_drift = v.camera_drift_px_per_s * rng.standard_normal(2)
    cam_moff = v.camera_marker_offset_px * rng.standard_normal((nm, 2))
    if rng.random() < v.camera_outlier_prob:
        cam_shift = cam_shift + v.camera_outlier_px * rng.standard_normal(2)
        cam_moff = cam_moff + v.camera_outlier_px * rng.standard_normal((nm, 2))
    if rng.random() < v.gauge_outlier_prob:
        g_off = g_off + v.gauge_outlier_v * rng.standard_normal(nch)
    noise_seed = int(rng.integers(0, 2**63 - 1))
    load_age = max(0.0, t.load_age_s + v.load_age_jitter_s * rng.standard_normal())
    return TrialDraws(float(impulse_gain), float(latency), out_s, stiff, float(grasp),
                      (float(goff[0]), float(goff[1])), float(yaw), dq0, dv0, g_off, g_drift,
                      g_gain, cam_shift, cam_drift, cam_moff, noise_seed, float(load_age))


def reshake_draws(params: SimParams, first: TrialDraws, dataset_seed: int, index: int, shake: int) -> TrialDraws:
    """The draws of shake ``shake`` (0 = the trial's own) of trial ``index``'s grasp.

    A re-shake keeps the grasp: its per-grasp draws are the trial's. What a servo command
    varies by (its amplitude, its latency of up to one PWM frame, the outward phase's length)
    is drawn again for every shake, as is the sensor noise.

    Args:
        params: the rig (its impulse variability and timing).
        first: the trial's draws (trial_draws of the same dataset_seed and index).
        dataset_seed: the dataset's seed.
        index: the trial's index in the dataset.
        shake: 0 for the trial's first shake (returns ``first``), 1, 2, ... for the re-shakes.

    Returns:
        ``first`` with the impulse and the noise seed of this shake.
    """
    check(int(shake) >= 0, f"shake must be >= 0, got {shake}")
    if shake == 0:
        return first
    v, t = params.variability, params.timing
    rng = np.random.default_rng(np.random.SeedSequence(int(dataset_seed), spawn_key=(3, int(index), int(shake))))
    # the same order and clipping as trial_draws' first three draws
    gain = 1.0 + v.impulse_amplitude_rel * rng.standard_normal()
    latency = v.impulse_latency_max_s * rng.random()
    out_s = t.impulse_out_fraction * t.impulse_s + v.impulse_duration_jitter_s * rng.standard_normal()
    out_s = float(np.clip(out_s, 0.2 * t.impulse_s, 0.8 * t.impulse_s))
    noise_seed = int(rng.integers(0, 2**63 - 1))
    return replace(first, impulse_gain=float(gain), latency_s=float(latency), out_s=out_s, noise_seed=noise_seed)


def nominal_draws(params: SimParams) -> TrialDraws:
    """The ideal trial: no variability at all, nominal build (for physics tests and the demo)."""
    n, nch, nm = params.arm.n_modules, params.n_gauges, params.camera.n_markers
    t = params.timing
    z = np.zeros
    return TrialDraws(1.0, 0.0, t.impulse_out_fraction * t.impulse_s, np.ones((n, 3)), 1.0,
                      (0.0, 0.0), 0.0, z((n, 3)), z((n, 3)), z(nch), z(nch), np.ones(nch),
                      z(2), z(2), z((nm, 2)), 0)
