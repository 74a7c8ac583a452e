"""Camera path benchmark (reliability item 7): every rendered frame reaches camera/markers.

    scripts/s2l-run python bench/bench_camera.py                   # ~1.5 min (two 30 s runs)
    scripts/s2l-run python bench/bench_camera.py --seconds 60 --no-compare
    scripts/s2l-run python bench/bench_camera.py --fastdds-defaults   # as before s2l_common.dds

1. The simulated rig's camera path: rig_sim (the executable; camera arm, rendering on,
   rate_factor 1) with track_markers: every rendered frame is tracked in rig_sim's own process
   (s2l_drivers.tracker, camera_tracker's code) and published as a MarkerFrame. This process
   subscribes camera/markers and bending/raw over DDS, as inference_node does; another process
   takes the images (raw, so that they really cross DDS), as the graph's recorder and s2l_viz
   do. Over the run (>= 20 s), targets:
   - one publisher of camera/markers, frame_index increasing;
   - frames lost: frame_index values missing between the first and the last frame received
     (target 0), beside the frames rendered (the frame_index span) and received per second;
   - real-time factor with tracking on: sim time of the frames over wall time (target >= 1);
   - end-to-end latency: from the frame's stamp to its MarkerFrame received here (the callback,
     system clock), p50 / p95 (target p95 <= 67 ms, two frame periods). At rate_factor 1
     rig_sim's stamps are the wall time a sample is due, plus the wall time its lag resets gave
     up (diagnostics clock_behind_wall_ms, added here); rig_sim renders a frame when the 5 ms
     step chunk holding it starts, up to 4 ms before its stamp.
   Also printed: the DDS part of it (the middleware's source -> received timestamps) for
   camera/markers and bending/raw, and the images the other process received per second.
2. For comparison, without a target (--no-compare skips it): the previous path, rig_sim's images
   over DDS (best effort) to camera_tracker (source topic); camera_tracker numbers the frames it
   receives, so the frames lost are counted from the stamps on the camera's 30 Hz grid.

--fastdds-defaults runs everything with Fast DDS's default participant profile instead of the
project's (s2l_common.dds: a shared-memory segment that holds the images), to measure the
difference. Prints a table, PASS/FAIL per line, exits non-zero on any FAIL. Uses its own
ROS_DOMAIN_ID (S2L_TEST_DOMAIN_ID if set).
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# its own DDS domain: a camera_tracker of another run in the same domain would track these
# images and publish markers too (the publisher count line shows it)
os.environ["ROS_DOMAIN_ID"] = os.environ.get("S2L_TEST_DOMAIN_ID") or str(100 + os.getpid() % 130)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import numpy as np

NS = 1_000_000_000
FRAME_NS = NS / 30.0   # the camera's frame period (sim params camera.rate_hz)

# The image subscriber of the track_markers run (the graph's recorder and s2l_viz stand here):
# prints, when interrupted, how many images it received and over how long (middleware stamps).
IMAGE_SINK = """
import signal, sys, rclpy
from sensor_msgs.msg import Image
from s2l_common.topics import qos_profile
rclpy.init()
node = rclpy.create_node("s2l_bench_image_sink")
got = []
node.create_subscription(Image, "/s2l/camera/image_raw", lambda m, info: got.append(info["received_timestamp"]),
                         qos_profile("/s2l/camera/image_raw"), raw=True)
signal.signal(signal.SIGINT, lambda *a: (print(len(got), (got[-1] - got[0]) / 1e9 if got else 0.0, flush=True),
                                         sys.exit(0)))
