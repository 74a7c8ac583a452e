"""The errors of bag -> trial extraction (all ``S2LError``s: s2l-train prints them as one line)."""
from __future__ import annotations

from ..core.errors import LabelError, S2LConfigError, S2LDataError


class BagContentError(S2LDataError):
    """A bag cannot be used: unreadable, or without the topics the chosen sensing needs."""


class UnlabelledTrialError(LabelError):
    """Trials without a label (neither in their events nor in the label file)."""


class ChannelMismatchError(S2LDataError):
    """The channel set (names, order, rate) of a sensing stream differs between bags."""


class TrialGapError(S2LDataError):
    """Samples are missing inside a trial's observation window."""


class BadWindowError(S2LDataError):
    """A trial's window fails a check of the window cutter other than a gap: dropped NaN or
    malformed blocks, invisible markers, saturation."""


class LabelFileError(S2LConfigError):
    """The label override file is malformed or names trials that are not in the bags."""


__all__ = ["BagContentError", "UnlabelledTrialError", "ChannelMismatchError", "TrialGapError",
           "BadWindowError", "LabelFileError"]
