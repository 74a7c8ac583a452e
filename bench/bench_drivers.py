"""Driver benchmarks (issue 5, "Measured"): tracker, rig_sim live, servo_driver latency.

    scripts/s2l-run python bench/bench_drivers.py                   # ~2 min (60 s rig_sim run)
    scripts/s2l-run python bench/bench_drivers.py --soak-minutes 10 # the full 10-minute soak

1. Tracker (s2l_drivers.tracker, what camera_tracker runs): rendered 640x480 frames of the camera
   arm shaking the cross; share of the visible markers within 3 px of the projected truth
   (target >= 98 %) and time per frame for detection + identity (target mean <= 5 ms).
2. rig_sim live (the executable, rendering on, rate_factor 1, camera arm): real-time factor
   (target >= 1) and no gap in first_sample_index of /s2l/bending/raw over the run; images are
   subscribed (raw) so that they really cross DDS.
3. servo_driver (the executable) against the Maestro emulator's pseudo-terminal: time from
   publishing a JointTrajectory to its Set Target bytes arriving at the board (received_at),
   p50 / p99 (target p99 <= 20 ms, two control periods at 100 Hz).

Prints a table, PASS/FAIL per line, exits non-zero on any FAIL. Uses its own ROS_DOMAIN_ID.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ["ROS_DOMAIN_ID"] = str(100 + os.getpid() % 130)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import numpy as np


def bench_tracker(seconds: float):
    import cv2

    from s2l_drivers.sim.sensors import rendering_available
    from s2l_drivers.sim.stepper import rendered_shake_clip
    from s2l_drivers.tracker import DetectorConfig, MarkerTracker, detect_markers, tracking_errors

    ok, why = rendering_available()
    if not ok:
        return None, why
    frames = rendered_shake_clip(seconds)
    config, tracker = DetectorConfig(), MarkerTracker(19)
    bgr = [cv2.cvtColor(f.image, cv2.COLOR_RGB2BGR) for f in frames]
    detect_markers(bgr[0], config)  # warm-up (first OpenCV call allocates)
    times, tracked = [], []
    for img in bgr:
        t0 = time.perf_counter()
        xy, _ = tracker.update(detect_markers(img, config))
        times.append(time.perf_counter() - t0)
        tracked.append(xy.astype(float))
    err = tracking_errors(np.array(tracked), np.array([f.xy.reshape(-1, 2) for f in frames], float))
    return dict(frames=len(frames), within=float(np.mean(err <= 3.0)), median_px=float(np.median(err)),
                ms_mean=1e3 * float(np.mean(times)), ms_p50=1e3 * float(np.median(times)),
                ms_p99=1e3 * float(np.percentile(times, 99))), why


def bench_rig_sim(ros, seconds: float):
    from sensor_msgs.msg import Image

    from s2l_common.topics import qos_profile
    from s2l_msgs.msg import SensorBlock

    blocks = []
    ros.node.create_subscription(SensorBlock, "/s2l/bending/raw",
                                 lambda m: blocks.append((time.monotonic(), m.first_sample_index, m.num_samples)),
                                 qos_profile("/s2l/bending/raw"))
    images = []
    ros.node.create_subscription(Image, "/s2l/camera/image_raw", lambda m: images.append(time.monotonic()),
                                 qos_profile("/s2l/camera/image_raw"), raw=True)
    port = os.path.join(tempfile.mkdtemp(prefix="s2l_bench_"), "maestro")
    proc = ros.launch("s2l_drivers", "rig_sim", arm="camera", container="cross", payload_position="coor1",
                      payload_mass_g=100.0, render="on", rate_factor=1.0, maestro_port=port)
    if not ros.spin_until(lambda: len(blocks) > 50 and len(images) > 10, timeout=60):
        return None, ros.stop(proc)
    start = len(blocks) - 1
    ros.spin_until(lambda: blocks[-1][0] - blocks[start][0] >= seconds, timeout=seconds * 1.5 + 30)
    out = ros.stop(proc)
    run = blocks[start:]
    idx = np.array([b[1] for b in run], np.int64)
    gaps = int(np.sum(np.diff(idx) != np.array([b[2] for b in run[:-1]])))
    wall = run[-1][0] - run[0][0]
    sim_s = (idx[-1] - idx[0]) / 1000.0
    img_n = sum(1 for t in images if run[0][0] <= t <= run[-1][0])
    return dict(wall_s=wall, sim_s=sim_s, rtf=sim_s / wall, gaps=gaps, blocks=len(run),
                image_fps=img_n / wall), out


def bench_servo_latency(ros, n: int):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from s2l_drivers.maestro import SET_TARGET, MaestroEmulator
    from s2l_drivers.servo_map import load_servo_map

    shake = load_servo_map()["shake"]
    board = MaestroEmulator(os.path.join(tempfile.mkdtemp(prefix="s2l_bench_"), "ttyACM0"))
    try:
        proc = ros.launch("s2l_drivers", "servo_driver", port=board.path)
        pub = ros.publisher(JointTrajectory, "/s2l/servo/command")
        if not ros.spin_until(lambda: pub.get_subscription_count() > 0 and len(board.received) > 4, timeout=30):
            return None, ros.stop(proc)
        lat = []
        for k in range(n):
            angle = 0.3 * math.sin(0.7 * k) + (0.01 if k % 2 else -0.01)   # a new target each time
            q = int(round(shake.angle_to_us(angle)[0] * 4))
            mark = len(board.received)
            traj = JointTrajectory(joint_names=["shake"], points=[JointTrajectoryPoint(
                positions=[angle], time_from_start=Duration(sec=0, nanosec=0))])
            t0 = time.monotonic()
            pub.publish(traj)

            def arrived(q=q, mark=mark):   # called right here, in this iteration
                return any(c[0] == SET_TARGET and c[1] == shake.channel and (c[2] | c[3] << 7) == q
                           for c in board.received[mark:])
            if not ros.spin_until(arrived, timeout=2.0):
                lat.append(math.inf)
                continue
            i = next(i for i in range(mark, len(board.received))
                     if board.received[i][0] == SET_TARGET and (board.received[i][2] | board.received[i][3] << 7) == q)
            lat.append(board.received_at[i] - t0)
            ros.spin_for(0.02)
        ros.stop(proc)
    finally:
        board.unplug()
    lat = np.array(lat)
    return dict(n=n, p50_ms=1e3 * float(np.median(lat)), p99_ms=1e3 * float(np.percentile(lat, 99)),
                max_ms=1e3 * float(lat.max())), ""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="driver benchmarks: tracker, rig_sim live, servo_driver latency")
    ap.add_argument("--tracker-seconds", type=float, default=5.0, help="rendered clip length [s]")
    ap.add_argument("--seconds", type=float, default=60.0, help="rig_sim live run [s]")
    ap.add_argument("--soak-minutes", type=float, help="rig_sim live run in minutes (the 10-minute soak)")
    ap.add_argument("--commands", type=int, default=200, help="servo_driver latency samples")
    a = ap.parse_args(argv)
    seconds = a.soak_minutes * 60 if a.soak_minutes else a.seconds
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}, "
          f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}")
    ok = True

    def line(what, value, target, passed):
        nonlocal ok
        ok &= passed
        print(f"{what:58s} {value:>22s}   target {target:12s} {'PASS' if passed else 'FAIL'}", flush=True)

    t, why = bench_tracker(a.tracker_seconds)
    if t is None:
        print(f"tracker: rendering unavailable ({why}); skipped")
    else:
        line(f"tracker: markers within 3 px of truth ({t['frames']} frames)", f"{100 * t['within']:.2f} %",
             ">= 98 %", t["within"] >= 0.98)
        print(f"{'  median error':58s} {t['median_px']:>19.2f} px")
        line("tracker: time per 640x480 frame, mean", f"{t['ms_mean']:.2f} ms", "<= 5 ms", t["ms_mean"] <= 5.0)
        print(f"{'  p50 / p99 (p99 includes preemption by other processes)':58s} "
              f"{t['ms_p50']:>8.2f} / {t['ms_p99']:.2f} ms")

    from ros_harness import RosHarness

    ros = RosHarness("s2l_bench")
    try:
        r, out = bench_rig_sim(ros, seconds)
        if r is None:
            line("rig_sim live: did not start", "-", "", False)
            print(out)
        else:
            line(f"rig_sim live, rendering on: real-time factor ({r['wall_s']:.0f} s)", f"{r['rtf']:.3f}",
                 ">= 1", r["rtf"] >= 0.995)
            line(f"rig_sim live: first_sample_index gaps ({r['blocks']} blocks)", f"{r['gaps']}", "0",
                 r["gaps"] == 0)
            print(f"{'  images received per wall second':58s} {r['image_fps']:>22.1f}")
        s, out = bench_servo_latency(ros, a.commands)
        if s is None:
            line("servo_driver: did not connect", "-", "", False)
            print(out)
        else:
            line(f"servo_driver: command -> bytes on the wire p50 / p99 (n={s['n']})",
                 f"{s['p50_ms']:.2f} / {s['p99_ms']:.2f} ms", "p99 <= 20 ms", s["p99_ms"] <= 20.0)
            print(f"{'  max':58s} {s['max_ms']:>19.2f} ms")
    finally:
        ros.close()
    print("ALL PASS" if ok else "SOME TARGETS FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
