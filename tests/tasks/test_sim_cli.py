"""`s2l-sim`, installed by s2l_tasks: the rig's subcommands from s2l_drivers.sim.cli and
`calibrate` from s2l_tasks.paper, behind one executable that is the only one of its name."""
from __future__ import annotations

import pathlib
import subprocess

import pytest

ament_index = pytest.importorskip("ament_index_python.packages", reason="run with `make test`")


def _run(*args):
    exe = pathlib.Path(ament_index.get_package_prefix("s2l_tasks")) / "lib" / "s2l_tasks" / "s2l-sim"
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=120)


def test_one_s2l_sim_executable():
    found = [pkg for pkg, prefix in ament_index.get_packages_with_prefixes().items()
             if (pathlib.Path(prefix) / "lib" / pkg / "s2l-sim").exists()]
    assert found == ["s2l_tasks"]


def test_help_lists_the_rig_subcommands_and_calibrate():
    proc = _run("--help")
    assert proc.returncode == 0, proc.stderr
    for cmd in ("generate", "info", "params", "mjcf", "regrasp-table", "calibrate"):
        assert cmd in proc.stdout


def test_calibrate_has_its_own_command_line():
    proc = _run("calibrate", "--help")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: s2l-sim calibrate") and "--fit" in proc.stdout


def test_rig_subcommands_still_run_and_refuse_bad_input():
    proc = _run("params", "--arm", "camera")
    assert proc.returncode == 0 and "arm_variant: camera" in proc.stdout, proc.stderr
    proc = _run("calibrate", "--budget", "0")
    assert proc.returncode == 2 and "--budget must be >= 1" in proc.stderr
