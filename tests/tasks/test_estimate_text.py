"""The prediction set as the command-line summaries print it."""
from __future__ import annotations

from types import SimpleNamespace

from s2l_tasks.estimate_text import prediction_set_text


def test_a_set_lists_its_targets():
    est = SimpleNamespace(prediction_level=0.9, prediction_set=["+3", "+4"])
    assert prediction_set_text(est) == "90 % set {+3, +4}"


def test_an_empty_set_says_that_no_target_is_plausible():
    est = SimpleNamespace(prediction_level=0.9, prediction_set=[])
    text = prediction_set_text(est)
    assert text.startswith("90 % set {} (no target plausible at 90 %")
