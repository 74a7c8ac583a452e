"""Bags with exactly the defect under test, written with s2l_common.bags.BagWriter (shared by
the offline tests; a module of its own so that it never collides with another folder's conftest)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from s2l_common import bags
from s2l_common.contract import TRIAL_EVENT_KINDS

SEED = 5
CHANNELS = [f"g{i}" for i in range(3)]
FS = 1000.0
T0 = 1_800_000_000_000_000_000


def write_synthetic_bag(path: Path, trials, channels=CHANNELS, fs=FS, drop_blocks=(), with_gauges=True,
                        block=20):
    """A bag in the live graph's format: continuous 20-sample SensorBlocks and TrialEvents.

    trials: list of dicts (trial_id, label, container, mass, ringdown_s [window end after SHAKE_END],
    aborted). Trial k's SHAKE_START is at 4 s * k + 0.1 s, SHAKE_END 0.2 s later. The signal of
    each channel is a label-dependent offset plus a decaying sine, so that readouts can learn.
    drop_blocks: indices of SensorBlocks left out (a DAQ overflow)."""
    dt_ns = int(round(1e9 / fs))
    n_total = int(4.0 * fs) * len(trials)
    t = np.arange(n_total) / fs
    data = np.zeros((n_total, len(channels)), np.float32)
    rng = np.random.default_rng(0)
    for k, tr in enumerate(trials):
        s0 = int(4.0 * fs) * k
        lab = str(tr.get("label") or "coor1")
        off = {"coor1": 1.0, "coor2": 2.0, "coor3": -1.0, "coor4": -2.0}.get(lab, 0.5)
        tt = t[s0:s0 + int(4.0 * fs)] - t[s0]
        for c in range(len(channels)):
            data[s0:s0 + tt.size, c] = (off * (c + 1) + np.exp(-tt) * np.sin(2 * np.pi * 6 * tt)
                                        + 0.05 * rng.standard_normal(tt.size))
    with bags.BagWriter(path) as w:
        events = []
        for k, tr in enumerate(trials):
            start = T0 + int((4.0 * k + 0.1) * 1e9)
            end = start + int(0.2e9)
            kinds = [("SHAKE_START", start), ("SHAKE_END", end)]
            if tr.get("aborted"):
                kinds.append(("ABORTED", end + int(0.5e9)))
            elif tr.get("ringdown_s", 3.0) is not None:
                kinds.append(("WINDOW_END", end + int(tr.get("ringdown_s", 3.0) * 1e9)))
            for kind, st in kinds:
                events.append((st, bags.make_msg(
                    "s2l_msgs/msg/TrialEvent", header=bags.header(st), trial_id=tr["trial_id"],
                    kind=TRIAL_EVENT_KINDS[kind], container=tr.get("container", "cross"),
                    payload_mass_g=float(tr.get("mass", 100.0)), label=tr.get("label", "") or "",
                    detail="operator stop" if kind == "ABORTED" else "")))
        msgs = [(st, "/s2l/trial/events", m) for st, m in events]
        if with_gauges:
            for b in range(n_total // block):
                if b in drop_blocks:
                    continue
                first = b * block
                msgs.append((T0 + (first + block) * dt_ns, "/s2l/bending/raw", bags.make_msg(
                    "s2l_msgs/msg/SensorBlock", header=bags.header(T0 + first * dt_ns, "daq"),
                    channel_names=list(channels), sample_rate_hz=fs, first_sample_index=first,
                    num_samples=block, data=data[first:first + block].reshape(-1), unit="V")))
        for st, topic, m in sorted(msgs, key=lambda x: x[0]):
            w.write(topic, m, st)
    return data


def synthetic_trials(n_per_class=3, **extra):
    out = []
    for _ in range(n_per_class):
        for c in ("coor1", "coor2", "coor3", "coor4"):
            out.append(dict(trial_id=f"T-{len(out):03d}", label=c, **extra))
    return out
