"""The project's one fake: an object standing in for `nidaqmx.Task` (no NI driver can exist
here). It mimics only the Task API that s2l_drivers.daq calls, produces a known ramp signal, and
can be told to overflow like a real device whose reader fell behind. Everything above it —
constants, error classes, block assembly, the node — is the real code.
"""
from __future__ import annotations

import time
import types

import numpy as np
from nidaqmx.errors import DaqReadError


class FakeTask:
    instances: list[FakeTask] = []

    def __init__(self):
        self.channels = None
        self.rate = None
        self.started = self.closed = False
        self.read_count = 0
        self.sample = 0             # device-side sample counter since start
        self.overflow_on_read: set[int] = set()   # read numbers that raise -200279
        self.value_fn = lambda s, c: (s % 1000) * 0.001 + c   # volts
        self.ai_channels = types.SimpleNamespace(add_ai_voltage_chan=self._add_chan)
        self.timing = types.SimpleNamespace(cfg_samp_clk_timing=self._timing)
        FakeTask.instances.append(self)

    def _add_chan(self, physical_channel, terminal_config=None, min_val=-10.0, max_val=10.0):
        self.channels = physical_channel
        self.terminal_config, self.min_val, self.max_val = terminal_config, min_val, max_val
        head, tail = physical_channel.split("/")[1].split(":")
        self.n_channels = int(tail) - int(head[2:]) + 1

    def _timing(self, rate, sample_mode=None, samps_per_chan=None):
        self.rate, self.sample_mode, self.buffer = rate, sample_mode, samps_per_chan

    def start(self):
        self.started = True

    def stop(self):
        self.started = False

    def close(self):
        self.closed = True

    def read(self, number_of_samples_per_channel=1, timeout=10.0):
        assert self.started, "read before start"
        self.read_count += 1
        if self.read_count in self.overflow_on_read:
            self.sample += 5 * number_of_samples_per_channel   # the device ran on
            raise DaqReadError("The application is not able to keep up with the hardware acquisition.\n"
                               "Attempted to read samples that are no longer available.", -200279, 0)
        time.sleep(number_of_samples_per_channel / self.rate)   # a device delivers in real time
        s = np.arange(self.sample, self.sample + number_of_samples_per_channel)
        self.sample += number_of_samples_per_channel
        return [[self.value_fn(int(k), c) for k in s] for c in range(self.n_channels)]  # (C, N) lists


def fake_module(configure=None):
    """A stand-in for the nidaqmx module whose Task() is a FakeTask (configured per new task)."""
    def task():
        t = FakeTask()
        if configure:
            configure(t, len(FakeTask.instances) - 1)
        return t
    return types.SimpleNamespace(Task=task)
