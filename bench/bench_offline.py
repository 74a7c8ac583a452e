"""Offline training benchmark: bag -> trials extraction, s2l-train end to end, `make paper`.

    scripts/s2l-run python bench/bench_offline.py            # extraction + s2l-train
    scripts/s2l-run python bench/bench_offline.py --paper    # + the full s2l-paper report

1. Extraction rate: an 80-trial Task I bending bag (s2l-sim's generate_bag, seed 1) is cut into
   3 s trials by `s2l_inference.offline.bag_trials.load_trials` (median of 5 runs), against plain
   rosbags AnyReader reading of the same bag in the same run: the needed topics' raw messages,
   and the same messages deserialised (the floor any rosbags-based extraction has).
2. `s2l-train` on that bag end to end: the installed executable as a subprocess (Python start,
   reading, balanced LOO, fit, model and report files), median of 3 runs.
3. `--paper`: `s2l-paper --out <tmp>` (the full report, `make paper`) wall time.

Prints a table and PASS/FAIL per target; exits non-zero on any FAIL.
"""
from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGETS = {
    "extract_trials_per_s": 50.0,      # >= ; an 80-trial dataset in well under 2 s
    "extract_vs_deserialise": 3.0,     # <= x the rosbags deserialising read of the same messages
    "train_80_s": 10.0,                # <= s, s2l-train end to end on 80 trials
    "paper_s": 600.0,                  # <= s, the 10 minutes
}


def timed(fn, repeat):
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--paper", action="store_true", help="also time the full s2l-paper report")
    a = ap.parse_args()
    from rosbags.highlevel import AnyReader

    from s2l_common import bags
    from s2l_common.bags.digest import bag_digest
    from s2l_drivers.sim.dataset import dataset_specs, generate_bag
    from s2l_drivers.sim.params import SimParams
    from s2l_inference.offline.bag_reading import EVENTS_TOPIC, SENSING_TOPICS
    from s2l_inference.offline.bag_trials import load_trials

    rows = []
    ok_all = True

    def row(name, value, unit, target, ok, note=""):
        nonlocal ok_all
        ok_all &= ok
        rows.append((name, value, unit, target, "PASS" if ok else "FAIL", note))

    with tempfile.TemporaryDirectory(prefix="bench-offline-") as tmp:
        tmp = Path(tmp)
        bag = tmp / "task1_bend_100g"
        p = SimParams.default("bending")
        t0 = time.perf_counter()
        generate_bag(bag, p, dataset_specs(p, "cross", [100], None, 20, seed=1), seed=1, sensors=("gauges",))
        gen_s = time.perf_counter() - t0
        _, size = bag_digest(bag)
        mb = size / 1e6
        topics = {EVENTS_TOPIC, SENSING_TOPICS["bending"]}

        def raw_read():
            n = 0
            with AnyReader([bag], default_typestore=bags.typestore()) as r:
                conns = [c for c in r.connections if c.topic in topics]
                for _c, _t, _raw in r.messages(connections=conns):
                    n += 1
            return n

        def deser_read():
            n = 0
            with AnyReader([bag], default_typestore=bags.typestore()) as r:
                conns = [c for c in r.connections if c.topic in topics]
                for c, _t, raw in r.messages(connections=conns):
                    r.deserialize(raw, c.msgtype)
                    n += 1
            return n

        load_trials([bag], "bending", 3.0)                       # warm-up (imports, typestore)
        t_raw, n_msgs = timed(raw_read, 5)
        t_des, _ = timed(deser_read, 5)
        t_ext, ex = timed(lambda: load_trials([bag], "bending", 3.0), 5)
        n = len(ex.trials)
        rate = n / t_ext
        print(f"bag: {n} trials, {n_msgs} messages on the needed topics, {mb:.1f} MB "
              f"(generated in {gen_s:.1f} s)")
        rows.append(("rosbags AnyReader raw read (baseline)", f"{t_raw * 1e3:.0f}", "ms",
                     "-", "", f"{n_msgs / t_raw / 1e3:.0f} k msg/s, {mb / t_raw:.0f} MB/s"))
        rows.append(("rosbags AnyReader + deserialise (baseline)", f"{t_des * 1e3:.0f}", "ms",
                     "-", "", f"{n_msgs / t_des / 1e3:.0f} k msg/s, {mb / t_des:.0f} MB/s"))
        row("load_trials (80 x 3 s windows)", f"{rate:.0f}", "trials/s",
            f">= {TARGETS['extract_trials_per_s']:g}", rate >= TARGETS["extract_trials_per_s"],
            f"{t_ext * 1e3:.0f} ms, {mb / t_ext:.0f} MB/s")
        ratio = t_ext / t_des
        row("load_trials / deserialising read", f"{ratio:.2f}", "x",
            f"<= {TARGETS['extract_vs_deserialise']:g}", ratio <= TARGETS["extract_vs_deserialise"],
            f"{t_ext / t_raw:.1f} x the raw read (incl. SHA-256 of the bag)")

        exe = shutil.which("s2l-train")
        if exe is None:
            row("s2l-train end to end", "-", "s", "", False, "s2l-train not on PATH: run `make build`")
        else:
            def train():
                r = subprocess.run([exe, str(bag), "--representation", "raw", "--model",
                                    str(tmp / "m.npz"), "--no-progress"], capture_output=True, text=True)
                if r.returncode != 0:
                    raise SystemExit(f"s2l-train failed: {r.stderr}")
                return r.stdout.strip()
            t_train, out = timed(train, 3)
            row("s2l-train, 80-trial bag, raw, balanced LOO", f"{t_train:.2f}", "s",
                f"<= {TARGETS['train_80_s']:g}", t_train <= TARGETS["train_80_s"], out.split(";")[0])

        if a.paper:
            exe = shutil.which("s2l-paper")
            t0 = time.perf_counter()
            r = subprocess.run([exe, "--out", str(tmp / "paper"), "--no-progress"], capture_output=True, text=True)
            t_paper = time.perf_counter() - t0
            row("s2l-paper (make paper), full report", f"{t_paper:.0f}", "s", f"<= {TARGETS['paper_s']:g}",
                r.returncode == 0 and t_paper <= TARGETS["paper_s"],
                "ok" if r.returncode == 0 else r.stderr.strip().splitlines()[-1])

    w = max(len(r[0]) for r in rows)
    print(f"\n{'measurement':<{w}}  {'value':>8}  {'unit':<8} {'target':>9}  {'':4}  note")
    print("-" * (w + 50))
    for name, value, unit, target, status, note in rows:
        print(f"{name:<{w}}  {value:>8}  {unit:<8} {target:>9}  {status:4}  {note}")
    print("ALL PASS" if ok_all else "SOME FAIL")
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(main())
