"""The anytime ladder (core/anytime.py): rungs are the readouts of the cut windows; the decision rule."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from s2l_inference.core import Readout, leave_one_out, window_trials
from s2l_inference.core.anytime import Ladder, decided
from s2l_inference.core.errors import S2LConfigError


@pytest.fixture
def ladder_and_trials(synth):
    labels = ["-3", "-2", "+2", "+3"] * 10
    trials = synth(labels, targets="bar", T=300, C=3, fs=100.0, seed=31, as_trial=True, noise=0.3)
    lad = Ladder.train(trials[:24], None, "bar", [1.0, 2.0, 3.0], leave_one_out, representation="raw",
                       level=0.8, false_alarm=0.2)
    return lad, trials


def test_each_rung_is_the_readout_of_its_window(ladder_and_trials):
    lad, trials = ladder_and_trials
    direct = Readout("raw").fit_labels(window_trials(trials[:24], 2.0), None, "bar")
    rungs = list(lad.iter_rungs(trials[30]))
    assert [r.window_s for r in rungs] == [1.0, 2.0, 3.0]
    np.testing.assert_allclose(rungs[1].output, direct.predict(window_trials([trials[30]], 2.0))[0], atol=1e-12)
    assert all(r.assessment.calibrated for r in rungs)


def test_the_decision_waits_for_agreeing_confident_rungs_or_the_full_window(ladder_and_trials):
    lad, trials = ladder_and_trials
    first, seen = lad.decide(trials[30], threshold=0.0, agree=1)     # the first rung, whatever it says
    assert first.window_s == 1.0 and len(seen) == 1
    last, seen = lad.decide(trials[30], threshold=1.01)              # confidence never reaches 1
    assert last.window_s == 3.0 and len(seen) == 3
    # three agreeing rungs needed: with three rungs the earliest decision is the last one
    agreed, seen = lad.decide(trials[30], threshold=0.0, agree=3)
    assert agreed.window_s == 3.0 and (len({r.label for r in seen}) == 1) == decided(seen, 0.0, 3)
    with pytest.raises(S2LConfigError, match="agree must be >= 1"):
        lad.decide(trials[30], threshold=0.5, agree=0)


def test_disagreeing_rungs_do_not_decide(ladder_and_trials):
    lad, trials = ladder_and_trials
    rungs = list(lad.iter_rungs(trials[30]))
    flipped = [rungs[0], dataclasses.replace(rungs[1], decoding=dataclasses.replace(
        rungs[1].decoding, labels=("never",)))]
    assert not decided(flipped, 0.0, 2) and decided(flipped[:1], 0.0, 1)


def test_a_ladder_needs_ascending_windows(ladder_and_trials):
    lad, _ = ladder_and_trials
    with pytest.raises(S2LConfigError, match="ascending"):
        Ladder((2.0, 1.0), lad.readouts[:2])
    with pytest.raises(S2LConfigError, match="one readout per window"):
        Ladder((1.0, 2.0), lad.readouts)
