"""`make bench`: run every bench/bench_*.py benchmark and summarise PASS/FAIL.

Each benchmark is a standalone script that prints its own table and exits non-zero when a
target is missed. Run one alone with `scripts/s2l-run python bench/bench_<name>.py`.
"""
from __future__ import annotations

import pathlib
import subprocess
import sys
import time


def main() -> int:
    here = pathlib.Path(__file__).parent
    scripts = sorted(here.glob("bench_*.py"))
    if not scripts:
        print("no benchmarks found", file=sys.stderr)
        return 1
    results = []
    for script in scripts:
        print(f"\n=== {script.name} ===", flush=True)
        t0 = time.monotonic()
        rc = subprocess.call([sys.executable, str(script)])
        results.append((script.name, rc, time.monotonic() - t0))
    print("\n=== summary ===")
    for name, rc, dt in results:
        print(f"{'PASS' if rc == 0 else 'FAIL'}  {name}  ({dt:.1f} s)")
    return 0 if all(rc == 0 for _, rc, _ in results) else 1


if __name__ == "__main__":
    sys.exit(main())
