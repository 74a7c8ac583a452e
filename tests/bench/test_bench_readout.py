"""bench/bench_readout.py's command line (the benchmark itself runs in make bench)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_readout.py"
SMALL = ["--trials", "16", "--frames", "300", "--repeats", "1", "--predict-calls", "5"]


def run(*args):
    return subprocess.run([sys.executable, str(BENCH), *SMALL, *args], capture_output=True, text=True, timeout=300)


def test_naive_repeats_0_skips_the_reference_and_says_exactness_is_unchecked():
    p = run("--naive-repeats", "0")
    assert p.returncode == 0, p.stderr
    assert "not checked" in p.stdout and "Traceback" not in p.stderr


def test_the_reference_run_checks_exactness():
    p = run("--naive-repeats", "1")
    assert p.returncode == 0, p.stdout + p.stderr
    assert "agreement tolerance 1e-09" in p.stdout and "not checked" not in p.stdout


def test_a_negative_count_is_a_usage_error():
    p = run("--naive-repeats", "-1")
    assert p.returncode == 2 and "--naive-repeats must be >= 0" in p.stderr and "Traceback" not in p.stderr
