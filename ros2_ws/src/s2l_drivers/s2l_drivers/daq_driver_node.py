"""daq_driver: NI 9205 (cDAQ-9178) bending gauges -> bending/raw SensorBlocks (/s2l/bending/raw).

Continuous acquisition at `rate_hz`, published in blocks of `block_samples` with a continuous
`first_sample_index`; a buffer overflow restarts the task and shows as an index gap plus a
diagnostic. Without NI-DAQmx installed it stops with a message pointing to the simulated rig.

    ros2 run s2l_drivers daq_driver --ros-args -p device:=cDAQ1Mod1 -p channels:=ai0:11
"""
from __future__ import annotations

import threading

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from s2l_common.blocks import pack
from s2l_common.contract import NS_PER_S, set_stamp
from s2l_common.diagnostics import RateMeter, diagnostic_array, diagnostic_status, status_name
from s2l_common.node_main import StartupError, run_node
from s2l_common.params import Param, ParameterError, ParamSchema
from s2l_common.topics import DIAGNOSTICS, qos_profile, topic
from s2l_msgs.msg import SensorBlock

from .daq import TERMINAL_CONFIGS, DaqAcquisition, DaqConfig, DaqUnavailable


def _channels_ok(spec: str):
    try:
        names = DaqConfig(channels=spec).channel_names()
    except ValueError:
        return "use a range like ai0:11 or a list like ai0,ai1"
    return None if names else "no channels"


PARAMS = ParamSchema(
    Param("device", "cDAQ1Mod1", "NI-DAQmx device name of the NI 9205 module", read_only=True),
    Param("channels", "ai0:11", "analog input channels (range ai0:11 or list ai0,ai3)", read_only=True,
          check=_channels_ok),
    Param("terminal_config", "RSE", "input terminal configuration", choices=TERMINAL_CONFIGS, read_only=True),
    Param("min_v", -10.0, "lower end of the input range [V]", min=-10.0, max=10.0, read_only=True),
    Param("max_v", 10.0, "upper end of the input range [V]", min=-10.0, max=10.0, read_only=True),
    Param("rate_hz", 1000.0, "sample rate per channel [Hz]", min=1.0, max=20000.0, read_only=True),
    Param("block_samples", 20, "samples per SensorBlock message", min=1, max=10000, read_only=True),
    Param("frame_id", topic("bending/raw").frame_id, "header.frame_id of the blocks: the frame the "
          "gauges are mounted in", read_only=True),
)


class DaqDriver(Node):
    def __init__(self, nidaqmx_module=None, **node_kwargs):
        super().__init__("daq_driver", **node_kwargs)
        self.p = PARAMS.declare(self)
        if self.p.min_v >= self.p.max_v:
            raise ParameterError(f"parameter 'min_v' ({self.p.min_v}) must be below 'max_v' ({self.p.max_v})")
        config = DaqConfig(self.p.device, self.p.channels, self.p.terminal_config, self.p.min_v,
                           self.p.max_v, self.p.rate_hz, self.p.block_samples)
        wall = lambda: self.get_clock().now().nanoseconds * 1e-9  # noqa: E731
        self.daq = DaqAcquisition(config, nidaqmx_module, now=wall, log=self.get_logger().warning)
        try:
            self.daq.open()
        except DaqUnavailable as exc:
            raise StartupError(str(exc)) from None
        self.pub = self.create_publisher(SensorBlock, "bending/raw", qos_profile("bending/raw"))
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS.name, qos_profile(DIAGNOSTICS.name))
        self.rate = RateMeter(wall)
        self.saturated: set[str] = set()
        self.error = ""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._acquire, name="daq", daemon=True)
        self._thread.start()
        self.create_timer(1.0, self.on_diagnostics)
        self.get_logger().info(f"acquiring {config.physical_channels} at {config.rate_hz:g} Hz")

    def _acquire(self) -> None:
        names = self.daq.names
        while not self._stop.is_set():
            try:
                block = self.daq.next_block()
            except Exception as exc:
                self.error = f"{type(exc).__name__}: {exc}"
                self.get_logger().error(f"DAQ read failed: {self.error}", throttle_duration_sec=5.0)
                self.daq.close()
                self._stop.wait(1.0)
                continue
            self.error = ""
            msg = SensorBlock(channel_names=names, sample_rate_hz=self.p.rate_hz,
                              first_sample_index=block.first_sample_index,
                              num_samples=block.data.shape[0], unit="V")
            msg.header.frame_id = self.p.frame_id
            set_stamp(msg.header.stamp, round(block.t0 * NS_PER_S))
            msg.data = pack(block.data)
            self.pub.publish(msg)
            self.rate.tick()
            self.saturated.update(block.saturated)

    def on_diagnostics(self) -> None:
        sat, self.saturated = sorted(self.saturated), set()
        level = "error" if self.error else ("warn" if sat or self.daq.restarts else "ok")
        message = self.error or ("saturated: " + ", ".join(sat) if sat else "acquiring")
        self.diag_pub.publish(diagnostic_array(self, diagnostic_status(
            status_name(self, "acquisition"), self.p.device, level, message,
            {"block_rate_hz": f"{self.rate.rate():.1f}", "restarts": self.daq.restarts,
             "samples_lost": self.daq.samples_lost, "saturated_channels": ",".join(sat)})))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.daq.close()


def main(args=None):
    return run_node(DaqDriver, args)


if __name__ == "__main__":
    raise SystemExit(main())
