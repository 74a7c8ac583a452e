#!/usr/bin/env python3
"""Benchmark of the recorder (issue 6 item 3): no message lost at the full live rates, and the
data lost when the recorder is killed with SIGKILL.

    scripts/s2l-run python bench/bench_recorder.py                 # 60 s at live rates
    scripts/s2l-run python bench/bench_recorder.py --minutes 10    # the full soak
    scripts/s2l-run python bench/bench_recorder.py --images        # + 640x480 rgb8 frames at 30 Hz

1. the real `recorder` executable records this process's publishers over DDS at the live rates
   (bending 50 blocks/s of 20x12 float32, markers 30 Hz, servo state and commanded 50 Hz each, truth 10 Hz,
   diagnostics 1 Hz, images 30 Hz behind --images); published vs recorded per topic: PASS when
   nothing is lost;
2. SIGKILL loss window: the recorder is killed --kills times while bending blocks stream in;
   after `s2l-bag recover`, lost = kill time - send time of the last block in the bag: PASS < 1 s.

Prints a table per part; exits 1 if a target is missed.
"""
from __future__ import annotations

import argparse
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def recorder_cmd(bag: Path, *params: str) -> list[str]:
    from ament_index_python.packages import get_package_prefix

    exe = os.path.join(get_package_prefix("s2l_tasks"), "lib", "s2l_tasks", "recorder")
    return [exe, "--ros-args", "-p", f"bag_path:={bag}", *[x for p in params for x in ("-p", p)]]


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class LiveRig:
    """Publishers with the live graph's types, QoS and payload sizes."""

    def __init__(self, node, images: bool):
        import numpy as np
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        from sensor_msgs.msg import Image, JointState

        from s2l_common.blocks import pack
        from s2l_common.topics import qos_profile
        from s2l_msgs.msg import MarkerFrame, SensorBlock, SimTruth

        block = SensorBlock(channel_names=[f"gauge_m{m}_{s}" for m in range(1, 5) for s in "abc"],
                            sample_rate_hz=1000.0, num_samples=20, unit="V")
        block.data = pack(np.random.default_rng(0).normal(size=(20, 12)).astype(np.float32))
        markers = MarkerFrame(marker_ids=[f"m{i:02d}" for i in range(19)], xy=[1.0] * 38, visible=[True] * 19)
        servo = JointState(name=["shake", "bend_left", "bend_right", "gripper"], position=[0.1] * 4)
        truth = SimTruth(container="bar", payload_mass_g=60.0, label="+3")
        diag = DiagnosticArray(status=[DiagnosticStatus(name="bench", hardware_id="bench", message="ok")])
        streams = [("/s2l/bending/raw", block, 50.0), ("/s2l/camera/markers", markers, 30.0),
                   ("/s2l/servo/state", servo, 50.0), ("/s2l/servo/commanded", servo, 50.0),
                   ("/s2l/sim/truth", truth, 10.0),
                   ("/diagnostics", diag, 1.0)]
        if images:
            img = Image(height=480, width=640, encoding="rgb8", step=640 * 3)
            img.data = bytes(640 * 480 * 3)
            streams.append(("/s2l/camera/image_raw", img, 30.0))
        self.streams = [(topic, msg, 1.0 / hz, node.create_publisher(type(msg), topic, qos_profile(topic)))
                        for topic, msg, hz in streams]
        self.sent = {topic: 0 for topic, *_ in self.streams}
        self.node = node

    def wait_matched(self, timeout=30.0) -> None:
        deadline = time.monotonic() + timeout
        while not all(pub.get_subscription_count() > 0 for *_, pub in self.streams):
            if time.monotonic() > deadline:
                raise SystemExit("recorder did not match the publishers")
            time.sleep(0.05)

    def run(self, seconds: float, on_publish=None) -> None:
        t0 = time.monotonic()
        due = {topic: t0 for topic, *_ in self.streams}
        while True:
            now = time.monotonic()
            if now - t0 >= seconds:
                return
            for topic, msg, period, pub in self.streams:
                if now >= due[topic]:
                    msg.header.stamp = self.node.get_clock().now().to_msg()
                    if hasattr(msg, "first_sample_index"):
                        msg.first_sample_index = 20 * self.sent[topic]
                    pub.publish(msg)
                    self.sent[topic] += 1
                    due[topic] += period
                    if on_publish is not None:
                        on_publish(topic, self.sent[topic] - 1)
            time.sleep(max(0.0, min(due.values()) - time.monotonic()))

    def wait_acked(self) -> None:
        from rclpy.duration import Duration

        for *_, pub in self.streams:
            pub.wait_for_all_acked(Duration(seconds=10))


def recorded_counts(bag: Path) -> dict[str, int]:
    from s2l_common.bags import bag_summary

    return {name: t.count for name, t in bag_summary(bag).topics.items()}


def recorder_peak_queue(bag: Path) -> int:
    from s2l_common.bags import read_messages

    peak = 0
    for _, _, _, msg in read_messages(bag, ["/diagnostics"]):
        for s in msg.status:
            if s.name == "s2l/recorder":
                values = {kv.key: kv.value for kv in s.values}
                peak = max(peak, int(values.get("queued", 0)))
    return peak


