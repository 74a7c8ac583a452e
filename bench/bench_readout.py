#!/usr/bin/env python3
"""Benchmark of the readout core's balanced leave-one-trial-per-group LOO.

Compares the fast engine (features / raw sufficient statistics computed once, each fold the
total moments without its held-out trials, core/moments.py) against the naive reference
(recompute features and refit with np.linalg.pinv on the stacked design for every fold) on
seeded synthetic ringdowns, checks they agree to 1e-9, and times single-trial prediction (the
live-node path). Then the scaling table (``--scaling 80 320 1280``): the fast engine's time per
trial count against a direct refit of every fold from the precomputed features (the engine before
the downdate, O(n) per fold), their agreement, and the growth exponent of the fast engine from
the smallest to the largest count (target <= 1.2: linear). Exit status 1 if any target is missed.

    PYTHONPATH=ros2_ws/src/s2l_inference:ros2_ws/src/s2l_common python bench/bench_readout.py
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import statistics
import sys
import time

import numpy as np

from s2l_inference.core import Readout, __version__, balanced_loo, cross_scheme

TARGETS_S = {"summary": 0.1, "raw": 2.0}
#: the fast LOO's time may grow at most like n^SCALING_TARGET over the scaling table's counts
SCALING_TARGET = 1.2
PREDICT_TARGET_S = 1e-3
TOL = 1e-9


def make_trials(n_trials: int, n_frames: int, n_channels: int, fs: float, seed: int, noise: float):
    """Damped multi-channel ringdowns whose offset, amplitude and frequency depend on the COM
    direction through a fixed random coupling; 4 classes in round-robin order."""
    scheme = cross_scheme()
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n_channels, 2))
    f0 = rng.uniform(1.5, 6.0, n_channels)
    tau = rng.uniform(0.4, 1.5, n_channels)
    t = np.arange(n_frames)[:, None] / fs
    labels = [scheme.labels[i % 4] for i in range(n_trials)]
    trials = []
    for lab in labels:
        eff = M @ scheme.vector(lab)
        phase = rng.uniform(0, 0.3, n_channels)
        x = (0.3 * eff + (1 + 0.2 * eff) * np.exp(-t / tau) * np.sin(2 * np.pi * (f0 + 0.1 * eff) * t + phase)
             + noise * rng.normal(size=(n_frames, n_channels)))
        trials.append(x)
    return trials, labels


def timed(fn, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, times


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=80)
    ap.add_argument("--frames", type=int, default=3000)
    ap.add_argument("--channels", type=int, default=12)
    ap.add_argument("--fs", type=float, default=1000.0)
    ap.add_argument("--noise", type=float, default=3.0,
                    help="noise std; 3.0 leaves some summary errors, so label agreement covers mistakes too")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=7, help="timed runs of the fast engine (median reported)")
    ap.add_argument("--naive-repeats", type=int, default=1,
                    help="timed runs of the naive reference (0: skip it, and with it the exactness check)")
    ap.add_argument("--predict-calls", type=int, default=300)
    ap.add_argument("--scaling", type=int, nargs="*", default=[80, 320, 1280], metavar="N",
                    help="trial counts of the scaling table (none: skip it); default 80 320 1280")
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.predict_calls < 1:
        ap.error("--repeats and --predict-calls must be >= 1")
    if any(n < 8 or n % 4 for n in args.scaling):
        ap.error(f"--scaling counts must be multiples of 4 (four classes), >= 8; got {args.scaling}")
    if args.naive_repeats < 0:
        ap.error(f"--naive-repeats must be >= 0 (0 skips the naive reference), got {args.naive_repeats}")

    trials, labels = make_trials(args.trials, args.frames, args.channels, args.fs, args.seed, args.noise)
    threads = {k: os.environ[k] for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
               if k in os.environ}
    print(f"s2l_inference.core {__version__} | numpy {np.__version__} | Python {platform.python_version()} | "
          f"{os.cpu_count()} CPUs | BLAS thread env: {threads or 'default'}")
    print(f"balanced LOO: {args.trials} trials x {args.frames} frames x {args.channels} channels, "
          f"4 classes -> {args.trials // 4} folds; fast = median of {args.repeats} runs, "
          f"naive = median of {args.naive_repeats}\n")

    def run(rep, engine):
        return balanced_loo(trials, labels, cross_scheme(), representation=rep, engine=engine)

    rows, ok = [], True
    for rep in ("summary", "raw"):
        run(rep, "fast")  # warm-up (page faults of the first large allocations, lazy imports)
        fast, ft = timed(functools.partial(run, rep, "fast"), args.repeats)
        f_med = statistics.median(ft)
        if args.naive_repeats == 0:   # the speed target alone; exactness is not checked
            passed = f_med < TARGETS_S[rep]
            ok &= passed
            rows.append((rep, f"{f_med * 1e3:.1f}", f"{min(ft) * 1e3:.1f}", "-", "-", "not checked",
                         f"{fast.counts} / -", f"< {TARGETS_S[rep] * 1e3:.0f} ms", "PASS" if passed else "FAIL"))
            continue
        naive, nt = timed(functools.partial(run, rep, "naive"), args.naive_repeats)
        diff = float(np.abs(fast.outputs - naive.outputs).max())
        same = fast.predicted == naive.predicted
        n_med = statistics.median(nt)
        passed = f_med < TARGETS_S[rep] and diff <= TOL and same
        ok &= passed
        rows.append((rep, f"{f_med * 1e3:.1f}", f"{min(ft) * 1e3:.1f}", f"{n_med * 1e3:.0f}",
                     f"{n_med / f_med:.0f}x", f"{diff:.1e}", f"{fast.counts} / {naive.counts}",
                     f"< {TARGETS_S[rep] * 1e3:.0f} ms", "PASS" if passed else "FAIL"))

    head = ("repr", "fast ms", "fast min", "naive ms", "speed-up", "max|diff|", "correct fast/naive", "target", "")
    widths = [max(len(str(r[i])) for r in rows + [head]) for i in range(len(head))]

    def line(r):
        return "  ".join(str(v).rjust(w) for v, w in zip(r, widths))

    print(line(head))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print(line(r))

    # live path: one 12 x 3000 window -> xi -> readout
    Y = cross_scheme().targets_for(labels)
    ro = Readout("summary").fit(trials, Y)
    x = trials[0]
    ro.predict_one(x)
    _, pt = timed(lambda: ro.predict_one(x), args.predict_calls)
    p_med = statistics.median(pt)
    p_ok = p_med < PREDICT_TARGET_S
    ok &= p_ok
    print(f"\nsingle-trial summary predict ({args.frames} x {args.channels}): median {p_med * 1e6:.0f} us, "
          f"p95 {np.percentile(pt, 95) * 1e6:.0f} us (target < {PREDICT_TARGET_S * 1e3:.0f} ms) "
          f"{'PASS' if p_ok else 'FAIL'}")
    if len(args.scaling) >= 2:
        ok &= scaling_table(args)
    checked = "not checked: --naive-repeats 0" if args.naive_repeats == 0 else f"agreement tolerance {TOL:g}"
    print(f"\noverall: {'PASS' if ok else 'FAIL'} ({checked})")
    return 0 if ok else 1


def direct_folds(trials, labels, rep: str) -> np.ndarray:
    """Every fold refitted from the precomputed features / per-trial statistics of its training
    trials (the fast engine before the downdate): the reference of the scaling table."""
    from s2l_inference.core.features import prepare, raw_frames, summary_features
    from s2l_inference.core.readout import fit_design, fit_raw_stats, raw_stats
    from s2l_inference.core.validation import balanced_folds

    prep = prepare(trials)
    Y = cross_scheme().targets_for(labels)
    out = np.zeros_like(Y)
    if rep == "summary":
        F = summary_features(prep, 0.35, 0.35)
        for f in balanced_folds(labels):
            out[f.test] = fit_design(F[f.train], Y[f.train]).predict(F[f.test])
    else:
        st = raw_stats([raw_frames(p) for p in prep])
        for f in balanced_folds(labels):
            out[f.test] = fit_raw_stats(st.take(f.train), Y[f.train]).predict(st.mean[f.test])
    return out


def scaling_table(args) -> bool:
    """The fast LOO's time against the trial count, with its agreement with the direct refit."""
    counts = sorted(set(args.scaling))
    print(f"\nscaling: balanced LOO, {args.frames} frames x {args.channels} channels, fast = median of "
          f"{min(args.repeats, 3)} runs, direct = 1 run")
    head = ("repr", "trials", "fast ms", "ms/trial", "direct ms", "max|diff|")
    rows, ok, times = [], True, {}
    for n in counts:
        trials, labels = make_trials(n, args.frames, args.channels, args.fs, args.seed, args.noise)
        for rep in ("summary", "raw"):
            run = functools.partial(balanced_loo, trials, labels, cross_scheme(), representation=rep)
            run()
            res, ft = timed(run, min(args.repeats, 3))
            ref, dt = timed(functools.partial(direct_folds, trials, labels, rep), 1)
            diff = float(np.abs(res.outputs - ref[res.indices]).max())
            ok &= diff <= TOL
            f_med = statistics.median(ft)
            times[rep, n] = f_med
            rows.append((rep, n, f"{f_med * 1e3:.0f}", f"{f_med * 1e3 / n:.2f}", f"{dt[0] * 1e3:.0f}", f"{diff:.1e}"))
    widths = [max(len(str(r[i])) for r in rows + [head]) for i in range(len(head))]
    for r in [head] + sorted(rows, key=lambda r: (r[0] != "summary", r[1])):
        print("  ".join(str(v).rjust(w) for v, w in zip(r, widths)))
    lo, hi = counts[0], counts[-1]
    for rep in ("summary", "raw"):
        growth = float(np.log(times[rep, hi] / times[rep, lo]) / np.log(hi / lo))
        passed = growth <= SCALING_TARGET
        ok &= passed
        print(f"{rep}: time grows like n^{growth:.2f} from {lo} to {hi} trials (target <= {SCALING_TARGET:g}: "
              f"linear) {'PASS' if passed else 'FAIL'}")
    return ok


if __name__ == "__main__":
    sys.exit(main())
