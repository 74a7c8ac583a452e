"""Seeded synthetic ringdown trials for the readout-core tests (no files, no ROS)."""

from __future__ import annotations

import numpy as np
import pytest

from s2l_inference.core import Trial, as_scheme


def synth_trials(labels, targets="cross", *, T=200, C=4, fs=100.0, seed=0, noise=0.05,
                 as_trial=False, sensing="bend", shake_s=0.0, coupling=1.0):
    """One damped multi-channel ringdown per label; the target vector shifts each channel's
    static offset, amplitude and frequency through a fixed random coupling, plus noise."""
    scheme = as_scheme(targets)
    rng = np.random.default_rng(seed)
    k = scheme.dim
    M = rng.normal(size=(C, k)) * coupling
    f0 = rng.uniform(1.5, 6.0, size=C)
    tau = rng.uniform(0.4, 1.5, size=C)
    n_total = int(round(shake_s * fs)) + T
    t = np.arange(n_total) / fs
    out = []
    for i, lab in enumerate(labels):
        c = scheme.vector(lab)
        eff = M @ c
        phase = rng.uniform(0, 0.3, size=C)
        te = np.clip(t - shake_s, 0, None)
        x = (0.3 * eff + (1.0 + 0.2 * eff) * np.exp(-te[:, None] / tau)
             * np.sin(2 * np.pi * (f0 + 0.1 * eff) * te[:, None] + phase)
             + noise * rng.normal(size=(n_total, C)))
        if as_trial:
            out.append(Trial(x, fs, tuple(f"{sensing}{j}" for j in range(C)), trial_id=f"t{i:03d}",
                             sensing=sensing, label=scheme.resolve(lab), shake_end_s=shake_s))
        else:
            out.append(x)
    return out


@pytest.fixture
def synth():
    return synth_trials


@pytest.fixture
def cross_labels():
    return [f"coor{1 + (i % 4)}" for i in range(16)]
