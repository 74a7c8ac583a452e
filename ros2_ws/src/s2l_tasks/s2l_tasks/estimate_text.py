"""How a ComEstimate's confidence reads in the command-line summaries (s2l-demo, s2l-regrasp)."""

from __future__ import annotations

from typing import Any


def prediction_set_text(est: Any) -> str:
    """The estimate's conformal prediction set as a user reads it.

    Args:
        est: a ComEstimate (``prediction_set``, ``prediction_level``).

    Returns:
        ``"90 % set {+3, +4}"``; an empty set says what it means: no target is plausible at that
        level (the window lies beyond every training target), whatever the runner-up confidence.
    """
    level = f"{100 * est.prediction_level:.0f} %"
    cells = ", ".join(est.prediction_set)
    if not cells:
        return f"{level} set {{}} (no target plausible at {level}: the window lies beyond the training targets)"
    return f"{level} set {{{cells}}}"


__all__ = ["prediction_set_text"]
