#!/usr/bin/env python3
"""Benchmark of inference_node: readout compute time and last-sample -> ComEstimate latency.

1. compute (in-process, s2l_inference.engine.InferenceEngine): features + readout +
   decode + confidence and out-of-distribution score of a calibrated summary readout on a
   12 ch x 3000 sample window, as reported in ComEstimate.compute_ms; target p99 < 1 ms.
2. end to end (two processes over DDS): the benchmark publishes a trial's SensorBlocks to the
   real inference_node executable. The target (p99 < 5 ms) is the issue's measure: arrival of
   the window's last sample at the node -> ComEstimate published, as the node itself measures it
   (reported on /diagnostics: latency_p50_ms / latency_p99_ms). For reference the benchmark also
   times the round trip from publishing the last block to receiving the ComEstimate (two DDS
   hops and this process's executor on top). Blocks before the last one
   are sent in a burst and the last one after a pause (DRAIN_S), so that the node is idle when
   it arrives, as on the rig. For scale, the same round trip is measured against a minimal
   rclpy echo node (no target): the floor set by DDS, rclpy and the machine's load.

Data: simulated bar trials (60 g at -3 / +3, MuJoCo rig), a summary readout trained on them.

    scripts/s2l-run python bench/bench_inference.py [--trials 200]
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

COMPUTE_TARGET_MS = 1.0
E2E_TARGET_MS = 5.0
BLOCK = 20
# Pause before the last block so that the node has dispatched the burst before it (the rig
# sends a block every 20 ms; a Python executor needs ~30-70 ms for a 150-block burst here).
DRAIN_S = 0.2


def percentile(values, q):
    return float(np.percentile(np.asarray(values), q))


def simulate(n_per_label: int):
    from s2l_drivers.sim.batch import BatchSimulator
    from s2l_drivers.sim.params import SimParams, TrialSpec

    p = SimParams.default("bending")
    with BatchSimulator(p, "bar") as sim:
        trials = sim.simulate([TrialSpec.make("bar", 60, lab) for lab in ["-3", "+3"] * n_per_label],
                              seed=5, sensors=("gauges",))
    return p, trials


def train(p, trials, path: Path) -> None:
    """A summary readout calibrated as s2l-train makes it (so the compute includes the
    confidence and the out-of-distribution score)."""
    from s2l_inference.core import Readout, Trial, WindowSpec, bar_scheme, leave_one_out

    data = [Trial(t.window_gauges(), 1000.0, p.gauge_channel_names(), sensing="bending",
                  label=t.spec.label) for t in trials]
    ro = Readout("summary").fit_labels(data, None, bar_scheme(), window=WindowSpec(3.0, 0.0))
    ro.calibrate(data, leave_one_out(data, None, bar_scheme()), level=0.8, false_alarm=0.2)
    ro.save(path)


class TrialStream:
    """SensorBlocks/TrialEvents of trial number `n`, made from a simulated trial's samples and
    re-indexed so that consecutive trials follow each other on one clock."""

    def __init__(self, p, trials):
        from s2l_common.blocks import pack
        from s2l_msgs.msg import SensorBlock, TrialEvent

        self.p, self.trials, self.pack = p, trials, pack
        self.SensorBlock, self.TrialEvent = SensorBlock, TrialEvent
        self.channels = p.gauge_channel_names()
        self.nstep = trials[0].nstep
        self.payload = [[pack(t.gauges[b:b + BLOCK]) for b in range(0, t.nstep, BLOCK)] for t in trials]

    def _stamp(self, header, sample):
        from s2l_common.contract import set_stamp

        set_stamp(header.stamp, self.p.epoch_ns + sample * 1_000_000)

    def messages(self, n: int):
        """(shake_end event, blocks, index of the block holding the window's last sample, label)."""
        tr = self.trials[n % len(self.trials)]
        start = n * self.nstep
        ev = self.TrialEvent(trial_id=f"bench-{n}", kind=1, container="bar", payload_mass_g=60.0)
        self._stamp(ev.header, start + tr.shake_end_step)
        blocks = []
        for k, data in enumerate(self.payload[n % len(self.trials)]):
            m = self.SensorBlock(channel_names=self.channels, sample_rate_hz=1000.0,
                                 first_sample_index=start + k * BLOCK, num_samples=BLOCK, unit="V")
            self._stamp(m.header, start + k * BLOCK)
            m.data = data
            blocks.append(m)
        last = (tr.window_start_step + 3000 - 1) // BLOCK
        return ev, blocks, last, tr.spec.label


def bench_compute(stream: TrialStream, model: Path, n: int):
    from s2l_inference.engine import InferenceEngine

    eng = InferenceEngine(candidates=("-3", "+3"))
    eng.load(str(model))
    compute, total, correct = [], [], 0
    for i in range(n):
        ev, blocks, last, label = stream.messages(i)
        eng.event(ev)
        for b in blocks[:last]:
            eng.add_block(b)
        t0 = time.perf_counter()
        (res,) = eng.add_block(blocks[last])
        total.append((time.perf_counter() - t0) * 1e3)
        for b in blocks[last + 1:]:
            eng.add_block(b)
        compute.append(res.compute_ms)
        correct += res.label == label
    return compute, total, correct


# The floor for any rclpy node on this machine at this moment: a process that answers the
# marked block with an empty ComEstimate at once (same topics, QoS and executor as the node).
ECHO_NODE = """
import rclpy
from s2l_common.topics import qos_profile
from s2l_msgs.msg import ComEstimate, SensorBlock
rclpy.init()
node = rclpy.create_node("bench_echo")
pub = node.create_publisher(ComEstimate, "/s2l/com/estimate", qos_profile("/s2l/com/estimate"))
def on_block(m):
    if m.header.frame_id == "last":
        pub.publish(ComEstimate(trial_id=f"bench-{m.first_sample_index}"))
node.create_subscription(SensorBlock, "/s2l/bending/raw", on_block, qos_profile("/s2l/bending/raw"))
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""


def bench_e2e(stream: TrialStream, model: Path, n: int, echo: bool = False):
    import rclpy
    from ament_index_python.packages import get_package_prefix

    from s2l_common.topics import qos_profile
    from s2l_msgs.msg import ComEstimate, SensorBlock, TrialEvent

    exe = os.path.join(get_package_prefix("s2l_inference"), "lib", "s2l_inference", "inference_node")
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 130))  # keep off other DDS users
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    cmd = ([sys.executable, "-c", ECHO_NODE] if echo else
           [exe, "--ros-args", "-p", f"readout:={model}", "-p", "candidates:=-3,+3", "--log-level", "warn"])
    proc = subprocess.Popen(cmd, env=env)
    rclpy.init()
    node = rclpy.create_node("bench_inference")
    received, node_stats = {}, {}
    from diagnostic_msgs.msg import DiagnosticArray

    def on_diag(msg):
        for st in msg.status:
            if st.name == "inference_node: readout":   # s2l_common.diagnostics.status_name
                node_stats.update({kv.key: kv.value for kv in st.values})
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos_profile("/diagnostics"))
    node.create_subscription(ComEstimate, "/s2l/com/estimate",
                             lambda m: received.setdefault(m.trial_id, (time.perf_counter(), m)),
                             qos_profile("/s2l/com/estimate"))
    blocks_pub = node.create_publisher(SensorBlock, "/s2l/bending/raw", qos_profile("/s2l/bending/raw"))
    events_pub = node.create_publisher(TrialEvent, "/s2l/trial/events", qos_profile("/s2l/trial/events"))

    def spin_until(pred, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end and not pred():
            rclpy.spin_once(node, timeout_sec=0.001)
        return pred()

    latencies, correct = [], 0
    try:
        if not spin_until(lambda: blocks_pub.get_subscription_count()
                          and (echo or events_pub.get_subscription_count())
                          and node.count_publishers("/s2l/com/estimate"), 30):
            raise RuntimeError(f"{'echo' if echo else 'inference_node'} not discovered within 30 s")
        for i in range(n):
            ev, blocks, last, label = stream.messages(i)
            if echo:  # the echo answers this block, named after the trial number
                blocks[last].header.frame_id = "last"
                blocks[last].first_sample_index = i
            events_pub.publish(ev)
            for b in blocks[:last]:
                blocks_pub.publish(b)
            # on the rig the last block comes 20 ms after the one before; give the node time to
            # drain the burst so that only the last block is measured
            spin_until(lambda: False, DRAIN_S)
            t0 = time.perf_counter()
            blocks_pub.publish(blocks[last])
            if not spin_until(lambda ev=ev: ev.trial_id in received, 5.0):
                raise RuntimeError(f"no ComEstimate for {ev.trial_id}")
            t1, est = received[ev.trial_id]
            latencies.append((t1 - t0) * 1e3)
            correct += echo or (est.status == "ok" and est.label == label)
            for b in blocks[last + 1:]:
                blocks_pub.publish(b)
        if not echo:   # the node's own measurement of the same n trials, from /diagnostics
            spin_until(lambda: int(node_stats.get("latency_n", 0)) >= n, 5.0)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        proc.send_signal(2)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
    return latencies, correct, node_stats


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=200, help="trials per measurement (default 200)")
    args = ap.parse_args(argv)
    p, trials = simulate(4)
    stream = TrialStream(p, trials)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        model = Path(tmp) / "bar60_summary.npz"
        train(p, trials, model)
        compute, total, ok_c = bench_compute(stream, model, args.trials)
        e2e, ok_e, node_stats = bench_e2e(stream, model, args.trials)
        floor, _, _ = bench_e2e(stream, model, max(args.trials // 2, 20), echo=True)
    rows.append(("compute: features + readout (12 ch x 3000, summary)", compute, COMPUTE_TARGET_MS))
    rows.append(("in-process: last block -> result (incl. checks)", total, None))
    # The measure: arrival of the window's last sample AT THE NODE -> ComEstimate
    # published, as the node measures it (/diagnostics); the round trip below adds two DDS hops
    # and this process's executor, and is shown for reference with its floor.
    node_row = tuple(float(node_stats.get(k, "nan")) for k in ("latency_p50_ms", "latency_p99_ms", "latency_max_ms"))
    rows.append(("node: last sample arrives -> ComEstimate published", node_row, E2E_TARGET_MS))
    rows.append(("round trip over DDS: last block published -> received", e2e, None))
    rows.append(("  floor: same round trip to an rclpy echo node", floor, None))
    print(f"inference_node benchmark: {args.trials} trials per row, python {sys.version.split()[0]}, "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"{'measurement':<58} {'p50 ms':>8} {'p99 ms':>8} {'max ms':>8}  {'target':>12}  result")
    print("-" * 110)
    failed = False
    for name, values, target in rows:
        if isinstance(values, tuple):      # already (p50, p99, max)
            p50, p99, mx = values
        else:
            p50, p99, mx = statistics.median(values), percentile(values, 99), max(values)
        if target is None:
            verdict, tgt = "", ""
        else:
            verdict = "PASS" if p99 < target else "FAIL"   # (NaN: no measurement -> FAIL)
            failed |= verdict == "FAIL"
            tgt = f"p99 < {target:g} ms"
        print(f"{name:<58} {p50:8.3f} {p99:8.3f} {mx:8.3f}  {tgt:>12}  {verdict}")
    labels_ok = ok_c == args.trials and ok_e == args.trials
    print(f"decoded labels correct: in-process {ok_c}/{args.trials}, over DDS {ok_e}/{args.trials}"
          f"  {'PASS' if labels_ok else 'FAIL'}")
    failed |= not labels_ok
    print("ALL PASS" if not failed else "FAIL")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
