"""Shared simulated data and readouts for the inference tests (simulated once per run)."""
from __future__ import annotations

import pytest

pytest.importorskip("mujoco", reason="the simulated rig needs mujoco (Python >= 3.11)")

from sim_streams import simulate, train

N_TRAIN = 8  # 4 per position; the trials after them are held out


@pytest.fixture(scope="session")
def bar():
    """12 trials, 60 g on the bar at -3 / +3 alternating, gauges and markers, one sim clock."""
    return simulate(["-3", "+3"] * 6, seed=11, sensors=("gauges", "markers"))


@pytest.fixture(scope="session")
def models(bar, tmp_path_factory):
    """Readout files trained on the first N_TRAIN trials: summary, raw, and bending+camera."""
    d = tmp_path_factory.mktemp("models")
    train_trials = bar.trials[:N_TRAIN]
    paths = {"summary": d / "bar60_summary.npz", "raw": d / "bar60_raw.npz",
             "fused": d / "bar60_fused.npz", "calibrated": d / "bar60_calibrated.npz"}
    readouts = {"summary": train(bar, train_trials, paths["summary"]),
                "raw": train(bar, train_trials, paths["raw"], representation="raw"),
                "fused": train(bar, train_trials, paths["fused"], fused=True),
                # 8 trials: 80 % sets and a 20 % false-alarm level are the finest they can calibrate
                "calibrated": train(bar, train_trials, paths["calibrated"], calibrate=(0.8, 0.2))}
    for w in (1.0, 2.0):   # the anytime ladder of the calibrated readout
        paths[f"rung{w:g}"] = d / f"bar60_calibrated.anytime-{w:g}s.npz"
        readouts[f"rung{w:g}"] = train(bar, train_trials, paths[f"rung{w:g}"], calibrate=(0.8, 0.2), window_s=w)
    return paths, readouts


@pytest.fixture(scope="session")
def empty_bar():
    """2 trials of the bar without a payload (0 g): windows unlike the training windows."""
    return simulate(["0", "0"], seed=12, sensors=("gauges",), mass_g=0.0)


@pytest.fixture(scope="session")
def held_out(bar):
    return bar.trials[N_TRAIN:]
