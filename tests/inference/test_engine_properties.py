"""Properties of the inference engine at its input boundary: SensorBlock and MarkerFrame streams
with random defects (NaN/inf bursts, lost blocks, index jumps, late, repeated, re-cut, empty or
huge blocks, wrong channels, rate or sizes) around SHAKE_END events delivered at random points.

For every stream: no input makes the engine raise; every window gets exactly one answer; an
answer "ok" is exactly the answer to the undamaged stream (same samples, so the same output and
stamp); a window whose samples were damaged, lost or came with a header that cannot be trusted
is never "ok"; and the undamaged stream, however its events are timed, is "ok" (so the
properties can fail). The streams are three simulated bar trials on one clock (tests/inference
conftest), as plain objects with the message fields.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import example, given, strategies as st

from mutations import examples, one_line
from s2l_common.contract import ns_to_sec_nanosec
from s2l_inference.active_readout import load_active_readout
from s2l_inference.core import Readout, WindowSpec, bar_scheme
from s2l_inference.engine import InferenceEngine
from s2l_inference.windows import marker_channel_names
from sim_streams import BLOCK, camera_trial

N_TRIALS = 3                 # trials of the stream (3.3 s each: the 10 s ring holds them all)
CANDIDATES = ("-3", "+3")


def _stamp(ns: int) -> SimpleNamespace:
    sec, nanosec = ns_to_sec_nanosec(ns)
    return SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec), frame_id="")


@dataclass
class Piece:
    """One message of a stream before it is built: where its samples are and what it says."""

    first: int                  # first_sample_index / frame_index
    stamp: int                  # header stamp [ns]
    values: np.ndarray          # bending: (n, C) samples; camera: (2M,) xy
    names: tuple                # bending: channel names; camera: marker ids
    rate: float = 1000.0        # bending only
    visible: np.ndarray | None = None   # camera only
    num_samples: int | None = None      # a header that does not fit the data
    span: tuple[int, int] = (0, 0)      # the original sample indices it carries
    bad: bool = False           # its samples are damaged or its header cannot be trusted
    extra: dict = field(default_factory=dict)

    def message(self, sensing: str) -> SimpleNamespace:
        if sensing == "bending":
            n = self.values.shape[0] if self.num_samples is None else self.num_samples
            return SimpleNamespace(header=_stamp(self.stamp), channel_names=list(self.names),
                                   sample_rate_hz=self.rate, first_sample_index=self.first,
                                   num_samples=n, data=self.values.reshape(-1), unit="V")
        return SimpleNamespace(header=_stamp(self.stamp), frame_index=self.first, marker_ids=list(self.names),
                               xy=self.values, visible=self.visible)


@dataclass(repr=False)
class Case:
    """A clean stream of one sensing and the engine's answers to it."""

    sensing: str
    active: object              # the ActiveReadout (loaded once, shared by every engine)
    pieces: list[Piece]
    events: list[tuple[str, int]]        # (trial id, SHAKE_END stamp), in stream order
    clean: dict                          # trial id -> WindowResult of the clean stream
    spans: dict                          # trial id -> (first, end) sample index of its window

    def __repr__(self) -> str:      # hypothesis prints the fixture with a failing example
        return f"<{self.sensing} stream of {len(self.pieces)} messages, windows {self.spans}>"


def _bending_pieces(bar, trials) -> list[Piece]:
    out = []
    for tr in trials:
        for b in range(0, tr.nstep, BLOCK):
            first = tr.start_sample + b
            x = tr.gauges[b:b + BLOCK].astype(np.float32)
            out.append(Piece(first, bar.sample_ns(first), x, tuple(bar.channels), span=(first, first + len(x))))
    return out


def _camera_pieces(bar, trials) -> list[Piece]:
    ids = tuple(bar.params.marker_ids())
    out = []
    for tr in trials:
        for j in range(len(tr.frame_index)):
            f = int(tr.frame_index[j])
            out.append(Piece(f, bar.sample_ns(tr.start_sample + int(tr.frame_step[j])),
                             tr.markers_xy[j].astype(np.float32), ids,
                             visible=tr.markers_visible[j].copy(), span=(f, f + 1)))
    return out


def _engine(active) -> InferenceEngine:
    eng = InferenceEngine(candidates=CANDIDATES, warn=lambda line: _check_line(line))
    eng.active = active
    return eng


def _check_line(line: str) -> None:
    assert one_line(line), f"a warning of more than one line: {line!r}"


