"""One description of the node graph, and the process runner that starts it without ros2 launch.

A graph file (YAML, e.g. config/sim_graph.yaml) lists `arguments` (defaults, overridable as
`name:=value`) and `nodes` (package, executable, name, parameters, remappings, `required`,
`condition`). `$(arg name)` substitutes an argument: as the whole value it keeps the argument's
type, inside a string it is formatted into it. `load_graph()` (ROS-free) resolves a file; the
runner here starts each node the way `ros2 run` finds it (lib/<pkg>/<exe>), and on a full ROS
install launch/s2l_graph.launch.py starts the same resolved description with launch_ros.

The runner prefixes every output line with the node's name (or writes it to a log file per
node), forwards SIGINT/SIGTERM to the nodes, and stops the whole graph when a `required` node
exits.

    s2l-graph config/sim_graph.yaml payload_position:=+3 rate_factor:=2.0
"""
from __future__ import annotations

import os
import pathlib
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import yaml

from s2l_common.paths import package_file

_ARG = re.compile(r"\$\(arg ([A-Za-z_][A-Za-z0-9_]*)\)")


class GraphError(ValueError):
    """The graph file is invalid or an argument is unknown; the message says which."""


@dataclass
class NodeSpec:
    name: str
    package: str
    executable: str
    parameters: dict = field(default_factory=dict)
    remappings: dict = field(default_factory=dict)
    arguments: list = field(default_factory=list)
    required: bool = False


def _parse_value(text: str) -> Any:
    """`name:=value` on the command line: YAML typing (2.0 -> float, true -> bool, +3 stays text)."""
    if re.fullmatch(r"[+-]\d+", text):   # bar labels like "+3" must stay strings
        return text
    return yaml.safe_load(text) if text != "" else ""


def parse_overrides(pairs: list[str]) -> dict:
    out = {}
    for pair in pairs:
        if ":=" not in pair:
            raise GraphError(f"argument '{pair}' is not of the form name:=value")
        k, v = pair.split(":=", 1)
        out[k] = _parse_value(v)
    return out


def _substitute(value: Any, args: dict, where: str) -> Any:
    if isinstance(value, str):
        whole = _ARG.fullmatch(value.strip())
        if whole:
            name = whole.group(1)
            if name not in args:
                raise GraphError(f"{where}: unknown argument '{name}' (arguments: {', '.join(sorted(args))})")
            return args[name]

        def repl(m):
            if m.group(1) not in args:
                raise GraphError(f"{where}: unknown argument '{m.group(1)}' (arguments: {', '.join(sorted(args))})")
            return str(args[m.group(1)])
        return _ARG.sub(repl, value)
    if isinstance(value, list):
        return [_substitute(v, args, where) for v in value]
    if isinstance(value, dict):
        return {k: _substitute(v, args, where) for k, v in value.items()}
    return value


def load_graph(path, overrides: dict | None = None) -> tuple[dict, list[NodeSpec]]:
    """Resolved (arguments, nodes) of a graph file; nodes whose condition is false are left out."""
    path = pathlib.Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise GraphError(f"graph file {path} not found") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("nodes"), list):
        raise GraphError(f"{path}: needs a 'nodes:' list")
    args = dict(doc.get("arguments") or {})
    unknown = sorted(set(overrides or {}) - set(args))
    if unknown:
        raise GraphError(f"{path}: unknown argument(s) {', '.join(unknown)}; arguments: {', '.join(sorted(args))}")
    args.update(overrides or {})
    nodes, names = [], set()
    for k, raw in enumerate(doc["nodes"]):
        where = f"{path}: nodes[{k}]"
        missing = [f for f in ("package", "executable") if f not in (raw or {})]
        if missing:
            raise GraphError(f"{where} lacks {', '.join(missing)}")
        spec = _substitute(raw, args, where)
        if "condition" in spec and not spec["condition"]:
            continue
        name = spec.get("name", spec["executable"])
        if name in names:
            raise GraphError(f"{where}: node name '{name}' used twice")
        names.add(name)
        nodes.append(NodeSpec(name=name, package=spec["package"], executable=spec["executable"],
                              parameters=dict(spec.get("parameters") or {}),
                              remappings=dict(spec.get("remappings") or {}),
                              arguments=[str(a) for a in spec.get("arguments") or []],
                              required=bool(spec.get("required", False))))
    return args, nodes


def executable_path(package: str, executable: str) -> str:
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise GraphError(f"package '{package}' not found: build the workspace (make build) and source it") from None
    path = os.path.join(prefix, "lib", package, executable)
    if not os.access(path, os.X_OK):
        raise GraphError(f"executable '{executable}' not found in package '{package}' ({path})")
    return path


