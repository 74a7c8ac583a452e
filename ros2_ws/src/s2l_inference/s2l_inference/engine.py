"""The ROS-free core of inference_node: open windows per trial, the active readout, the decode.

The node (``inference_node.py``) only converts messages; everything that decides *when* a window
is complete and *whether* it may be decoded lives here, so it is unit-testable without DDS and
behaves identically live, in replay and under sim time:

* one :class:`~s2l_inference.sample_ring.SampleRing` per sensing stream ("bending" =
  SensorBlocks, "camera" = MarkerFrames), fed and checked by the window cutter
  (``windows.py``) that offline training cuts its trials with too;
* at SHAKE_END a window opens with the readout active at that moment (a reload never changes an
  open window): it starts at the first sample at or after ``SHAKE_END.stamp + delay_s`` and
  has the readout's training length per stream; it is complete when the sample index of its
  last sample has been reached (a later sample also counts, so a lost last sample does not
  stall it). No wall-clock time is involved anywhere;
* a window that lies wholly before the first sample this engine received (its trial ended
  before the node started: a restarted node gets the trials of the last minutes again from
  trial/events' latched history) is closed without an answer, counted in
  ``trials_before_start``: the node that ran then answered it, and a second, contradicting
  answer ("window starts before the oldest buffered sample") would only muddle the record. A
  window the node's stream reaches into is answered as always; so is a trial ABORTED once the
  stream runs;
* a complete window is cut and checked (``windows.cut_window``: buffer, gaps, dropped
  blocks, channels and rate against the readout, invisible markers, saturation) and decoded
  (``Readout.predict_one`` + the model's target scheme, restricted to the candidates).

Inputs are the ROS messages themselves or any object with the same fields (duck typing), see
``windows.py``; TrialEvents need ``trial_id``, ``kind``, ``detail`` and ``header.stamp``.
Nothing here imports rclpy.
"""
from __future__ import annotations

import dataclasses
import math
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from s2l_common.contract import ABORTED, SHAKE_END, stamp_to_ns
from s2l_common.labels import label_value

from .active_readout import ActiveReadout, load_active_readout, with_rungs
from .core import S2LConfigError, S2LError, Trial
from .core.anytime import DEFAULT_AGREE, decided
from .sample_ring import SampleRing
from .windows import (
    BENDING,
    CAMERA,
    SATURATION_V,
    SENSINGS,
    Window,
    cut_window,
    ingest_block,
    ingest_frame,
    layout_problem,
)

# Open windows kept at most; beyond, the oldest is answered as never completed.
MAX_OPEN_WINDOWS = 64

NO_READOUT = "no readout loaded: call /s2l/inference/load_readout or set readout:=..."


@dataclass
class WindowResult:
    """What the node publishes as a ComEstimate (``status`` "ok" or why there is no estimate)."""

    trial_id: str
    status: str
    stamp_ns: int
    model_id: str = ""
    sensing: str = ""
    representation: str = ""
    output: np.ndarray = field(default_factory=lambda: np.zeros(0))
    label: str = ""
    offset: float = math.nan
    target_labels: tuple[str, ...] = ()
    target_distances: np.ndarray = field(default_factory=lambda: np.zeros(0))
    margin: float = math.nan
    compute_ms: float = math.nan
    #: calibrated confidence and the out-of-distribution score (Readout.assess; NaN / empty
    #: for a readout without a calibration)
    confidence: float = math.nan
    prediction_level: float = math.nan
    prediction_set: tuple[str, ...] = ()
    target_p_values: tuple[float, ...] = ()
    ood_score: float = math.nan
    ood_threshold: float = math.nan
    window_s: float = math.nan
    provisional: bool = False
    #: the windows the status (and output) come from, one per model stream; empty when no
    #: window was cut (no readout, aborted, never completed)
    windows: tuple[Window, ...] = ()

    @property
    def ok(self) -> bool:
        return self.status == "ok"


