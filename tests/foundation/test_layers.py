"""The layers go one way, and no module imports itself back.

    s2l_msgs  <-  s2l_common  <-  s2l_drivers    <-  s2l_tasks
                              <-  s2l_inference  <-

A package may import (and declare in package.xml) only the layers below it; s2l_drivers and
s2l_inference are independent of each other. Every import counts, function-level ones included
(import_graph.py). Nothing here needs ROS: the source is parsed, not imported.
"""
from __future__ import annotations

import warnings

import pytest

from import_graph import (
    PYTHON_PACKAGES,
    ROOT,
    SRC,
    WORKSPACE_PACKAGES,
    cycles,
    declared_dependencies,
    imports_in_source,
    module_files,
    package_imports,
    resolve,
)

#: the workspace packages each package may use (the layer diagram above)
ALLOWED = {
    "s2l_common": {"s2l_msgs"},
    "s2l_drivers": {"s2l_msgs", "s2l_common"},
    "s2l_inference": {"s2l_msgs", "s2l_common"},
    "s2l_tasks": {"s2l_msgs", "s2l_common", "s2l_drivers", "s2l_inference"},
}

#: Violations that another change removes, each with that change. An entry that no longer occurs
#: fails the test too, so it is deleted as soon as the violation is gone.
KNOWN_VIOLATIONS: dict = {}


def _allowed_text(package: str) -> str:
    return ", ".join(sorted(ALLOWED[package])) or "nothing of the workspace"


def layer_violations() -> dict:
    """``{(file, imported module or package): message}`` of every upward or cross dependency."""
    found = {}
    modules = module_files()
    for package in PYTHON_PACKAGES:
        for imp in package_imports(package):
            if imp.top in WORKSPACE_PACKAGES and imp.top != package and imp.top not in ALLOWED[package]:
                module = resolve(imp.module, modules) or imp.module   # the module, not the name in it
                key = (str(imp.path.relative_to(ROOT)), module)
                found.setdefault(key, f"{imp.where}: {package} imports {module}; {package} may use only "
                                      f"{_allowed_text(package)}")
        for dep in declared_dependencies(package, ("depend", "build_depend", "exec_depend")):
            if dep in WORKSPACE_PACKAGES and dep != package and dep not in ALLOWED[package]:
                path = (SRC / package / "package.xml").relative_to(ROOT)
                found[(str(path), dep)] = (f"{path}: {package} depends on {dep}; {package} may use only "
                                           f"{_allowed_text(package)}")
    return found


def test_layers_go_one_way():
    found = layer_violations()
    unexpected = [msg for key, msg in sorted(found.items()) if key not in KNOWN_VIOLATIONS]
    gone = [f"{path} -> {what} ({why})" for (path, what), why in sorted(KNOWN_VIOLATIONS.items())
            if (path, what) not in found]
    for key in sorted(set(found) & set(KNOWN_VIOLATIONS)):
        warnings.warn(f"known layer violation, to be removed: {found[key]} - {KNOWN_VIOLATIONS[key]}", stacklevel=1)
    assert not unexpected, ("imports or dependencies against the layers (s2l_msgs <- s2l_common <- "
                            "s2l_drivers | s2l_inference <- s2l_tasks):\n  " + "\n  ".join(unexpected))
    assert not gone, ("these known violations are gone; delete them from KNOWN_VIOLATIONS:\n  "
                      + "\n  ".join(gone))


def test_no_import_cycles():
    modules = module_files()
    name_of = {path: name for name, path in modules.items()}
    edges = {m: set() for m in modules}
    for package in PYTHON_PACKAGES:
        for imp in package_imports(package):
            target = resolve(imp.module, modules)
            if target is not None and target != name_of[imp.path]:
                edges[name_of[imp.path]].add(target)
    found = cycles(edges)
    assert not found, "import cycles (function-level imports included):\n  " + "\n  ".join(
        " <-> ".join(c) for c in found)


# ----------------------------------------------------------------------- the checker itself
@pytest.mark.parametrize("source, module, is_package, expected", [
    ("import numpy as np\nimport s2l_drivers.bags", "s2l_inference.x", False, ["numpy", "s2l_drivers.bags"]),
    ("def f():\n    from s2l_drivers.sim import batch\n", "s2l_inference.offline.t", False,
     ["s2l_drivers.sim.batch"]),                                          # function-level
    ("class A:\n    def m(self):\n        if x:\n            import rclpy\n", "s2l_common.y", False, ["rclpy"]),
    ("try:\n    from .. import bags\nexcept ImportError:\n    pass\n", "s2l_drivers.sim.dataset", False,
     ["s2l_drivers.bags"]),                                               # relative, two levels
    ("from . import readout\nfrom .errors import E", "s2l_inference.core", True,
     ["s2l_inference.core.readout", "s2l_inference.core.errors.E"]),     # inside a package __init__
    ("import importlib\nm = importlib.import_module('s2l_tasks.demo')\n", "s2l_drivers.z", False,
     ["importlib", "s2l_tasks.demo"]),                                    # a constant dynamic import
    ("from __future__ import annotations\n", "s2l_common.w", False, []),
])
def test_every_kind_of_import_is_seen(source, module, is_package, expected):
    assert [m for _line, m in imports_in_source(source, module, is_package)] == expected


def test_cycles_are_found():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
