"""Sensor samples between physics steps.

The physics steps every ``timing.physics_dt`` (2 ms); the gauges sample every ``timing.timestep``
(1 ms) and the camera on its 30 Hz grid, so most samples fall between two physics states. A
sample at fractional step ``i + u`` (0 <= u < 1) is read from the states at steps i and i + 1:

* joint coordinates (what the bending gauges see) by cubic Hermite interpolation of positions and
  velocities, which is exact to O(h^4) for the smooth ringdown (its modes are below 120 Hz, a
  quarter of the 2 ms step's Nyquist rate);
* everything else MuJoCo's sensors give (marker positions, the container's axis, the object COM,
  servo shafts) linearly between the two steps' sensor values (those are sensor positions in the
  world, whose error is below a micrometre here: truth and camera, not the gauges).

Batch trials (``batch.py``) and the live rig (``stepper.py``) both read their samples through
these functions, so a live trial and a generated one see the same signal by construction.
"""

from __future__ import annotations

import numpy as np


def step_position(samples_from_start: np.ndarray, samples_per_step: int) -> tuple[np.ndarray, np.ndarray]:
    """Physics step index and fraction of each sample.

    Args:
        samples_from_start: sample indices counted from a physics step boundary (integers >= 0).
        samples_per_step: gauge samples per physics step (timing.samples_per_step).

    Returns:
        (i, u): integer step indices and fractions in [0, 1) with sample = (i + u) * samples_per_step.
    """
    s = np.asarray(samples_from_start, np.int64)
    i = s // samples_per_step
    return i, (s - i * samples_per_step) / float(samples_per_step)


def hermite(p0: np.ndarray, v0: np.ndarray, p1: np.ndarray, v1: np.ndarray, h: float,
            u: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation between two states h seconds apart.

    Args:
        p0: positions at the start of the step, (..., k).
        v0: velocities at the start of the step, (..., k).
        p1: positions at its end, (..., k).
        v1: velocities at its end, (..., k).
        h: the step [s].
        u: fraction of the step, broadcast against the leading axes (..., 1) or scalar.

    Returns:
        Positions at the fraction u, (..., k); exactly p0 at u = 0 and p1 at u = 1.
    """
    u = np.asarray(u, float)
    u2 = u * u
    u3 = u2 * u
    return ((2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * h * v0
            + (3 * u2 - 2 * u3) * p1 + (u3 - u2) * h * v1)


def linear(x0: np.ndarray, x1: np.ndarray, u: np.ndarray) -> np.ndarray:
    """x0 + u (x1 - x0): sensor values at the fraction u of a step."""
    u = np.asarray(u, float)
    return x0 + u * (x1 - x0)