@dataclass
class OpenWindow:
    trial_id: str
    readout: ActiveReadout      # the readout active when the window opened
    start_ns: int               # SHAKE_END + delay
    starts: list[int | None]  # first sample index per model stream (None until known)
    #: anytime: the provisional results of the readout's rungs so far, shortest first
    provisional: list[WindowResult] = field(default_factory=list)
    #: the trial's ground-truth label (TrialEvent.label of a labelled, CollectTrials, trial)
    label: str = ""


@dataclass
class Counters:
    blocks_received: int = 0
    blocks_dropped: int = 0
    frames_received: int = 0
    frames_dropped: int = 0
    trials_estimated: int = 0
    trials_failed: int = 0
    trials_before_start: int = 0     # windows wholly before the first sample: not answered
    last_compute_ms: float = math.nan


class InferenceEngine:
    """Ring buffers + open windows + the active readout; every input returns finished results.

    Args:
        buffer_s: length of each sensor ring [s]; must exceed delay + window.
        saturation_v: gauge magnitude that marks a window saturated.
        window_s, delay_s: the observation window; < 0 takes the readout's.
        candidates: labels to decode among (empty: all of the readout's).
        camera_rate_hz: the MarkerFrame rate (the message carries none).
        warn: called with a line for every dropped input and stream reset.
        remember_trials: finished trial ids remembered (a repeated SHAKE_END is ignored).
    """

    def __init__(self, *, buffer_s: float = 10.0, saturation_v: float = SATURATION_V,
                 window_s: float = -1.0, delay_s: float = -1.0, candidates: Sequence[str] = (),
                 camera_rate_hz: float = 30.0, warn: Callable[[str], None] = lambda msg: None,
                 remember_trials: int = 1000, reject_ood: bool = True,
                 anytime_confidence: float = 0.9, anytime_agree: int = DEFAULT_AGREE,
                 online_update: bool = False, online_forgetting: float = 1.0):
        self.buffer_s = float(buffer_s)
        self.saturation_v = float(saturation_v)
        self.window_s, self.delay_s = float(window_s), float(delay_s)
        self.candidates = tuple(candidates)
        self.camera_rate_hz = float(camera_rate_hz)
        #: a window flagged out of distribution: status "ood: ..." and no label (else: flag only)
        self.reject_ood = bool(reject_ood)
        #: anytime decoding (a readout with rungs): the rule that ends a trial early (core/anytime.py)
        self.anytime_confidence, self.anytime_agree = float(anytime_confidence), int(anytime_agree)
        #: online update (issue 15): a labelled trial's window is added to the active readout
        #: (Readout.update, the exact refit) once its estimate is out; windows opened before keep
        #: the readout they opened with, as after a LoadReadout
        self.online_update, self.online_forgetting = bool(online_update), float(online_forgetting)
        #: (trial id, the new active readout) per online update, for the node to save and report
        self.updates: list[tuple[str, ActiveReadout]] = []
        self.warn = warn
        self.rings: dict[str, SampleRing] = {s: SampleRing(s, buffer_s) for s in SENSINGS}
        self.active: ActiveReadout | None = None
        self.no_readout_status = NO_READOUT
        self.open: OrderedDict[str, OpenWindow] = OrderedDict()
        self._finished: OrderedDict[str, None] = OrderedDict()
        self._remember = int(remember_trials)
        self.counters = Counters()

    # -- readout ---------------------------------------------------------------------------

    def load(self, path: str, anytime: Sequence[str] = ()) -> ActiveReadout:
        """Load ``path`` and make it active for windows opened from now on.

        ``anytime``: model files of the same readout for shorter windows (``s2l-train
        --anytime-windows``); each trial then gets a provisional estimate per rung and ends at
        the first decision of the anytime rule (:func:`~s2l_inference.core.anytime.decided`).

        Raises S2LError with the exact reason; the previous readout then stays active. If the
        stream's channels are already known they are checked now, so a model for another rig is
        rejected at load time rather than at the next trial.
        """
        new = load_active_readout(path, window_s=self.window_s, delay_s=self.delay_s,
                                  candidates=self.candidates, buffer_s=self.buffer_s,
                                  camera_rate_hz=self.camera_rate_hz)
        if anytime:
            new = with_rungs(new, [load_active_readout(p, delay_s=new.delay_s, candidates=self.candidates,
                                                       buffer_s=self.buffer_s, camera_rate_hz=self.camera_rate_hz)
                                   for p in anytime])
        problems = [p for lay, s in zip(new.readout.layout, new.sensings)
                    if (p := layout_problem(lay, self.rings[s]))]
        if problems:
            raise S2LConfigError(f"{path}: " + "; ".join(problems))
        self.active = new
        return new

    def set_load_failure(self, reason: str) -> None:
        """No readout is active because loading failed: trials report this reason."""
        self.active = None
        self.no_readout_status = f"no readout loaded: {reason}"

    # -- stream input ----------------------------------------------------------------------

    def add_block(self, msg) -> list[WindowResult]:
        """One SensorBlock (bending). A malformed block is dropped, counted and remembered."""
        self.counters.blocks_received += 1
        done = ingest_block(self.rings[BENDING], msg)
        if done.dropped:
            self.counters.blocks_dropped += 1
            self.warn(f"dropped SensorBlock at index {int(msg.first_sample_index)} "
                      f"({int(msg.num_samples)} samples): {done.dropped}")
        return self._after_ingest(BENDING, done)

    def add_frame(self, msg) -> list[WindowResult]:
        """One MarkerFrame (camera, one sample). Invisible markers are stored as NaN."""
        self.counters.frames_received += 1
        done = ingest_frame(self.rings[CAMERA], msg, self.camera_rate_hz)
        if done.dropped:
            self.counters.frames_dropped += 1
            self.warn(f"dropped MarkerFrame {int(msg.frame_index)}: {done.dropped}")
        return self._after_ingest(CAMERA, done)

    def _after_ingest(self, sensing: str, done) -> list[WindowResult]:
        if not done.advanced:
            return []
        if done.note:
            # Indices of the new acquisition are unrelated to the old ones: open windows find
            # their start again by time.
            self.warn(done.note)
            for w in self.open.values():
                for i, s in enumerate(w.readout.sensings):
                    if s == sensing:
                        w.starts[i] = None
        return self._poll(sensing)

    # -- trial events ----------------------------------------------------------------------

    def event(self, msg) -> list[WindowResult]:
        """One TrialEvent: SHAKE_END opens the trial's window, ABORTED cancels it."""
        kind, tid = int(msg.kind), str(msg.trial_id)
        if kind == SHAKE_END:
            return self.shake_end(tid, stamp_to_ns(msg.header.stamp), str(msg.label))
        if kind == ABORTED:
            return self.abort(tid, str(msg.detail), stamp_to_ns(msg.header.stamp))
        return []  # SHAKE_START / WINDOW_END: completion is decided by sample index

    def shake_end(self, trial_id: str, t: int, label: str = "") -> list[WindowResult]:
        """Open the window of ``trial_id`` whose shake ended at ``t`` [ns] (``label``: its true
        label, for the online update)."""
        if trial_id in self.open or trial_id in self._finished:
            self.warn(f"trial {trial_id!r}: repeated SHAKE_END ignored")
            return []
        ar = self.active
        if ar is None:
            self._finish(trial_id)
            self.counters.trials_failed += 1
            return [WindowResult(trial_id, self.no_readout_status, t)]
        self.open[trial_id] = OpenWindow(trial_id, ar, t + int(round(ar.delay_s * 1e9)),
                                         [None] * len(ar.sensings), label=label)
        done = []
        while len(self.open) > MAX_OPEN_WINDOWS:
            # A stream that stopped for good, with nobody sending ABORTED: answer the oldest
            # trial instead of holding its window forever.
            old = self.open.popitem(last=False)[1]
            self._finish(old.trial_id)
            self.counters.trials_failed += 1
            streams = " / ".join(old.readout.sensings)
            done.append(WindowResult(
                old.trial_id, f"window never completed: {MAX_OPEN_WINDOWS} newer trials opened "
                f"since (is the {streams} stream publishing?)", old.start_ns, old.readout.model_id,
                old.readout.sensing, old.readout.representation))
        return done + self._poll(None)

    def abort(self, trial_id: str, detail: str, t: int) -> list[WindowResult]:
        """ABORTED cancels the trial's open window and answers with status "aborted: ..."
        (so whoever waits for the estimate is never left waiting)."""
        w = self.open.pop(trial_id, None)
        self._finish(trial_id)  # a SHAKE_END arriving after the abort is ignored
        if w is None:
            return []
        if all(self.rings[s].empty and not self.rings[s].resets for s in w.readout.sensings):
            # latched history from before this node's stream began: answered by the node then
            self.counters.trials_before_start += 1
            return []
        self.counters.trials_failed += 1
        ar = w.readout
        return [WindowResult(trial_id, "aborted" + (f": {detail}" if detail else ""), t,
                             ar.model_id, ar.sensing, ar.representation)]

    def _finish(self, trial_id: str) -> None:
        self._finished[trial_id] = None
        while len(self._finished) > self._remember:
            self._finished.popitem(last=False)

    # -- windows ---------------------------------------------------------------------------

    def _poll(self, sensing: str | None) -> list[WindowResult]:
        done = []
        for w in list(self.open.values()):
            if sensing is not None and sensing not in w.readout.sensings:
                continue
            if w.readout.rungs and self._anytime(w, done):
                continue   # decided early
            if self._complete(w):
                del self.open[w.trial_id]
                self._finish(w.trial_id)
                if self._before_first_sample(w):
                    self.counters.trials_before_start += 1
                    continue
                res = self.evaluate(w)
                done.append(res)
                if self.online_update and w.label:
                    self._learn(w, res)
        return done

    def _learn(self, w: OpenWindow, res: WindowResult) -> None:
        """Add a labelled trial's window to the active readout (after its estimate: prequential)."""
        ar = self.active
        if not (res.ok or res.status.startswith("ood:")):
            self.warn(f"trial {w.trial_id} (label {w.label}) not added to the readout: {res.status}")
            return
        if ar is not w.readout:
            self.warn(f"trial {w.trial_id} (label {w.label}) not added: the readout changed while its window was "
                      "open (load_readout or another update)")
            return
        if ar.rungs:
            self.warn(f"trial {w.trial_id} not added: an anytime ladder cannot be updated (its rungs would "
                      "no longer match the readout)")
            return
        try:
            new = ar.readout.update_labels([_window_trial(ar.readout, res.windows, w.trial_id)], [label_value(w.label)],
                                           trial_ids=[w.trial_id], forgetting=self.online_forgetting)
        except S2LError as exc:
            self.warn(f"trial {w.trial_id} (label {w.label}) not added to the readout: {exc}")
            return
        base = ar.model_id.split("+u")[0]
        self.active = dataclasses.replace(ar, readout=new, model_id=f"{base}+u{len(new.lineage)}")
        self.updates.append((w.trial_id, self.active))

    def replace_active(self, old: ActiveReadout, new: ActiveReadout) -> bool:
        """Make ``new`` active if ``old`` still is (the node saved an update: the file's id)."""
        if self.active is not old:
            return False
        self.active = new
        return True

    def _before_first_sample(self, w: OpenWindow) -> bool:
        """The whole window lies before the first sample of each of its streams (received since
        start-up, with no restart of the stream in between)."""
        return all((ring := self.rings[s]).first_index is not None and not ring.resets
                   and w.starts[i] + w.readout.n_frames[i] <= ring.first_index
                   for i, s in enumerate(w.readout.sensings))

    def _anytime(self, w: OpenWindow, done: list[WindowResult]) -> bool:
        """Provisional estimates of the rungs whose windows are complete; True when the rule
        decided (the last of them is then the trial's estimate and the window is closed)."""
        rungs = w.readout.rungs
        while len(w.provisional) < len(rungs) and self._complete(w, rungs[len(w.provisional)]):
            if self._before_first_sample(w):
                return False   # the full window's path counts and drops it
            res = self.evaluate(w, rungs[len(w.provisional)])
            w.provisional.append(res)
            if res.ok and decided(w.provisional, self.anytime_confidence, self.anytime_agree):
                res.provisional = False
                del self.open[w.trial_id]
                self._finish(w.trial_id)
                self.counters.trials_estimated += 1
                self.counters.last_compute_ms = res.compute_ms
                done.append(res)
                return True
            done.append(res)
        return False

    def _complete(self, w: OpenWindow, rung: ActiveReadout | None = None) -> bool:
        ar = w.readout
        n_frames = (rung or ar).n_frames
        complete = True
        for i, sensing in enumerate(ar.sensings):
            ring = self.rings[sensing]
            if w.starts[i] is None:
                w.starts[i] = ring.index_at_or_after(w.start_ns)
            if w.starts[i] is None or not ring.reached(w.starts[i] + n_frames[i] - 1):
                complete = False
        return complete

    def evaluate(self, w: OpenWindow, rung: ActiveReadout | None = None) -> WindowResult:
        """Cut and check a complete window and decode it (or say why not).

        ``rung``: a shorter window of the readout's anytime ladder; its result is provisional
        and counts in no counter (the trial's decision does).
        """
        ar = w.readout if rung is None else rung
        provisional = rung is not None
        windows = tuple(
            cut_window(self.rings[s], w.starts[i], ar.n_frames[i], saturation_v=self.saturation_v,
                       layout=ar.readout.layout[i], buffer_note=f"buffer_s={self.buffer_s:g}")
            for i, s in enumerate(ar.sensings))
        base = dict(trial_id=w.trial_id, stamp_ns=max(x.last_ns for x in windows),
                    model_id=ar.model_id, sensing=ar.sensing, representation=ar.representation,
                    windows=windows, window_s=ar.window_s, provisional=provisional)
        problems = [p.text for x in windows for p in x.problems]
        if problems:
            self.counters.trials_failed += not provisional
            return WindowResult(status="; ".join(problems), **base)
        return self._decode(ar, windows, base)

    def _decode(self, ar: ActiveReadout, windows: tuple[Window, ...], base: dict) -> WindowResult:
        count = not base["provisional"]   # a provisional estimate is counted if it becomes the decision
        ro = ar.readout
        t0 = time.perf_counter()
        try:
            y, dec, a = ro.estimate_one(_window_trial(ro, windows, base["trial_id"]), ar.candidates)
        except S2LError as exc:  # e.g. a model/stream mismatch the checks above did not foresee
            self.counters.trials_failed += count
            return WindowResult(status=f"readout failed: {exc}", **base)
        compute_ms = (time.perf_counter() - t0) * 1e3
        c = self.counters
        decoded = dict(output=np.asarray(y, dtype=np.float64), offset=float(y[0]) if ar.is_bar else math.nan,
                       target_labels=dec.candidates, target_distances=dec.distances[0],
                       margin=float(dec.margin[0]) if len(dec.candidates) > 1 else math.nan,
                       compute_ms=compute_ms, confidence=a.confidence, prediction_level=a.level,
                       prediction_set=a.prediction_set, target_p_values=a.p_values, ood_score=a.ood_score,
                       ood_threshold=a.ood_threshold)
        if a.ood and self.reject_ood:
            # an answer for a window unlike every training window would be a guess: no label
            c.trials_failed += count
            return WindowResult(status=f"ood: score {a.ood_score:.3g} > threshold {a.ood_threshold:.3g} (the window "
                                       "is unlike the readout's training windows: another container, payload "
                                       "mass or rig state?)", **decoded, **base)
        if count:
            c.trials_estimated += 1
            c.last_compute_ms = compute_ms
        return WindowResult(status="ok", label=dec.labels[0], **decoded, **base)


def _window_trial(ro, windows: tuple[Window, ...], trial_id: str):
    """The cut windows of one trial as the readout takes them: a Trial, or a tuple per stream."""
    trials = tuple(Trial(x.data, lay.sample_rate, x.channels, trial_id=trial_id, sensing=lay.sensing)
                   for x, lay in zip(windows, ro.layout))
    return trials[0] if len(trials) == 1 else trials


__all__ = ["NO_READOUT", "MAX_OPEN_WINDOWS", "WindowResult", "OpenWindow", "Counters", "InferenceEngine"]
