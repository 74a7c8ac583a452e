"""Fault injection for the simulated rig (ROS-free): what `rig_sim` does to its own output when
asked through its `rig_sim/fault/...` services, so that the rest of the graph can be tested
against the faults the real rig has (docs/drivers.md, "Fault injection"):

* ``unplug_maestro``: the Maestro emulator's pseudo-terminal is closed (servo_driver sees an I/O
  error, as when the USB cable is pulled) for ``fault_unplug_s`` seconds of sim time, then a new
  one is opened behind the same path (servo_driver reconnects by itself). The simulated servos
  hold their last pulse meanwhile;
* ``drop_samples``: the next ``fault_gap_samples`` gauge samples are not published, from the next
  block boundary on: a jump in ``first_sample_index``, as a DAQ buffer overrun leaves (see
  ``daq.py``); the block in which the gap ends is published from the first sample after it;
* ``nan_burst``: the next ``fault_nan_samples`` samples read NaN on the channels of
  ``fault_nan_channels`` (comma-separated names; empty = every channel), from the next sample on:
  an open bridge.

Each request is taken up by the simulation loop at the sample it is about to simulate, so a fault
always lies in the future of what was published; the answer names its sample range and stamps
(``Fault.describe``). `FaultInjector` is fed by the loop thread (``step``, ``apply``) and by the
service callbacks (``request``, from another thread).
"""
from __future__ import annotations

import queue
import threading
from dataclasses import dataclass

import numpy as np

KINDS = ("unplug_maestro", "drop_samples", "nan_burst")


class FaultError(ValueError):
    """A fault request that cannot be carried out; the message says why and what is allowed."""


def parse_channels(text: str, channel_names: list[str]) -> tuple[str, ...]:
    """The channels of ``fault_nan_channels``: comma-separated names of the stream's channels.

    Args:
        text: e.g. ``"gauge_m1_a, gauge_m2_b"``; empty (or blanks): every channel.
        channel_names: the stream's channels.

    Returns:
        The named channels in the stream's order.

    Raises:
        FaultError: a name is not a channel of the stream (the message lists them).
    """
    names = [c.strip() for c in text.split(",") if c.strip()]
    if not names:
        return tuple(channel_names)
    unknown = [n for n in names if n not in channel_names]
    if unknown:
        raise FaultError(f"fault_nan_channels: {', '.join(unknown)} not a channel of bending/raw; "
                         f"channels: {', '.join(channel_names)} (empty = all)")
    return tuple(c for c in channel_names if c in names)


@dataclass(frozen=True)
class Fault:
    """One injected fault: ``kind`` over the sample indices ``first`` .. ``end - 1``."""

    kind: str
    first: int
    end: int
    channels: tuple[str, ...] = ()

    def describe(self, epoch_ns: int, dt_ns: int) -> str:
        """What happened, then ``key=value`` fields (sample range and sim-time stamps [ns])."""
        n = self.end - self.first
        start_ns, end_ns = epoch_ns + self.first * dt_ns, epoch_ns + self.end * dt_ns
        what = {"unplug_maestro": f"Maestro unplugged for {n * dt_ns / 1e9:g} s of sim time, then replugged",
                "drop_samples": f"{n} gauge samples dropped (a gap in first_sample_index)",
                "nan_burst": f"{n} gauge samples NaN on {', '.join(self.channels)}"}[self.kind]
        return (f"{what}; kind={self.kind} first_sample={self.first} end_sample={self.end} "
                f"start_ns={start_ns} end_ns={end_ns}")


class _Request:
    def __init__(self, kind: str, samples: int, channels: tuple[str, ...]):
        self.kind, self.samples, self.channels = kind, samples, channels
        self.done = threading.Event()
        self.fault: Fault | None = None
        self.error = ""
        self.cancelled = False    # the caller gave up waiting: never inject it later