def soak(node, seconds: float, images: bool, work: Path) -> bool:
    bag = work / "soak"
    rig = LiveRig(node, images)
    proc = subprocess.Popen(recorder_cmd(bag, "max_bag_duration_s:=60.0"), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        rig.wait_matched()
        cpu0, t0 = cpu_seconds(proc.pid), time.monotonic()
        rig.run(seconds)
        rig.wait_acked()
        cpu = (cpu_seconds(proc.pid) - cpu0) / (time.monotonic() - t0)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=120)
    counts = recorded_counts(bag)
    from s2l_common.bags import read_messages

    bench_diagnostics = sum(1 for _, _, _, m in read_messages(bag, ["/diagnostics"])
                            if any(st.name == "bench" for st in m.status))
    size_mb = sum(p.stat().st_size for p in bag.glob("*.mcap")) / 1e6
    files = len(list(bag.glob("*.mcap")))
    print(f"\n1. live rates for {seconds:.0f} s -> {files} file(s), {size_mb:.1f} MB; recorder CPU "
          f"{100 * cpu:.0f} % of one core; peak writer queue {recorder_peak_queue(bag)} messages")
    print(f"{'topic':<26} {'published':>10} {'recorded':>10} {'lost':>6}")
    ok = True
    for topic, n in rig.sent.items():
        got = counts.get(topic, 0)
        if topic == "/diagnostics":  # the recorder's own status is recorded too: count ours
            got = bench_diagnostics
        lost = n - got
        ok &= lost == 0
        print(f"{topic:<26} {n:>10} {got:>10} {lost:>6}")
    print(f"{'PASS' if ok else 'FAIL'}  no message lost at the live rates")
    shutil.rmtree(bag, ignore_errors=True)
    return ok


def kill_window(node, kills: int, work: Path) -> bool:
    from s2l_common.bags import read_messages
    from s2l_common.topics import qos_profile
    from s2l_msgs.msg import SensorBlock

    recover = [os.path.join(os.path.dirname(recorder_cmd(work, "x")[0]), "s2l-bag"), "recover"]
    pub = node.create_publisher(SensorBlock, "/s2l/bending/raw", qos_profile("/s2l/bending/raw"))
    print(f"\n2. SIGKILL while recording 50 blocks/s (flush_period_s 0.25), {kills} kills")
    print(f"{'kill':>4} {'sent':>6} {'in bag':>7} {'lost [s]':>9}")
    worst, ok = 0.0, True
    rng = random.Random(1)
    for i in range(kills):
        bag = work / f"kill{i}"
        stale = pub.get_subscription_count()  # a killed recorder stays matched until its lease ends
        proc = subprocess.Popen(recorder_cmd(bag), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        while pub.get_subscription_count() <= stale:
            time.sleep(0.05)
        sent_at: list[float] = []
        t_kill = time.monotonic() + 2.0 + rng.random() * 2.0
        k = 0
        while time.monotonic() < t_kill:
            pub.publish(SensorBlock(channel_names=["a"], num_samples=1, first_sample_index=k, data=[0.0]))
            sent_at.append(time.monotonic())
            k += 1
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        proc.wait()
        r = subprocess.run([*recover, str(bag)], capture_output=True, text=True)
        if r.returncode != 0:
            print(f"FAIL  s2l-bag recover: {r.stderr}")
            return False
        recovered = bag.with_name(bag.name + ".recovered")   # s2l-bag recover's new bag
        got = [m.first_sample_index for _, _, _, m in read_messages(recovered, ["/s2l/bending/raw"])]
        complete = got == list(range(len(got)))  # from the first block on, no holes
        lost = killed - sent_at[got[-1]] if got else killed - sent_at[0]
        ok &= complete
        worst = max(worst, lost)
        print(f"{i:>4} {k:>6} {len(got):>7} {lost:>9.3f}")
        shutil.rmtree(bag, ignore_errors=True)
        shutil.rmtree(recovered, ignore_errors=True)
    ok &= worst < 1.0
    print(f"{'PASS' if ok else 'FAIL'}  SIGKILL loses < 1 s (worst {worst:.3f} s), "
          "recovered bags complete up to the break")
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=1.0, help="soak length (default 1 minute)")
    ap.add_argument("--images", action="store_true", help="also publish 640x480 rgb8 images at 30 Hz")
    ap.add_argument("--kills", type=int, default=5)
    a = ap.parse_args(argv)
    import rclpy

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if "ROS_DOMAIN_ID" not in os.environ:  # private domain: never record someone else's graph
        os.environ["ROS_DOMAIN_ID"] = str(100 + os.getpid() % 130)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}, "
          f"ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}")
    from s2l_common.dds import use_project_profile

    use_project_profile()   # this process stands in for rig_sim, whose images fit its shared memory
    rclpy.init()
    node = rclpy.create_node("bench_recorder")
    work = Path(tempfile.mkdtemp(prefix="bench_recorder_"))
    try:
        ok = soak(node, a.minutes * 60.0, a.images, work)
        ok &= kill_window(node, a.kills, work)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        shutil.rmtree(work, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
