"""The drift scenario (SimParams.drift): the rig after hours of use, seeded and reproducible."""
from __future__ import annotations

import numpy as np
import pytest

from s2l_drivers.sim.batch import BatchSimulator
from s2l_drivers.sim.params import SimParamError, SimParams, TrialSpec
from s2l_drivers.sim.sensors import GaugeModel


def aged(hours: float, **drift) -> SimParams:
    p = SimParams.default("bending")
    p.drift.session_h = hours
    for k, v in drift.items():
        setattr(p.drift, k, v)
    return p.validate()


def trials(p: SimParams, seed: int = 3, n: int = 2):
    with BatchSimulator(p, "cross") as sim:
        return sim.simulate([TrialSpec.make("cross", 40, "coor1")] * n, seed=seed)


def dominant_hz(w: np.ndarray) -> float:
    x = w - w.mean(axis=0)
    spec = np.abs(np.fft.rfft(x, axis=0)).sum(axis=1)[1:]
    f = np.fft.rfftfreq(len(x), 1e-3)[1:]
    band = f < 20
    return float(f[band][np.argmax(spec[band])])


def test_the_fresh_rig_does_not_drift_and_an_aged_one_is_reproducible():
    fresh = trials(SimParams.default("bending"))
    zero = trials(aged(0.0))
    assert all(a.gauges.tobytes() == b.gauges.tobytes() for a, b in zip(fresh, zero))
    a, b = trials(aged(4.0)), trials(aged(4.0))
    assert all(x.gauges.tobytes() == y.gauges.tobytes() for x, y in zip(a, b))
    assert a[0].gauges.tobytes() != fresh[0].gauges.tobytes()


def test_relaxed_creases_lower_the_ringdown_frequency():
    p = aged(30.0, gauge_zero_v_per_h=0.0, remount_at_h=np.inf)   # only the stiffness loss
    assert p.drift.stiffness_factor() == pytest.approx(1 - p.drift.stiffness_loss_max, abs=1e-4)
    f_fresh = np.mean([dominant_hz(t.window_gauges().astype(float)) for t in trials(aged(0.0), n=3)])
    f_aged = np.mean([dominant_hz(t.window_gauges().astype(float)) for t in trials(p, n=3)])
    # a stiffness k times the fresh one scales the frequency by about sqrt(k)
    assert f_aged < f_fresh and f_aged / f_fresh == pytest.approx(np.sqrt(p.drift.stiffness_factor()), abs=0.06)


def test_gauge_zeros_drift_with_the_hours_and_a_remounted_gauge_reads_differently():
    fresh = GaugeModel(aged(0.0))
    drifted = GaugeModel(aged(4.0, remount_at_h=np.inf))
    shift = drifted.bias - fresh.bias
    assert np.std(shift) == pytest.approx(0.06 * 4, rel=0.5) and np.array_equal(drifted.gain, fresh.gain)
    later = GaugeModel(aged(8.0, remount_at_h=5.0))
    np.testing.assert_allclose(later.bias - fresh.bias, np.r_[2 * shift[:4], 2 * shift[4] + 0.4, 2 * shift[5:]],
                               rtol=1e-12, atol=1e-12)
    assert later.gain[4] == pytest.approx(0.8 * fresh.gain[4]) and np.array_equal(np.delete(later.gain, 4),
                                                                                 np.delete(fresh.gain, 4))


def test_drift_parameters_are_checked():
    for field, bad, msg in (("session_h", -1.0, "session_h must be >= 0"),
                            ("stiffness_loss_max", 0.95, r"stiffness_loss_max must be in \[0, 0.9\]"),
                            ("remount_channel", 12, "remount_channel must be < 12")):
        p = SimParams.default("bending")
        setattr(p.drift, field, bad)
        with pytest.raises(SimParamError, match=msg):
            p.validate()