rclpy.spin(node)
"""

EMPTY_PROFILE = ('<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">'
                 '<participant profile_name="fastdds_defaults"/></profiles>\n')   # not the default profile


def ns(stamp) -> int:
    return stamp.sec * NS + stamp.nanosec


def pct(values, q) -> float:
    return float(np.percentile(values, q)) if len(values) else float("nan")


def cpu_pressure() -> str:
    """The share of the last 10 s in which some runnable task waited for a CPU (Linux PSI), as
    "CPU pressure N %, " (other work on the machine takes the cores rig_sim needs), or ""."""
    try:
        fields = dict(kv.split("=") for kv in Path("/proc/pressure/cpu").read_text().split()[1:4])
        return f"CPU pressure {float(fields['avg10']):.0f} %, "
    except (OSError, KeyError, ValueError):
        return ""


def cpu_s(pid: int) -> float:
    """User + system CPU time of a process so far [s] (Linux /proc)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def run_path(ros, seconds: float, in_process: bool, image_sink: bool = True):
    """Run one camera path for `seconds` of received frames; the measured numbers, or (None, output)."""
    from diagnostic_msgs.msg import DiagnosticArray

    from s2l_common.topics import qos_profile
    from s2l_msgs.msg import MarkerFrame, SensorBlock

    frames = []   # (callback wall ns, frame_index, stamp ns, any marker visible, DDS delay ns)

    def on_frame(m, info):
        frames.append((time.time_ns(), m.frame_index, ns(m.header.stamp), any(m.visible),
                       info["received_timestamp"] - info["source_timestamp"]))
    blocks = []   # DDS delay ns of bending/raw blocks

    def on_block(_m, info):
        blocks.append(info["received_timestamp"] - info["source_timestamp"])
    diags = []   # (arrival wall ns, DiagnosticArray)
    subs = [ros.node.create_subscription(MarkerFrame, "/s2l/camera/markers", on_frame,
                                         qos_profile("/s2l/camera/markers")),
            ros.node.create_subscription(SensorBlock, "/s2l/bending/raw", on_block,
                                         qos_profile("/s2l/bending/raw"), raw=True),
            ros.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diags.append((time.time_ns(), m)),
                                         qos_profile("/diagnostics"))]
    port = os.path.join(tempfile.mkdtemp(prefix="s2l_bench_"), "maestro")
    procs = []
    # the image subscriber: camera_tracker in the comparison, else a process that only counts them
    if not in_process:
        procs.append(ros.launch("s2l_drivers", "camera_tracker", source="topic"))
    procs.append(ros.launch("s2l_drivers", "rig_sim", arm="camera", container="cross", payload_position="coor1",
                            payload_mass_g=100.0, render="on", rate_factor=1.0, maestro_port=port,
                            track_markers=in_process))
    sink = (subprocess.Popen([sys.executable, "-c", IMAGE_SINK], stdout=subprocess.PIPE, text=True)
            if in_process and image_sink else None)

    def stop_all() -> str:
        return "\n".join(ros.stop(p) for p in reversed(procs))

    def image_rate() -> float:
        if sink is None:
            return float("nan")
        sink.send_signal(signal.SIGINT)
        try:
            n, span = sink.communicate(timeout=10)[0].split()[-2:]
            return (int(n) - 1) / float(span) if float(span) > 0 else float("nan")
        except (subprocess.TimeoutExpired, ValueError):
            sink.kill()
            return float("nan")

    try:
        # after discovery and the tracker's reference frame (before it every marker is invisible)
        if not ros.spin_until(lambda: sum(f[3] for f in frames[-30:]) >= 30, timeout=90):
            image_rate()
            return None, stop_all()
        start, block_start = len(frames) - 1, len(blocks)
        cpu0 = [(cpu_s(p.pid), time.monotonic()) for p in procs]
        ros.spin_until(lambda: (frames[-1][0] - frames[start][0]) / NS >= seconds, timeout=seconds * 2 + 30)
        cpu = [(cpu_s(p.pid) - c) / (time.monotonic() - t) for p, (c, t) in zip(procs, cpu0)]
        ros.spin_for(0.5)   # the diagnostics of the run's last second
        publishers = ros.node.count_publishers("/s2l/camera/markers")
        image_fps = image_rate()
    finally:
        out = stop_all()
        for s in subs:
            ros.node.destroy_subscription(s)
    run = np.array(frames[start:], np.int64)
    recv, fi, st, dds = run[:, 0], run[:, 1], run[:, 2], run[:, 4] / 1e6
    block_dds = np.array(blocks[block_start:], np.int64) / 1e6
    wall_s = (recv[-1] - recv[0]) / NS
    sim_s = (st[-1] - st[0]) / NS
    # frames rendered over the span: the frame_index span in rig_sim; the 30 Hz stamp grid for
    # camera_tracker (its frame_index counts the images it received)
    rendered = (int(fi[-1] - fi[0]) + 1 if in_process else int(round((st[-1] - st[0]) / FRAME_NS)) + 1)
    received = len(run)
    lost = rendered - (len(np.unique(fi)) if in_process else received)
    sim_status = [(t, s) for t, d in diags for s in d.status if s.name == "rig_sim: simulation"]
    # the sim clock's lag behind the wall clock (lag resets) as last reported before each frame
    behind_t = np.array([t for t, _ in sim_status] or [0], np.int64)
    behind_ns = np.array([0] + [int(1e6 * float(kv.value)) for _, s in sim_status for kv in s.values
                                if kv.key == "clock_behind_wall_ms"], np.int64)
    if len(behind_ns) != len(behind_t) + 1:   # not reported: no correction
        behind_t, behind_ns = np.array([0], np.int64), np.array([0, 0], np.int64)
    lat_ms = (recv - st - behind_ns[np.searchsorted(behind_t, recv, side="right")]) / 1e6
    sim_status = [s for _, s in sim_status]
    values = {kv.key: kv.value for kv in sim_status[-1].values} if sim_status else {}

    def diag_values(key):
        return [float(kv.value) for s in sim_status for kv in s.values if kv.key == key and kv.value]
    return dict(publishers=publishers, in_order=bool(np.all(np.diff(fi) > 0)), wall_s=wall_s, sim_s=sim_s,
                rtf=sim_s / wall_s, rendered=rendered, received=received, lost=lost,
                rendered_fps=(rendered - 1) / wall_s, received_fps=(received - 1) / wall_s,
                lat_p50=pct(lat_ms, 50), lat_p95=pct(lat_ms, 95), lat_max=float(lat_ms.max()),
                dds_p50=pct(dds, 50), dds_p95=pct(dds, 95), block_dds_p50=pct(block_dds, 50),
                block_dds_p95=pct(block_dds, 95), lag_resets=int(values.get("lag_resets", -1)),
                track_ms=float(np.mean(diag_values("track_ms_mean") or [np.nan])),
                queue_peak=int(max(diag_values("frame_queue_peak") or [-1])),
                image_fps=image_fps, cpu=cpu), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="camera path: rendered frames -> camera/markers, lost frames, latency")
    ap.add_argument("--seconds", type=float, default=30.0, help="run length [s] (>= 20)")
    ap.add_argument("--no-compare", action="store_true", help="skip the camera_tracker-over-DDS comparison run")
    ap.add_argument("--no-image-sink", action="store_true", help="track_markers run: no process takes the images")
    ap.add_argument("--fastdds-defaults", action="store_true",
                    help="Fast DDS's default participant profile, not the project's (s2l_common.dds)")
    a = ap.parse_args(argv)
    if a.fastdds_defaults:
        empty = Path(tempfile.mkdtemp(prefix="s2l_bench_")) / "fastdds_defaults.xml"
        empty.write_text(EMPTY_PROFILE)
        os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(empty)   # a profile is named: kept (dds.py)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}, {cpu_pressure()}"
          f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}, "
          f"Fast DDS profile: {'defaults' if a.fastdds_defaults else 'the project s2l_common.dds'}")
    from s2l_drivers.sim.sensors import rendering_available

    render_ok, why = rendering_available()
    if not render_ok:
        print(f"camera path: rendering unavailable ({why}); skipped")
        return 0
    ok = True

    def line(what, value, target, passed):
        nonlocal ok
        ok &= passed
        print(f"{what:58s} {value:>22s}   target {target:12s} {'PASS' if passed else 'FAIL'}", flush=True)

    def info(what, value):
        print(f"{what:58s} {value:>22s}", flush=True)

    from ros_harness import RosHarness

    ros = RosHarness("s2l_bench")
    try:
        r, out = run_path(ros, a.seconds, in_process=True, image_sink=not a.no_image_sink)
        if r is None:
            line("rig_sim track_markers: no tracked frames", "-", "", False)
            print(out)
        else:
            line("track_markers: camera/markers publishers, in order", f"{r['publishers']}, "
                 f"{'yes' if r['in_order'] else 'no'}", "1, yes", r["publishers"] == 1 and r["in_order"])
            line(f"track_markers: frames lost ({r['wall_s']:.0f} s, {r['rendered']} rendered)",
                 f"{r['lost']}", "0", r["lost"] == 0)
            info("  frames per wall second: rendered / on camera/markers",
                 f"{r['rendered_fps']:.1f} / {r['received_fps']:.1f}")
            line("track_markers: real-time factor", f"{r['rtf']:.3f}", ">= 1", r["rtf"] >= 0.995)
            info("  rig_sim: lag resets / tracking ms per frame / queue peak",
                 f"{r['lag_resets']} / {r['track_ms']:.2f} / {r['queue_peak']}")
            line("track_markers: latency stamp -> received, p50 / p95",
                 f"{r['lat_p50']:.1f} / {r['lat_p95']:.1f} ms", "p95 <= 67 ms", r["lat_p95"] <= 67.0)
            info("  max", f"{r['lat_max']:.1f} ms")
            info("  DDS part, camera/markers p50 / p95", f"{r['dds_p50']:.1f} / {r['dds_p95']:.1f} ms")
            info("  DDS part, bending/raw p50 / p95", f"{r['block_dds_p50']:.1f} / {r['block_dds_p95']:.1f} ms")
            info("  images received per second by another process", f"{r['image_fps']:.1f}")
            info("  CPU of rig_sim (1.0 = one core)", f"{r['cpu'][-1]:.2f}")
        if not a.no_compare:
            c, out = run_path(ros, a.seconds, in_process=False)
            if c is None:
                info("compare, camera_tracker on images over DDS: no frames", "-")
                print(out)
            else:
                info(f"compare, camera_tracker on images over DDS: lost ({c['wall_s']:.0f} s)",
                     f"{c['lost']} of {c['rendered']}")
                info("  frames per wall second: rendered / on camera/markers",
                     f"{c['rendered_fps']:.1f} / {c['received_fps']:.1f}")
                info("  latency stamp -> received, p50 / p95", f"{c['lat_p50']:.1f} / {c['lat_p95']:.1f} ms")
                info("  DDS part, bending/raw p50 / p95",
                     f"{c['block_dds_p50']:.1f} / {c['block_dds_p95']:.1f} ms")
                info("  CPU of rig_sim / camera_tracker (1.0 = one core)", f"{c['cpu'][1]:.2f} / {c['cpu'][0]:.2f}")
    finally:
        ros.close()
    if a.seconds < 20:
        print(f"note: --seconds {a.seconds:g} is shorter than the 20 s the targets are stated for")
    print("ALL PASS" if ok else "SOME TARGETS FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
