"""A readout loaded for live use: the model file checked against what the inference node reads
(its streams, their rates, the observation window, the candidate targets), fixed at load time.

Used by the inference engine (``engine.py``); a window keeps the readout that was active when it
opened, so reloading mid-trial never mixes models.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from .core import Readout, S2LConfigError, TargetScheme
from .windows import BENDING, CAMERA, SENSINGS, window_samples


@dataclass(frozen=True, eq=False)
class ActiveReadout:
    """A loaded readout plus everything a window needs from it, fixed at load time."""

    readout: Readout
    path: str
    model_id: str
    sensings: tuple[str, ...]       # node stream of each model stream, in model order
    window_s: float
    delay_s: float
    n_frames: tuple[int, ...]       # window length per model stream
    candidates: TargetScheme        # the model's scheme restricted to the candidate set
    #: anytime decoding: readouts of shorter windows (same streams, delay and candidates),
    #: ascending; their estimates are provisional until the decision rule stops the trial
    rungs: tuple[ActiveReadout, ...] = ()

    @property
    def target_labels(self) -> tuple[str, ...]:
        return self.candidates.labels

    @property
    def sensing(self) -> str:
        return "+".join(self.sensings)

    @property
    def representation(self) -> str:
        return self.readout.representation

    @property
    def is_bar(self) -> bool:
        return self.readout.scheme is not None and self.readout.scheme.name == "bar"

    def describe(self) -> str:
        ladder = (f"; anytime rungs {', '.join(f'{r.window_s:g}' for r in self.rungs)} s" if self.rungs else "")
        return (f"loaded {self.model_id} from {self.path}: {self.sensing} {self.representation}, "
                f"window {self.window_s:g} s after a {self.delay_s:g} s delay, "
                f"candidates {', '.join(self.target_labels)}{ladder}")


def with_rungs(main: ActiveReadout, rungs: Sequence[ActiveReadout]) -> ActiveReadout:
    """``main`` with the anytime ladder ``rungs`` (sorted by window), after checking they fit it.

    Raises:
        S2LConfigError: a rung reads other streams, starts at another delay, decodes among other
            candidates or is not shorter than the main window.
    """
    for r in rungs:
        why = []
        if r.sensings != main.sensings:
            why.append(f"streams {r.sensing} (main {main.sensing})")
        if not math.isclose(r.delay_s, main.delay_s, abs_tol=1e-9):
            why.append(f"delay {r.delay_s:g} s (main {main.delay_s:g} s)")
        if r.target_labels != main.target_labels:
            why.append(f"candidates {', '.join(r.target_labels)} (main {', '.join(main.target_labels)})")
        if not r.window_s < main.window_s:
            why.append(f"window {r.window_s:g} s, not shorter than the main {main.window_s:g} s")
        if why:
            raise S2LConfigError(f"anytime readout {r.path} does not fit {main.path}: {'; '.join(why)}; use the "
                                 "ladder files s2l-train --anytime-windows wrote with this readout")
    windows = [r.window_s for r in rungs]
    if len(set(windows)) != len(windows):
        raise S2LConfigError(f"anytime readouts repeat a window: {sorted(windows)}")
    return dataclasses.replace(main, rungs=tuple(sorted(rungs, key=lambda r: r.window_s)))


def model_id_of(readout: Readout, path: str) -> str:
    """The model file's id: what a ComEstimate names the model by.

    Args:
        readout: the readout loaded from ``path`` (``Readout.load``).
        path: the file it was loaded from.

    Returns:
        ``<file stem>-<first 12 hex digits of the model checksum>`` (``model_sha256``, over every
        metadata field and array), so a file whose channels, delay or weights differ has another
        id, whatever its training data was.

    Raises:
        S2LConfigError: the readout was not loaded from a model file (it has no checksum).
    """
    digest = readout.metadata.get("model_sha256") if readout.metadata else None
    if not digest:
        raise S2LConfigError(f"{path}: the readout has no model checksum; load it with Readout.load")
    return f"{Path(path).stem}-{digest[:12]}"


def load_active_readout(path: str, *, window_s: float = -1.0, delay_s: float = -1.0,
                        candidates: Sequence[str] = (), buffer_s: float = 10.0,
                        camera_rate_hz: float = 30.0) -> ActiveReadout:
    """Load and check a model file for live use.

    Args:
        path: the model file (``Readout.save``).
        window_s: observation window [s]; < 0 takes the model's training window.
        delay_s: window start after SHAKE_END [s]; < 0 takes the model's.
        candidates: labels to decode among (empty: all of the model's targets).
        buffer_s: the engine's ring length; delay + window must fit in it.
        camera_rate_hz: the camera stream's rate, which a camera readout must be trained at.

    Returns:
        The readout with its streams, window and candidate scheme.

    Raises:
        S2LError: the file cannot be read or does not fit (the message says why and what to do).
    """
    if window_s == 0:
        raise S2LConfigError("window_s must be > 0 (or < 0 for the model file's window)")
    ro = Readout.load(path)
    sensings = []
    for i, s in enumerate(ro.layout):
        name = s.sensing or BENDING  # an unnamed single stream is the bending gauges
        if name not in SENSINGS:
            raise S2LConfigError(
                f"{path}: model stream {i} has sensing {s.sensing!r}; inference_node reads "
                f"{BENDING!r} (/s2l/bending/raw) and {CAMERA!r} (/s2l/camera/markers); train "
                "with Trial(sensing=...) set to one of them")
        if s.sample_rate is None:
            raise S2LConfigError(f"{path}: model stream {i} ({name}) has no sample rate; train "
                                 "it on Trial objects (which carry the rate)")
        if name == CAMERA and not math.isclose(s.sample_rate, camera_rate_hz, rel_tol=1e-9):
            raise S2LConfigError(
                f"{path}: camera readout trained at {s.sample_rate:g} Hz but camera_rate_hz is "
                f"{camera_rate_hz:g}; set camera_rate_hz to the tracker's frame rate")
        sensings.append(name)
    if len(set(sensings)) != len(sensings):
        raise S2LConfigError(f"{path}: model streams {sensings} repeat a sensing stream")
    if ro.scheme is None:
        raise S2LConfigError(f"{path}: the readout has no target scheme, so it cannot be decoded "
                             "to a label; fit it with fit_labels() or scheme=...")
    model_window = ro.window
    if model_window is None and ro.n_frames is not None:
        model_window_s, model_delay_s = ro.n_frames[0] / ro.layout[0].sample_rate, 0.0
    elif model_window is not None:
        model_window_s, model_delay_s = model_window.window_s, model_window.delay_s
    else:
        model_window_s = model_delay_s = None
    w = float(window_s) if window_s >= 0 else model_window_s
    d = float(delay_s) if delay_s >= 0 else model_delay_s
    if w is None or d is None or w <= 0:
        raise S2LConfigError(f"{path}: the model file records no observation window; set "
                             "window_s (> 0) and delay_s (>= 0)")
    n_frames = tuple(window_samples(w, s.sample_rate) for s in ro.layout)
    if ro.n_frames is not None and n_frames != tuple(ro.n_frames):
        raise S2LConfigError(
            f"{path}: window_s={w:g} s gives {list(n_frames)} samples per stream, the readout was "
            f"trained on {list(ro.n_frames)}; use the model's window (window_s:=-1)")
    if d + w >= buffer_s:
        raise S2LConfigError(f"{path}: delay {d:g} s + window {w:g} s does not fit in buffer_s="
                             f"{buffer_s:g} s; raise buffer_s")
    # Restricted once here (LabelError names an unknown candidate), not per trial.
    sub = ro.scheme.subset(tuple(c for c in candidates if c) or None)
    return ActiveReadout(ro, str(path), model_id_of(ro, str(path)), tuple(sensings), w, d,
                         n_frames, sub)


__all__ = ["ActiveReadout", "load_active_readout", "model_id_of", "with_rungs"]
