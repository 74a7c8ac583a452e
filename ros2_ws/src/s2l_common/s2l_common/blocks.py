"""SensorBlock data <-> numpy, without per-element Python loops.

`float32[] data` is sample-major: data[s * C + c]. rclpy represents it as array.array('f').
"""
from __future__ import annotations

import array

import numpy as np


def pack(samples: np.ndarray) -> array.array:
    """(num_samples, C) -> the message's array.array('f') (sample-major)."""
    out = array.array("f")
    out.frombytes(np.ascontiguousarray(samples, dtype=np.float32).tobytes())
    return out


def unpack(msg) -> np.ndarray:
    """A SensorBlock's data as a (num_samples, C) float32 array; ValueError if inconsistent."""
    channels = len(msg.channel_names)
    data = np.frombuffer(msg.data, dtype=np.float32) if isinstance(msg.data, array.array) \
        else np.asarray(msg.data, dtype=np.float32)
    if channels == 0 or data.size != msg.num_samples * channels:
        raise ValueError(f"SensorBlock has {data.size} values for {msg.num_samples} samples x "
                         f"{channels} channels")
    return data.reshape(msg.num_samples, channels)
