"""The lint: ruff over the whole tree (ruff.toml), in `make test`, so that CI fails on a violation.

The tree is ros2_ws/src, tests, bench and tools: what `tools/lint.sh` (or `make lint`) checks by
hand; `tools/lint.sh --fix FILE...` applies ruff's fixes. ruff is pinned in requirements/python.txt,
so a missing or different ruff fails here too: its rules and fixes change between releases.
"""
from __future__ import annotations

import importlib.metadata
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]

#: What is linted: the whole tree, the same paths tools/lint.sh (and so `make lint`) checks by
#: default. Directories: ruff finds the Python files in them (ruff.toml's excludes apply).
LINTED = ("ros2_ws/src", "tests", "bench", "tools")


def _pinned_version() -> str:
    pins = re.findall(r"^ruff==(\S+)$", (ROOT / "requirements" / "python.txt").read_text(), re.MULTILINE)
    assert len(pins) == 1, "requirements/python.txt must pin ruff exactly once (ruff==X.Y.Z)"
    return pins[0]


def test_ruff_is_installed_at_the_pinned_version():
    pinned = _pinned_version()
    try:
        installed = importlib.metadata.version("ruff")
    except importlib.metadata.PackageNotFoundError:
        raise AssertionError(f"ruff is not installed; requirements/python.txt pins ruff=={pinned} "
                             "(make build installs it)") from None
    assert installed == pinned, (f"ruff {installed} is installed, requirements/python.txt pins {pinned}; "
                                 "run make build (or pip install the pin)")


def test_lint_sh_checks_the_same_paths():
    defaults = re.findall(r"^\[ \$\{#paths\[@\]\} -gt 0 \] \|\| paths=\((.*)\)$",
                          (ROOT / "tools" / "lint.sh").read_text(), re.MULTILINE)
    assert len(defaults) == 1, "tools/lint.sh must set its default paths once: paths=(...)"
    assert tuple(defaults[0].split()) == LINTED, (defaults[0], LINTED)


def test_the_tree_passes_ruff():
    missing = [p for p in LINTED if not (ROOT / p).is_dir()]
    assert not missing, f"LINTED names folders that do not exist (renamed or removed?): {missing}"
    proc = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise",
                           *LINTED], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, ("ruff found violations (tools/lint.sh --fix FILE... fixes many):\n"
                                  + proc.stdout + proc.stderr)
