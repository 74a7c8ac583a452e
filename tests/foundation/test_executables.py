"""Every executable declared by the ament_python packages is where `ros2 run` looks for it, and
every node lives in a module named `*_node.py`.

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


def _defines_node(path: pathlib.Path) -> bool:
    """True when the module defines a class derived from rclpy's ``Node``."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ClassDef):
            for base in node.bases:
                name = base.attr if isinstance(base, ast.Attribute) else getattr(base, "id", "")
                if name == "Node":
                    return True
    return False


def test_node_modules_are_named_after_what_they_hold():
    """One naming rule: a module that defines a ROS node is `<what>_node.py`, and a `*_node.py`
    module defines a node (executable names stay free: `rig_sim` runs `rig_sim_node.main`)."""
    modules = [p for pkg in PYTHON_PACKAGES for p in (SRC / pkg / pkg).rglob("*.py")]
    nodes = {p for p in modules if _defines_node(p)}
    assert nodes, "no node module found at all"
    misnamed = sorted(str(p.relative_to(SRC)) for p in nodes if not p.name.endswith("_node.py"))
    assert not misnamed, f"modules defining a Node must be named *_node.py: {misnamed}"
    not_nodes = sorted(str(p.relative_to(SRC)) for p in modules if p.name.endswith("_node.py") and p not in nodes)
    assert not not_nodes, f"*_node.py modules that define no Node: {not_nodes}"