def run(case: Case, pieces: list[Piece], event_at: list[int]) -> dict:
    """Feed the pieces, each trial's SHAKE_END before piece ``event_at[i]``; trial id -> results."""
    eng = _engine(case.active)
    at = {}
    for (tid, t), k in zip(case.events, event_at):
        at.setdefault(min(k, len(pieces)), []).append((tid, t))
    results = []
    for k in range(len(pieces) + 1):
        for tid, t in at.get(k, []):
            results += eng.shake_end(tid, t)
        if k < len(pieces):
            msg = pieces[k].message(case.sensing)
            results += eng.add_block(msg) if case.sensing == "bending" else eng.add_frame(msg)
    out: dict = {}
    for r in results:
        out.setdefault(r.trial_id, []).append(r)
    return out


def _live_positions(case: Case) -> list[int]:
    stamps = [p.stamp for p in case.pieces]
    return [int(np.searchsorted(stamps, t)) for _, t in case.events]


def _make_case(bar, sensing, active, trials) -> Case:
    pieces = _bending_pieces(bar, trials) if sensing == "bending" else _camera_pieces(bar, trials)
    events = [(f"trial-{tr.index}", bar.shake_end_ns(tr)) for tr in trials]
    case = Case(sensing, active, pieces, events, {}, {})
    got = run(case, pieces, _live_positions(case))
    for tid, _ in events:
        (res,) = got[tid]
        assert res.status == "ok", res.status
        case.clean[tid] = res
        (w,) = res.windows
        case.spans[tid] = (w.start, w.start + w.n)
    return case


@pytest.fixture(scope="module")
def cases(bar, models, held_out, tmp_path_factory):
    """The clean bending and camera streams of three held-out trials, with their readouts (the
    camera one is trained here, on the marker windows of the training trials)."""
    paths, _ = models
    train = bar.trials[:len(bar.trials) - len(held_out)]
    cam = Readout("summary").fit_labels([camera_trial(bar, t) for t in train], None,
                                        bar_scheme(), window=WindowSpec(3.0, 0.0))
    cam_path = cam.save(tmp_path_factory.mktemp("camera") / "bar60_camera.npz")
    actives = {"bending": load_active_readout(str(paths["summary"]), candidates=CANDIDATES),
               "camera": load_active_readout(str(cam_path), candidates=CANDIDATES)}
    assert actives["camera"].readout.layout[0].channels == tuple(marker_channel_names(bar.params.marker_ids()))
    trials = held_out[:N_TRIALS]
    return {s: _make_case(bar, s, actives[s], trials) for s in actives}


# -- mutations ---------------------------------------------------------------------------------
# Each is (name, position in 0..1, parameters); positions are fractions of the stream so that
# one strategy serves both streams. Damaging mutations mark the pieces they spoil `bad`; the
# delivery ones (late, repeated, re-cut pieces) leave the samples intact.

def _at(pieces, pos: float) -> int:
    return min(int(pos * len(pieces)), len(pieces) - 1)


def _nonfinite(case, pieces, pos, p):
    k = _at(pieces, pos)
    v = pieces[k].values.copy()
    flat = v.reshape(-1)
    if case.sensing == "camera":
        vis = np.flatnonzero(np.repeat(pieces[k].visible, 2))
        if not vis.size:
            return pieces
        flat[vis[p["i"] % vis.size]] = p["value"]
    else:
        for j in range(p["burst"]):
            flat[(p["i"] + j) % flat.size] = p["value"]
    pieces[k] = replace(pieces[k], values=v, bad=True)
    return pieces


def _hide(case, pieces, pos, p):
    if case.sensing != "camera":
        return _nonfinite(case, pieces, pos, p)
    k = _at(pieces, pos)
    vis = pieces[k].visible.copy()
    vis[p["i"] % vis.size] = False
    pieces[k] = replace(pieces[k], visible=vis, bad=True)
    return pieces


def _drop(case, pieces, pos, p):
    k = _at(pieces, pos)
    lost = pieces[k:k + p["n"]]
    return pieces[:k] + [replace(q, bad=True, extra={"lost": True}) for q in lost] + pieces[k + p["n"]:]


def _jump(case, pieces, pos, p):
    """The sample counter jumps (forward: samples lost; backward: a restart) from piece k on."""
    k = max(_at(pieces, pos), 1)
    delta = max(p["delta"], -pieces[k].first)   # a uint64 counter
    if delta == 0:
        return pieces
    out = pieces[:k] + [replace(q, first=q.first + delta) for q in pieces[k:]]
    out[k] = replace(out[k], extra={**out[k].extra, "jump": True})
    return out


