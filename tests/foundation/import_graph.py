"""The import graph of the workspace's ament_python packages, read from their source with `ast`.

Every import statement counts wherever it stands: at module level, inside a function or a
method, under `if` or `try` (a function-level import is a dependency all the same, only a later
one). A call `importlib.import_module("name")` with a constant name counts too. Relative imports
are resolved to absolute module names. Used by test_layers.py (the layer contract, no cycles)
and test_package_xml.py (each package.xml declares what its package imports).
"""
from __future__ import annotations

import ast
import pathlib
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

ROOT = pathlib.Path(__file__).resolve().parents[2]
SRC = ROOT / "ros2_ws" / "src"
#: the workspace's Python packages (s2l_msgs is an interface package: generated code only)
PYTHON_PACKAGES = ("s2l_common", "s2l_drivers", "s2l_inference", "s2l_tasks")
WORKSPACE_PACKAGES = ("s2l_msgs",) + PYTHON_PACKAGES


@dataclass(frozen=True)
class Import:
    """One imported module, where it is imported."""

    package: str          # the ament package whose file holds the import statement
    path: pathlib.Path    # that file
    line: int
    module: str           # absolute dotted name, e.g. "s2l_drivers.bags" (may end in an attribute)

    @property
    def top(self) -> str:
        """The top-level name: the distribution or package that provides the module."""
        return self.module.split(".")[0]

    @property
    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def source_files(package: str) -> list[pathlib.Path]:
    """The package's Python files: its module tree and its launch files (not setup.py)."""
    root = SRC / package
    return sorted((root / package).rglob("*.py")) + sorted((root / "launch").glob("*.py"))


def module_name(package: str, path: pathlib.Path) -> tuple[str, bool]:
    """(dotted module name, is a package ``__init__``) of a file of ``package``'s module tree;
    a launch file is named after its file (it is never imported)."""
    rel = path.relative_to(SRC / package)
    if rel.parts[0] != package:
        return f"{package}.launch.{path.stem.replace('.', '_')}", False
    parts = list(rel.with_suffix("").parts)
    if parts[-1] == "__init__":
        return ".".join(parts[:-1]), True
    return ".".join(parts), False


def imports_in_source(source: str, module: str, is_package: bool) -> Iterator[tuple[int, str]]:
    """(line, absolute module) of every import in ``source``, the text of module ``module``.

    ``from x import a, b`` gives ``x.a`` and ``x.b`` (``a`` may be a submodule or a name in ``x``;
    both belong to ``x``'s distribution, which is what the checks need).
    """
    here = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")
                base = base[:len(base) - (node.level - 1)]
                if not base:
                    raise ValueError(f"{module}:{node.lineno}: relative import beyond the top package")
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod == "__future__":
                continue
            for alias in node.names:
                yield node.lineno, mod if alias.name == "*" else f"{mod}.{alias.name}"
        elif isinstance(node, ast.Call) and _is_import_module(node.func) and node.args:
            arg = node.args[0]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str) and not arg.value.startswith("."):
                yield node.lineno, arg.value


def _is_import_module(func: ast.expr) -> bool:
    if isinstance(func, ast.Attribute):
        return func.attr == "import_module"
    return isinstance(func, ast.Name) and func.id in ("import_module", "__import__")


def package_imports(package: str) -> list[Import]:
    """Every import of every source file of ``package``."""
    out: list[Import] = []
    for path in source_files(package):
        module, is_package = module_name(package, path)
        for line, imported in imports_in_source(path.read_text(), module, is_package):
            out.append(Import(package, path, line, imported))
    return out


def module_files() -> dict[str, pathlib.Path]:
    """Dotted module name -> file, over the module trees of every Python package."""
    out = {}
    for package in PYTHON_PACKAGES:
        for path in source_files(package):
            name, _ = module_name(package, path)
            out[name] = path
    return out


def resolve(name: str, modules: dict[str, pathlib.Path]) -> str | None:
    """The module of ``modules`` that ``name`` (a module or a name inside one) lives in."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in modules:
            return candidate
        parts.pop()
    return None


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles of a module graph: its strongly connected components of two or more
    modules (Tarjan's algorithm, iterative so deep graphs do not hit the recursion limit)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges.get(child, ())))))
                elif child in on_stack:
                    low[v] = min(low[v], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return found


def declared_dependencies(package: str, kinds: Sequence[str] = ("depend", "exec_depend")) -> dict[str, str]:
    """``{key: element}`` of the run-time dependencies in ``package``'s package.xml."""
    root = ET.parse(SRC / package / "package.xml").getroot()
    return {el.text.strip(): el.tag for kind in kinds for el in root.iter(kind)}
