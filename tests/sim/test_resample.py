"""Samples between physics steps (s2l_drivers.sim.resample)."""
from __future__ import annotations

import numpy as np
import pytest

from s2l_drivers.sim.resample import hermite, linear, step_position


def test_step_position_splits_samples_into_steps_and_fractions():
    i, u = step_position(np.arange(7), 2)
    np.testing.assert_array_equal(i, [0, 0, 1, 1, 2, 2, 3])
    np.testing.assert_array_equal(u, [0, 0.5, 0, 0.5, 0, 0.5, 0])
    i, u = step_position(np.arange(4), 1)
    np.testing.assert_array_equal(i, np.arange(4))
    assert np.all(u == 0)


def test_hermite_is_exact_at_the_ends_and_for_cubics():
    h = 0.002
    c = np.array([0.3, -2.0, 40.0, 900.0])          # p(t) = c0 + c1 t + c2 t^2 + c3 t^3

    def p(t):
        return c[0] + c[1] * t + c[2] * t ** 2 + c[3] * t ** 3

    def v(t):
        return c[1] + 2 * c[2] * t + 3 * c[3] * t ** 2

    t0 = 0.01
    for u in (0.0, 0.25, 0.5, 0.9, 1.0):
        got = hermite(np.array([p(t0)]), np.array([v(t0)]), np.array([p(t0 + h)]),
                      np.array([v(t0 + h)]), h, u)
        assert got[0] == pytest.approx(p(t0 + u * h), rel=1e-12, abs=1e-15)


def test_hermite_broadcasts_a_fraction_per_sample():
    p0, p1 = np.zeros((3, 2)), np.ones((3, 2))
    v0 = v1 = np.zeros((3, 2))
    u = np.array([0.0, 0.5, 1.0])[:, None]
    np.testing.assert_allclose(hermite(p0, v0, p1, v1, 0.002, u), [[0, 0], [0.5, 0.5], [1, 1]])


def test_linear():
    np.testing.assert_allclose(linear(np.array([1.0, 2.0]), np.array([3.0, 6.0]), 0.25), [1.5, 3.0])