def _layout(case, pieces, pos, p):
    k = _at(pieces, pos)
    q = pieces[k]
    if q.bad:
        return pieces   # a second edit might undo the first (a swap swapped back)
    kind = p["kind"]
    if case.sensing == "camera":
        if kind == "rename":
            names = (q.names[1], q.names[0]) + q.names[2:]
            new = replace(q, names=names)
        elif kind == "fewer":
            new = replace(q, names=q.names[:-1])
        elif kind == "more":
            new = replace(q, names=q.names + ("m99",))
        elif kind == "xy":
            new = replace(q, values=q.values[:-1])
        elif kind == "empty":
            new = replace(q, names=(), values=q.values[:0], visible=q.visible[:0])
        else:
            new = replace(q, visible=q.visible[:-1])
    elif kind == "rename":
        new = replace(q, names=(q.names[1], q.names[0]) + q.names[2:])
    elif kind == "fewer":
        new = replace(q, names=q.names[:-1], values=q.values[:, :-1].copy())
    elif kind == "more":
        new = replace(q, names=q.names + ("extra",), values=np.hstack([q.values, q.values[:, :1]]))
    elif kind == "rate":
        new = replace(q, rate=p["rate"])
    elif kind == "num_samples":
        n = q.values.shape[0]
        new = replace(q, num_samples=p["n"] if p["n"] != n else n + 1)
    elif kind == "data":
        new = replace(q, values=q.values[:-1] if p["n"] % 2 else np.vstack([q.values, q.values[:1]]),
                      num_samples=q.values.shape[0])
    else:   # empty: no samples at all
        new = replace(q, values=q.values[:0])
    pieces[k] = replace(new, bad=True)
    return pieces


def _late(case, pieces, pos, p):
    """Piece k is delivered m pieces later."""
    k = _at(pieces, pos)
    q = pieces.pop(k)
    pieces.insert(min(k + p["m"], len(pieces)), q)
    return pieces


def _repeat(case, pieces, pos, p):
    """Piece k is delivered again, m pieces later."""
    k = _at(pieces, pos)
    pieces.insert(min(k + p["m"], len(pieces)), replace(pieces[k]))
    return pieces


def _recut(case, pieces, pos, p):
    """Bending: the clean blocks k..k+m as one block (up to the whole stream), or block k in
    smaller ones; the samples are the same."""
    if case.sensing != "bending":
        return pieces
    k = _at(pieces, pos)
    run_ = [q for q in pieces[k:k + p["m"]] if not q.bad and not q.extra and q.num_samples is None]
    if len(run_) != len(pieces[k:k + p["m"]]) or not run_ or any(
            a.first + a.values.shape[0] != b.first for a, b in zip(run_, run_[1:])):
        return pieces
    if p["m"] == 1:
        q = run_[0]
        cut = sorted({c for c in p["cuts"] if 0 < c < q.values.shape[0]})
        parts = np.split(np.arange(q.values.shape[0]), cut)
        new = [replace(q, first=q.first + int(ix[0]), stamp=q.stamp + int(ix[0]) * 1_000_000,
                       values=q.values[ix]) for ix in parts]
    else:
        new = [replace(run_[0], values=np.vstack([q.values for q in run_]),
                       span=(run_[0].span[0], run_[-1].span[1]))]
    return pieces[:k] + new + pieces[k + len(run_):]


def _huge(case, pieces, pos, p):
    """Bending: a valid block longer than the ring (10 s) before the stream."""
    if case.sensing != "bending":
        return pieces
    q = pieces[0]
    n = p["n"]
    x = np.resize(q.values, (n, q.values.shape[1]))
    return [replace(q, first=max(q.first - n, 0), stamp=q.stamp - n * 1_000_000, values=x, span=(0, 0))] + pieces


def _whole_stream(case, pieces, pos, p):
    """Every block at another rate or with other channel names: a stream the readout was not
    trained for."""
    if case.sensing == "camera":
        return [replace(q, names=tuple(f"x{m}" for m in q.names), bad=True) for q in pieces]
    if p["kind"] == "rate":
        return [replace(q, rate=p["rate"], bad=True) for q in pieces]
    return [replace(q, names=tuple(f"x{c}" for c in q.names), bad=True) for q in pieces]


positions = st.floats(0.0, 1.0, allow_nan=False)
bad_values = st.sampled_from([math.nan, math.inf, -math.inf])
rates = st.sampled_from([0.0, -1000.0, math.nan, math.inf, 999.0, 2000.0, 1000.0001, 1e-300, 1e7, 1e300])
deltas = st.one_of(st.integers(-3000, 3000), st.sampled_from([-10**12, 10**12, 2**63, 2**64 - 10**6]))