class GraphRunner:
    """Runs a resolved graph as child processes. `output`: "screen" (prefixed lines on stdout)
    or a directory (one <node>.log per node)."""

    def __init__(self, nodes: list[NodeSpec], output: str = "screen", env: dict | None = None):
        self.nodes = nodes
        self.output = output
        self.env = dict(os.environ if env is None else env)
        self.procs: dict[str, subprocess.Popen] = {}
        self.failed: str | None = None
        self._tmp = tempfile.TemporaryDirectory(prefix="s2l-graph-")
        self._threads: list[threading.Thread] = []
        self._logs: dict[str, Any] = {}
        self._lock = threading.Lock()

    def command(self, spec: NodeSpec) -> list[str]:
        cmd = [executable_path(spec.package, spec.executable), *spec.arguments,
               "--ros-args", "-r", f"__node:={spec.name}"]
        # An empty list has no ROS parameter type: leave such a parameter at the node's default.
        parameters = {k: v for k, v in spec.parameters.items() if v != []}
        if parameters:
            params = pathlib.Path(self._tmp.name) / f"{spec.name}.yaml"
            params.write_text(yaml.safe_dump({spec.name: {"ros__parameters": parameters}}))
            cmd += ["--params-file", str(params)]
        for src, dst in spec.remappings.items():
            cmd += ["-r", f"{src}:={dst}"]
        return cmd

    def start(self) -> None:
        for spec in self.nodes:
            cmd = self.command(spec)
            if self.output == "screen":
                stdout = subprocess.PIPE
            else:
                pathlib.Path(self.output).mkdir(parents=True, exist_ok=True)
                stdout = self._logs[spec.name] = open(pathlib.Path(self.output) / f"{spec.name}.log", "w")
            # own process group: a Ctrl-C in the terminal reaches the runner, which stops the
            # nodes in order, instead of every node at once
            proc = subprocess.Popen(cmd, env=self.env, stdout=stdout, stderr=subprocess.STDOUT,
                                    text=True, bufsize=1, start_new_session=True)
            self.procs[spec.name] = proc
            if self.output == "screen":
                t = threading.Thread(target=self._pump, args=(spec.name, proc), daemon=True)
                t.start()
                self._threads.append(t)

    def _pump(self, name: str, proc: subprocess.Popen) -> None:
        for line in proc.stdout:
            with self._lock:
                sys.stdout.write(f"[{name}] {line}")
                sys.stdout.flush()

    def poll(self) -> str | None:
        """The name of a required node that has exited (the graph must stop), else None."""
        for spec in self.nodes:
            proc = self.procs.get(spec.name)
            if spec.required and proc is not None and proc.poll() is not None:
                self.failed = f"required node '{spec.name}' exited with status {proc.returncode}"
                return self.failed
        return None

    def stop(self, timeout: float = 10.0) -> dict[str, int]:
        """SIGINT every node (reverse start order), then SIGTERM/SIGKILL stragglers."""
        for name in reversed(list(self.procs)):
            proc = self.procs[name]
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout
        for sig in (signal.SIGTERM, signal.SIGKILL):
            for proc in self.procs.values():
                try:
                    proc.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    proc.send_signal(sig)
            deadline = time.monotonic() + 3.0
        for proc in self.procs.values():
            proc.wait()
        for t in self._threads:
            t.join(timeout=1.0)
        for f in self._logs.values():
            f.close()
        self._tmp.cleanup()
        return {name: proc.returncode for name, proc in self.procs.items()}

    def log_tail(self, name: str, lines: int = 20) -> str:
        if self.output == "screen":
            return ""
        path = pathlib.Path(self.output) / f"{name}.log"
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:]) if path.exists() else ""


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="s2l-graph", description="Start an s2l node graph from its YAML description.")
    ap.add_argument("graph", help="graph file, e.g. $(s2l share)/config/sim_graph.yaml or a package-relative "
                                  "name 'sim_graph'")
    ap.add_argument("overrides", nargs="*", help="argument overrides name:=value")
    ap.add_argument("--log-dir", default="screen",
                    help="write each node's output to DIR/<node>.log instead of the screen")
    ap.add_argument("--print", action="store_true", help="print the resolved commands and exit")
    args = ap.parse_intermixed_args(argv)
    try:
        path = resolve_graph_path(args.graph)
        _, nodes = load_graph(path, parse_overrides(args.overrides))
        runner = GraphRunner(nodes, output=args.log_dir)
        if args.print:
            for spec in nodes:
                print(" ".join(runner.command(spec)))
            return 0
        runner.start()
    except GraphError as exc:
        print(f"s2l-graph: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    print(f"s2l-graph: started {', '.join(runner.procs)} (Ctrl-C stops the graph)", flush=True)
    while not stop.wait(0.2):
        if runner.poll():
            print(f"s2l-graph: {runner.failed}: stopping the graph", file=sys.stderr, flush=True)
            break
        if all(p.poll() is not None for p in runner.procs.values()):
            break
    codes = runner.stop()
    bad = {n: c for n, c in codes.items() if c not in (0, -signal.SIGINT)}
    if runner.failed or bad:
        print(f"s2l-graph: exit statuses {codes}", file=sys.stderr)
        return 1
    return 0


def resolve_graph_path(name: str) -> pathlib.Path:
    """A path, or the name of a graph in this package's config/ (e.g. 'sim_graph')."""
    path = pathlib.Path(name)
    if path.exists():
        return path
    share = package_file("s2l_tasks", "config", pathlib.Path(__file__).resolve().parents[1])
    candidate = share / (name if name.endswith(".yaml") else name + ".yaml")
    if candidate.exists():
        return candidate
    raise GraphError(f"graph file '{name}' not found (neither a path nor in {share})")


if __name__ == "__main__":
    sys.exit(main())