class FaultInjector:
    """The faults requested of one simulated rig and their effect on its output.

    Args:
        channel_names: the gauge stream's channels.
        block_samples: samples per published block.
    """

    def __init__(self, channel_names: list[str], block_samples: int):
        self.channel_names = list(channel_names)
        self.block_samples = int(block_samples)
        self._requests: queue.SimpleQueue = queue.SimpleQueue()
        self._lock = threading.Lock()
        self.faults: list[Fault] = []          # every fault taken up, in order
        self._active: list[Fault] = []         # drop / NaN ranges not yet published past
        self.unplugged_until: int | None = None  # sample index of the replug while unplugged
        self.counts = {"unplugs": 0, "samples_dropped": 0, "nan_samples": 0}
        self.replug_error = ""                  # why the board could not be plugged back

    # -- requests (any thread) -------------------------------------------------------------------

    def request(self, kind: str, samples: int, channels: str = "", timeout: float = 2.0) -> Fault:
        """Ask the loop for one fault and wait until it has taken it up.

        Args:
            kind: one of KINDS.
            samples: its length in samples (the unplug's duration too).
            channels: ``nan_burst``: comma-separated channel names (empty = all).
            timeout: longest wait for the loop [s of wall time].

        Returns:
            The fault, with the sample range it covers.

        Raises:
            FaultError: unknown kind, a length < 1, an unknown channel, the board already
                unplugged, or the loop did not take the request up in time (stopped or stalled).
        """
        if kind not in KINDS:
            raise FaultError(f"unknown fault {kind!r}; faults: {', '.join(KINDS)}")
        if int(samples) < 1:
            raise FaultError(f"{kind}: needs at least 1 sample, got {samples}")
        req = _Request(kind, int(samples), parse_channels(channels, self.channel_names) if kind == "nan_burst" else ())
        self._requests.put(req)
        if not req.done.wait(timeout):
            with self._lock:
                req.cancelled = not req.done.is_set()
        if req.cancelled:
            raise FaultError(f"{kind}: the simulation loop did not take the request up within {timeout:g} s "
                             "(stopped? see the diagnostics)")
        if req.error:
            raise FaultError(req.error)
        return req.fault

    # -- the loop thread -------------------------------------------------------------------------

    def step(self, sample: int, next_block: int) -> list[str]:
        """Take up the pending requests and say what to do to the board before simulating ``sample``.

        Args:
            sample: the index of the next sample to be simulated.
            next_block: the first index of the next block not begun yet (where a gap starts).

        Returns:
            ``"unplug"`` / ``"replug"`` actions for the Maestro emulator, in order.
        """
        actions = []
        if self.unplugged_until is not None and sample >= self.unplugged_until:
            self.unplugged_until = None
            actions.append("replug")
        while True:
            try:
                req = self._requests.get_nowait()
            except queue.Empty:
                break
            with self._lock:
                if not req.cancelled:
                    actions += self._take_up(req, sample, next_block)
                req.done.set()
        return actions

    def _take_up(self, req: _Request, sample: int, next_block: int) -> list[str]:
        """One request becomes a fault at ``sample`` (a gap at ``next_block``); the board actions."""
        if req.kind == "unplug_maestro":
            if self.unplugged_until is not None:
                req.error = f"unplug_maestro: the Maestro is already unplugged until sample {self.unplugged_until}"
                return []
            req.fault = Fault(req.kind, sample, sample + req.samples)
            self.unplugged_until = req.fault.end
            self.counts["unplugs"] += 1
            self.faults.append(req.fault)
            return ["unplug"]
        first = next_block if req.kind == "drop_samples" else sample
        req.fault = Fault(req.kind, first, first + req.samples, req.channels)
        self._active.append(req.fault)
        self.faults.append(req.fault)
        return []

    def apply(self, first: int, data: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """One block's samples as published under the active faults.

        Args:
            first: the block's first sample index.
            data: its samples (n, channels); changed in place by a NaN burst.

        Returns:
            ``(first index, samples)`` of each run to publish: none when the whole block is
            dropped, two when a gap lies inside it.
        """
        n = data.shape[0]
        end = first + n
        keep = np.ones(n, bool)
        for f in self._active:
            lo, hi = max(f.first, first), min(f.end, end)
            if lo >= hi:
                continue
            if f.kind == "drop_samples":
                keep[lo - first:hi - first] = False
                self.counts["samples_dropped"] += hi - lo
            else:
                cols = [self.channel_names.index(c) for c in f.channels]
                data[lo - first:hi - first, cols] = np.nan
                self.counts["nan_samples"] += hi - lo
        self._active = [f for f in self._active if f.end > end]
        if keep.all():
            return [(first, data)]
        runs, k = [], 0
        while k < n:
            if not keep[k]:
                k += 1
                continue
            j = k
            while j < n and keep[j]:
                j += 1
            runs.append((first + k, data[k:j]))
            k = j
        return runs


__all__ = ["KINDS", "Fault", "FaultError", "FaultInjector", "parse_channels"]