MUTATIONS = {
    "nonfinite": (_nonfinite, st.fixed_dictionaries({"i": st.integers(0, 10**6), "value": bad_values,
                                                      "burst": st.integers(1, 400)})),
    "hide": (_hide, st.fixed_dictionaries({"i": st.integers(0, 100), "value": bad_values, "burst": st.just(1)})),
    "drop": (_drop, st.fixed_dictionaries({"n": st.integers(1, 20)})),
    "jump": (_jump, st.fixed_dictionaries({"delta": deltas})),
    # one message whose header does not fit the stream or its own data
    "names": (_layout, st.fixed_dictionaries({"kind": st.sampled_from(["rename", "fewer", "more", "empty"])})),
    "rate": (_layout, st.fixed_dictionaries({"kind": st.just("rate"), "rate": rates})),
    "sizes": (_layout, st.fixed_dictionaries({"kind": st.sampled_from(["num_samples", "data", "xy", "visible"]),
                                              "n": st.sampled_from([0, 1, 19, 21, 2**32 - 1])})),
    "late": (_late, st.fixed_dictionaries({"m": st.integers(1, 30)})),
    "repeat": (_repeat, st.fixed_dictionaries({"m": st.integers(0, 30)})),
    "recut": (_recut, st.fixed_dictionaries({"m": st.sampled_from([1, 2, 5, 50, 10**4]),
                                             "cuts": st.lists(st.integers(1, BLOCK - 1), max_size=4)})),
    "huge": (_huge, st.fixed_dictionaries({"n": st.sampled_from([10_001, 25_000])})),
    "whole_stream": (_whole_stream, st.fixed_dictionaries({"kind": st.sampled_from(["rate", "names"]),
                                                            "rate": st.sampled_from([2000.0, 500.0])})),
}

mutation = st.sampled_from(sorted(MUTATIONS)).flatmap(
    lambda name: st.tuples(st.just(name), positions, MUTATIONS[name][1]))


def mutate(case: Case, muts) -> list[Piece]:
    """The clean pieces after the mutations (lost pieces still listed, marked ``lost``)."""
    pieces = list(case.pieces)
    for name, pos, p in muts:
        pieces = MUTATIONS[name][0](case, pieces, pos, p)
    return pieces


def spoiled(case: Case, pieces: list[Piece], tid: str) -> bool:
    """Whether a damaging mutation hit the window of ``tid``: a damaged or lost piece inside it,
    a counter jump strictly inside it (a hole in the indices), or a stream of another layout."""
    lo, hi = case.spans[tid]
    for q in pieces:
        a, b = q.span
        if q.bad and a < hi and b > lo:
            return True
        if q.extra.get("jump") and lo < a < hi:
            return True
    return False


def check_answers(case: Case, muts, event_at) -> None:
    pieces = mutate(case, muts)
    got = run(case, [q for q in pieces if not q.extra.get("lost")], event_at)
    assert set(got) <= set(case.clean), f"answers for trials never opened: {sorted(set(got) - set(case.clean))}"
    for tid, clean in case.clean.items():
        answers = got.get(tid, [])
        assert len(answers) <= 1, f"{tid}: {len(answers)} answers"
        if not answers:
            continue    # the damaged stream never reached the window's end (a live stream would)
        (res,) = answers
        assert one_line(res.status), f"{tid}: status of more than one line: {res.status!r}"
        if res.ok:
            assert not spoiled(case, pieces, tid), f"{tid}: 'ok' from a damaged window"
            np.testing.assert_array_equal(res.output, clean.output, err_msg=f"{tid}: 'ok' but another output")
            assert (res.label, res.stamp_ns) == (clean.label, clean.stamp_ns), tid
            (w,) = res.windows
            np.testing.assert_array_equal(w.data, clean.windows[0].data)
        else:
            assert res.label == "" and len(res.output) == 0, f"{tid}: an estimate with status {res.status!r}"


@pytest.mark.parametrize("sensing", ["bending", "camera"])
@examples(100)
@given(muts=st.lists(mutation, max_size=3), when=st.lists(st.floats(0.0, 1.0), min_size=N_TRIALS,
                                                          max_size=N_TRIALS))
@example(muts=[], when=[1.0] * N_TRIALS)                                   # replay: events after the data
@example(muts=[("nonfinite", 0.5, {"i": 7, "value": math.nan, "burst": 1})], when=[0.0] * N_TRIALS)
@example(muts=[("recut", 0.0, {"m": 10**4, "cuts": []})], when=[0.0] * N_TRIALS)   # one block, whole stream
@example(muts=[("jump", 0.5, {"delta": 2**64 - 10**6})], when=[0.0] * N_TRIALS)
# found: a block declaring 1e300 Hz made the ring allocate 1e301 samples (ValueError from numpy)
@example(muts=[("rate", 0.1, {"kind": "rate", "rate": 1e300})], when=[0.0] * N_TRIALS)
def test_damaged_streams_never_give_an_ok_from_bad_samples(cases, sensing, muts, when):
    case = cases[sensing]
    live = _live_positions(case)
    # SHAKE_END anywhere from its live position to after the data (late delivery, replay)
    n = len(case.pieces)
    event_at = [int(p + w * (n - p)) for p, w in zip(live, when)]
    if not muts:
        got = run(case, case.pieces, event_at)
        assert all(len(got[t]) == 1 and got[t][0].ok for t in case.clean), \
            {t: [r.status for r in got.get(t, [])] for t in case.clean}
    check_answers(case, muts, event_at)
