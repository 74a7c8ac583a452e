"""The property tests of the input boundaries with the "thorough" hypothesis profile: ten times
the examples of `make test`, freshly drawn each run (tests/conftest.py). Exits non-zero when a
property fails; run alone with `scripts/s2l-run python bench/bench_properties.py`."""
from __future__ import annotations

import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main() -> int:
    files = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "tests").glob("*/test_*_properties.py"))
    env = dict(os.environ, S2L_HYPOTHESIS_PROFILE="thorough")
    return subprocess.call([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *files],
                           cwd=ROOT, env=env)


if __name__ == "__main__":
    sys.exit(main())
