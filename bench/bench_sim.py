#!/usr/bin/env python3
"""Benchmark of the simulated rig (issue 4 targets).

    python bench/bench_sim.py [--trials 200]

1. batch generation of gauge + marker data with mujoco.rollout (3.3 s trials, each simulated from
   its grasp: + the lift and the ~1 s to the shake): >= 100 trials/s (issue 10, item 5)
2. the step-wise API without rendering: >= 5x faster than real time
3. offscreen rendering at 640x480: >= 30 frames/s (or "rendering unavailable")

Prints PASS/FAIL per target; exits 1 if any target fails.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

# the simulator and the labels it uses, from the source tree
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "ros2_ws" / "src" / "s2l_drivers"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "ros2_ws" / "src" / "s2l_common"))

from s2l_common.labels import CROSS_LABELS
from s2l_drivers.sim.batch import BatchSimulator
from s2l_drivers.sim.params import SimParams, TrialSpec
from s2l_drivers.sim.sensors import rendering_available
from s2l_drivers.sim.stepper import RigSim

BATCH_TARGET = 100   #: trials/s on this project's 2-core reference machine


def bench_batch(n: int, threads: int | None, p: SimParams | None = None) -> tuple[float, float]:
    """(trials/s wall clock, CPU seconds per trial over all threads) of rig ``p`` (default: the
    calibrated bending rig)."""
    p = p or SimParams.default("bending")
    specs = [TrialSpec.make("cross", 40, CROSS_LABELS[i % 4]) for i in range(n)]
    with BatchSimulator(p, "cross", nthread=threads) as sim:
        sim.simulate(specs[:8], seed=0)  # warm-up (thread pool, caches)
        t0, c0 = time.perf_counter(), time.process_time()
        tr = sim.simulate(specs, seed=1)
        dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    assert tr[0].gauges is not None and tr[0].markers_xy is not None
    assert abs(p.timing.trial_s - 3.3) < 1e-9
    return n / dt, cpu / n


def bench_stepper(seconds: float) -> float:
    sim = RigSim(SimParams.default("bending"), "bar", seed=0)
    sim.set_object(60, "+3")
    sim.set_targets(gripper=sim.gripper_closed)
    sim.step(200)
    n = int(seconds * 1000)
    t0 = time.perf_counter()
    sim.start_impulse()
    for _ in range(n // 20):  # the live node advances one 20-sample block at a time
        sim.step(20)
    return (n / 1000.0) / (time.perf_counter() - t0)


def bench_render(frames: int) -> tuple[float | None, str]:
    ok, why = rendering_available()
    if not ok:
        return None, why
    sim = RigSim(SimParams.default("camera"), "cross", seed=0)
    sim.step(1)
    sim.render()  # context + first frame
    t0 = time.perf_counter()
    for _ in range(frames):
        sim.step(33)
        img = sim.render()
    fps = frames / (time.perf_counter() - t0 - 0.0)
    sim.close()
    assert img.shape == (480, 640, 3)
    return fps, why


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--stepper-seconds", type=float, default=10.0)
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--set", nargs="+", default=[], metavar="NAME=VALUE", dest="settings",
                    help="batch benchmark of the rig with these parameters changed, e.g. "
                         "timing.physics_dt=0.003 arm.torsion_damping=0.0005 (as s2l-sim calibrate --set)")
    a = ap.parse_args(argv)
    from s2l_tasks.paper.calibrate import parse_settings, with_settings
    try:
        rig = with_settings(parse_settings(a.settings))[0] if a.settings else None
    except ValueError as exc:
        ap.error(f"--set: {exc}")
    if a.settings:
        print("rig: calibrated defaults with " + " ".join(a.settings))
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    ok = True
    tps, cpu = bench_batch(a.trials, a.threads, rig)
    r = tps >= BATCH_TARGET
    ok &= r
    print(f"batch (rollout, gauges + markers, 3.3 s trials): {tps:7.1f} trials/s   target >= {BATCH_TARGET}  "
          f"{'PASS' if r else 'FAIL'}")
    # the work itself, whatever else runs on the machine: its bound on idle cores
    print(f"  CPU per trial {cpu * 1e3:.1f} ms over all threads: at most "
          f"{(os.cpu_count() or 1) / cpu:.0f} trials/s on {os.cpu_count()} idle cores")
    rtf = bench_stepper(a.stepper_seconds)
    r = rtf >= 5
    ok &= r
    print(f"step-wise API (no rendering):                     {rtf:7.1f} x real time target >= 5    "
          f"{'PASS' if r else 'FAIL'}")
    fps, why = bench_render(a.frames)
    if fps is None:
        print(f"rendering 640x480: rendering unavailable ({why})")
    else:
        r = fps >= 30
        ok &= r
        print(f"rendering 640x480 ({why}, incl. 33 sim steps/frame): {fps:7.1f} frames/s  target >= 30   "
              f"{'PASS' if r else 'FAIL'}")
    print("ALL PASS" if ok else "SOME TARGETS FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
