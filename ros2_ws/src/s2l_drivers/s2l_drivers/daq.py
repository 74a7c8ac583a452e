"""Continuous NI 9205 acquisition through nidaqmx, assembled into SensorBlock-sized blocks
(ROS-free). `daq_driver` (the node) publishes what `DaqAcquisition.next_block()` returns.

The `nidaqmx` Python package needs NI's NI-DAQmx driver at run time. Without it, creating a task
raises `DaqNotFoundError`, which `open()` turns into `DaqUnavailable` with a message that points
to the simulated rig. Tests replace `nidaqmx.Task` (only that) with a fake task object.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

TERMINAL_CONFIGS = ("RSE", "NRSE", "DIFF", "PSEUDO_DIFF", "DEFAULT")
# DAQmx error codes after which the task is restarted (the reader fell behind the device).
OVERFLOW_CODES = {-200279, -200361, -200284}  # samples no longer available, onboard memory overflow, timeout


class DaqUnavailable(RuntimeError):
    """NI-DAQmx (the driver) or the device is not there; the message says what to do."""


@dataclass(frozen=True)
class DaqConfig:
    device: str = "cDAQ1Mod1"
    channels: str = "ai0:11"
    terminal_config: str = "RSE"
    min_v: float = -10.0
    max_v: float = 10.0
    rate_hz: float = 1000.0
    block_samples: int = 20
    buffer_s: float = 2.0           # device buffer; the reader must keep up within this

    @property
    def physical_channels(self) -> str:
        return f"{self.device}/{self.channels}"

    def channel_names(self) -> list[str]:
        """ai0:11 -> ["ai0", ..., "ai11"]; a comma list is taken as given."""
        spec = self.channels
        if ":" in spec and "," not in spec:
            head, tail = spec.split(":")
            prefix = head.rstrip("0123456789")
            lo, hi = int(head[len(prefix):]), int(tail)
            step = 1 if hi >= lo else -1
            return [f"{prefix}{i}" for i in range(lo, hi + step, step)]
        return [c.strip().split("/")[-1] for c in spec.split(",")]


@dataclass
class Block:
    first_sample_index: int
    t0: float                  # acquisition time of the first sample [s, clock of `now`]
    data: np.ndarray           # (num_samples, C) float32, volts
    saturated: list            # channel names at the range limit in this block
    gap: int = 0               # samples lost just before this block (0 = continuous)


class DaqAcquisition:
    def __init__(self, config: DaqConfig, nidaqmx_module=None, now: Callable[[], float] = time.time,
                 log: Callable[[str], None] = print):
        self.config = config
        self.names = config.channel_names()
        self.now = now
        self.log = log
        self._nidaqmx = nidaqmx_module
        self._task = None
        self._index = 0             # next sample index
        self._t_anchor: tuple[int, float] | None = None  # (index, time) of a known sample
        self.restarts = 0
        self.samples_lost = 0

    def _module(self):
        if self._nidaqmx is None:
            try:
                import nidaqmx
            except ImportError as exc:
                raise DaqUnavailable(f"the nidaqmx Python package is missing ({exc}); "
                                     "run `make build` to install requirements") from None
            self._nidaqmx = nidaqmx
        return self._nidaqmx

    def open(self) -> None:
        ni = self._module()
        from nidaqmx.constants import AcquisitionType, TerminalConfiguration
        from nidaqmx.errors import DaqError, DaqNotFoundError

        c = self.config
        try:
            task = ni.Task()
        except DaqNotFoundError:
            raise DaqUnavailable(
                "NI-DAQmx is not installed on this machine, so the NI 9205 cannot be read. Install "
                "NI-DAQmx (ni.com) on the robot's computer, or run the simulated rig instead: "
                "`ros2 run s2l_drivers rig_sim` (or `make demo`).") from None
        try:
            task.ai_channels.add_ai_voltage_chan(
                c.physical_channels, terminal_config=getattr(TerminalConfiguration, c.terminal_config),
                min_val=c.min_v, max_val=c.max_v)
            task.timing.cfg_samp_clk_timing(c.rate_hz, sample_mode=AcquisitionType.CONTINUOUS,
                                            samps_per_chan=int(c.rate_hz * c.buffer_s))
            task.start()
        except DaqError as exc:
            task.close()
            raise DaqUnavailable(f"cannot start acquisition on {c.physical_channels}: {exc}") from None
        self._task = task
        self._t_anchor = None

    def close(self) -> None:
        if self._task is not None:
            try:
                self._task.stop()
            finally:
                self._task.close()
            self._task = None

    def _restart(self, reason: str) -> None:
        self.log(f"DAQ task restarted after: {reason}")
        self.close()
        self.open()
        self.restarts += 1

    def next_block(self) -> Block:
        """Blocks until `block_samples` samples per channel are read."""
        from nidaqmx.errors import DaqError

        c = self.config
        if self._task is None:
            self.open()
        gap = 0
        for attempt in range(3):
            try:
                raw = self._task.read(number_of_samples_per_channel=c.block_samples,
                                      timeout=max(1.0, 10 * c.block_samples / c.rate_hz))
                break
            except DaqError as exc:
                if exc.error_code not in OVERFLOW_CODES or attempt == 2:
                    raise
                t_fail = self.now()
                self._restart(f"{exc.error_code}: {str(exc).splitlines()[0]}")
                # Samples that the device acquired but we never read: estimated from the clock,
                # at least one, so that the gap is visible in first_sample_index.
                if self._t_anchor is not None:
                    idx, t = self._t_anchor
                    gap = max(1, int(round((t_fail - t) * c.rate_hz)) - (self._index - idx))
                else:
                    gap = max(1, int(round(c.block_samples)))
                self._index += gap
                self.samples_lost += gap
                self._t_anchor = None
        data = np.asarray(raw, dtype=np.float32)
        if data.ndim == 1:
            data = data[None, :]
        data = np.ascontiguousarray(data.T)           # (C, N) from nidaqmx -> sample-major (N, C)
        if data.shape != (c.block_samples, len(self.names)):
            raise ValueError(f"DAQ returned shape {data.shape}, expected ({c.block_samples}, {len(self.names)})")
        t_end = self.now()
        if self._t_anchor is None:
            # anchor: the last sample of this first block was acquired about now
            self._t_anchor = (self._index + c.block_samples - 1, t_end)
        idx, t = self._t_anchor
        t0 = t + (self._index - idx) / c.rate_hz
        limit = 0.999 * min(abs(c.min_v), abs(c.max_v))
        sat = [self.names[i] for i in np.flatnonzero(np.any(np.abs(data) >= limit, axis=0))]
        block = Block(self._index, t0, data, sat, gap)
        self._index += c.block_samples
        return block
