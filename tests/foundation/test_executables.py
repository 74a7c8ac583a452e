"""Every executable declared by the ament_python packages is where `ros2 run` looks for it.

`ros2 run PKG EXE` resolves `get_package_prefix(PKG)/lib/PKG/EXE`; setup.cfg's install_scripts
puts console scripts there. The declared list is read from each setup.py (the source of truth).
"""
from __future__ import annotations

import ast
import importlib
import os
import pathlib

import pytest

ament_index = pytest.importorskip("ament_index_python.packages", reason="run with `make test`")

SRC = pathlib.Path(__file__).resolve().parents[2] / "ros2_ws" / "src"
PYTHON_PACKAGES = ["s2l_drivers", "s2l_inference", "s2l_tasks"]


def _console_scripts(pkg: str) -> list[tuple[str, str]]:
    tree = ast.parse((SRC / pkg / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "entry_points":
            entry_points = ast.literal_eval(node.value)
            return [tuple(p.strip() for p in spec.split("=", 1))
                    for spec in entry_points.get("console_scripts", [])]
    return []


DECLARED = [(pkg, exe, target) for pkg in PYTHON_PACKAGES for exe, target in _console_scripts(pkg)]


def test_some_executables_declared():
    assert DECLARED, "no console_scripts declared at all"


@pytest.mark.parametrize("pkg,exe,target", DECLARED, ids=[f"{p}/{e}" for p, e, _ in DECLARED])
def test_ros2_run_lookup(pkg, exe, target):
    prefix = ament_index.get_package_prefix(pkg)
    path = pathlib.Path(prefix) / "lib" / pkg / exe
    assert path.is_file(), f"{path} missing: is install_scripts set in {pkg}/setup.cfg?"
    assert os.access(path, os.X_OK), f"{path} is not executable"
    module, func = target.split(":")
    assert callable(getattr(importlib.import_module(module), func)), f"{target} is not callable"


@pytest.mark.parametrize("pkg", PYTHON_PACKAGES + ["s2l_msgs"])
def test_package_registered_in_ament_index(pkg):
    share = pathlib.Path(ament_index.get_package_share_directory(pkg))
    assert (share / "package.xml").is_file()
