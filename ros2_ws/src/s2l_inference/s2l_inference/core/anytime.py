"""Anytime decoding: a ladder of readouts for growing windows, and the rule that stops early.

The paper decodes one fixed 3 s window. A robot may move on sooner when the ringdown has said
enough. A *ladder* holds one calibrated readout per window length (e.g. 0.5 s steps to 3 s),
all trained on the same trials, each window starting where the full one does (SHAKE_END +
delay). While a trial's window grows, each rung gives a provisional estimate with its
confidence (core/confidence.py); the **decision** is the first rung at which the last
``agree`` rungs (default 3) give the same label, each with a confidence of at least the
threshold, or the last rung (the full window) when that never happens.

Plain numpy; the live node publishes the rungs as provisional ComEstimates (``final`` false).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .confidence import DEFAULT_LEVEL, check_level
from .errors import S2LConfigError
from .novelty import DEFAULT_FALSE_ALARM
from .readout import Assessment, Readout
from .targets import Decoding, TargetScheme, as_scheme
from .trials import window_trials

#: consecutive rungs that must agree before an early decision (chosen on probe seeds, not on
#: the evaluation seeds of make paper: docs/readout.md)
DEFAULT_AGREE = 3


@dataclass(frozen=True)
class Rung:
    """One window of the ladder on one trial: its estimate and how far to trust it."""

    window_s: float
    output: np.ndarray
    decoding: Decoding
    assessment: Assessment

    @property
    def label(self) -> str:
        """The decoded label of this window."""
        return self.decoding.labels[0]

    @property
    def confidence(self) -> float:
        """The decoding's calibrated confidence."""
        return self.assessment.confidence


def decided(rungs: Sequence[Any], threshold: float, agree: int = DEFAULT_AGREE) -> bool:
    """Whether the rungs so far decide (the rule of :meth:`Ladder.decide`).

    They do when the last ``agree`` of them give one label, each with a confidence of at least
    ``threshold``. A rung is anything with a ``label`` and a ``confidence`` (a :class:`Rung`,
    the live engine's provisional results).

    Raises:
        S2LConfigError: ``agree`` < 1.
    """
    if agree < 1:
        raise S2LConfigError(f"agree must be >= 1 rung, got {agree}")
    last = rungs[-agree:]
    return (len(last) == agree and len({x.label for x in last}) == 1
            and all(x.confidence >= threshold for x in last))


@dataclass(frozen=True, eq=False)
class Ladder:
    """Calibrated readouts for ascending window lengths (the last one is the full window).

    Attributes:
        windows: the window lengths [s], ascending.
        readouts: one calibrated :class:`Readout` per window.
        delay_s: where every window starts after SHAKE_END [s].
    """

    windows: tuple[float, ...]
    readouts: tuple[Readout, ...]
    delay_s: float = 0.0

    def __post_init__(self) -> None:
        w = tuple(float(x) for x in self.windows)
        if not w or len(w) != len(self.readouts) or any(b <= a for a, b in zip(w, w[1:])) or w[0] <= 0:
            raise S2LConfigError(f"a ladder needs one readout per window and ascending windows > 0, got {w}")
        object.__setattr__(self, "windows", w)
        object.__setattr__(self, "readouts", tuple(self.readouts))

    @classmethod
    def train(cls, trials: Sequence[Any], labels: Sequence[Any] | None, targets_by_label: Any,
              windows: Sequence[float], protocol: Callable[..., Any], *, delay_s: float = 0.0,
              representation: str = "summary", ridge: float = 0.0, level: float = DEFAULT_LEVEL,
              false_alarm: float = DEFAULT_FALSE_ALARM, **protocol_kw: Any) -> Ladder:
        """One readout per window, each fitted and calibrated as ``s2l-train`` does it.

        Args:
            trials: training trials long enough for the longest window (from SHAKE_END).
            labels: their labels (None: each Trial's label).
            targets_by_label: the target scheme.
            windows: the window lengths [s], ascending.
            protocol: the validation protocol whose held-out outputs calibrate each rung
                (e.g. :func:`leave_one_out`).
            delay_s: the windows' start after SHAKE_END.
            representation: the readouts' representation.
            ridge: the readouts' ridge penalty (passed to the protocol too).
            level: the calibration's coverage level.
            false_alarm: the OOD flag's false-alarm level.
            **protocol_kw: passed to ``protocol`` (e.g. ``candidates``).

        Returns:
            The ladder.
        """
        scheme = as_scheme(targets_by_label)
        check_level(level)
        out = []
        for w in windows:
            cut = window_trials(trials, float(w), delay_s)
            res = protocol(cut, labels, scheme, representation=representation, ridge=ridge, **protocol_kw)
            ro = Readout(representation, ridge=ridge).fit_labels(cut, labels, scheme)
            out.append(ro.calibrate(cut, res, level=level, false_alarm=false_alarm))
        return cls(tuple(windows), tuple(out), delay_s)

    def iter_rungs(self, trial: Any, candidates: Sequence[Any] | None = None):
        """Each rung's estimate of one trial, shortest window first.

        The trial must be long enough for the longest window.
        """
        for w, ro in zip(self.windows, self.readouts):
            cut = window_trials([trial], w, self.delay_s)[0]
            scheme: TargetScheme = ro.scheme.subset(candidates)
            y, dec, a = ro.estimate_one(cut, scheme)
            yield Rung(w, y, dec, a)

    def decide(self, trial: Any, threshold: float, candidates: Sequence[Any] | None = None,
               agree: int = DEFAULT_AGREE) -> tuple[Rung, list[Rung]]:
        """The decision of one trial.

        The first rung at which the last ``agree`` rungs all decode the same label with a
        confidence of at least ``threshold``; else the full window. One confident rung is not
        enough: every rung is another look at the same trial, and a rule that stops at the
        first confident one stops on a wrong label more often than the confidence says (on
        the bar, 0.9 at 0.5 s with 88 % of those right). (Whether the window is out of
        distribution is the caller's separate question: the node's ``ood_action``.)

        Args:
            trial: the trial (long enough for the longest window).
            threshold: the confidence every agreeing rung must reach.
            candidates: the labels to decode among (default: the readouts' scheme).
            agree: how many consecutive rungs must agree (1: the first confident rung).

        Returns:
            ``(decision, the rungs up to and including it)``.
        """
        return first_decision(self.iter_rungs(trial, candidates), threshold, agree)


def first_decision(rungs: Iterable[Rung], threshold: float, agree: int = DEFAULT_AGREE) -> tuple[Rung, list[Rung]]:
    """Walk ``rungs`` to the decision of :meth:`Ladder.decide`.

    The rungs come shortest window first and are consumed lazily (a live ladder computes no
    window beyond the decision).

    Returns:
        ``(decision, the rungs up to and including it)``; the last rung when none decides.
    """
    seen: list[Rung] = []
    for r in rungs:
        seen.append(r)
        if decided(seen, threshold, agree):
            break
    return seen[-1], seen


__all__ = ["DEFAULT_AGREE", "Ladder", "Rung", "decided", "first_decision"]
