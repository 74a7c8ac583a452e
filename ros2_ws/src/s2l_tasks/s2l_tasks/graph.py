"""One description of the node graph, and the process runner that starts it without ros2 launch.

A graph file (YAML, e.g. config/sim_graph.yaml) lists
- `arguments`: each a default (overridable as `name:=value`) or `{default: ..., description: ...}`;
- `namespace` (optional, default /s2l): the ROS namespace every node runs in; the nodes use
  relative names, so `namespace:=/rig2` moves the whole graph to /rig2/...;
- `remappings` (optional): rules applied to every node, e.g. `/clock: $(arg clock_topic)`;
- `nodes` (package, executable, name, parameters, remappings, `required`, `condition`).
`$(arg name)` substitutes an argument: as the whole value it keeps the argument's type, inside a
string it is formatted into it. `read_graph()` (ROS-free) resolves a file; the runner here starts
each node the way `ros2 run` finds it (lib/<pkg>/<exe>), with `-r __ns:=<namespace>` and the
remappings, and on a full ROS install launch/<graph>.launch.py starts the same resolved
description with launch_ros (each launch file declares its graph's arguments; a test keeps them
equal).

The runner prefixes every output line with the node's name (or writes it to a log file per
node), forwards SIGINT/SIGTERM to the nodes, and stops the whole graph when a `required` node
exits. As a supervisor it can also stop, kill and (re)start one node of the graph
(`stop_node`, `kill`, `start_node`, `restart`), optionally under resource limits (e.g. a
recorder with RLIMIT_FSIZE: a disk that fills up); a node stopped that way does not count as
failed until it is started again.

    s2l-graph config/sim_graph.yaml payload_position:=+3 rate_factor:=2.0
    s2l-graph sim_graph --show-args
"""
from __future__ import annotations

import os
import pathlib
import re
import resource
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
from s2l_common.topics import NAMESPACE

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


@dataclass(frozen=True)
class GraphArgument:
    """One argument a graph file declares."""

    name: str
    default: Any
    description: str = ""


@dataclass
class Graph:
    """A resolved graph file: its declared arguments, their values, and what to start."""

    path: pathlib.Path
    arguments: dict[str, GraphArgument]     # as declared, in file order
    values: dict[str, Any]                  # defaults with the overrides applied
    namespace: str                          # every node's namespace
    remappings: dict[str, str]              # applied to every node after its own
    nodes: list[NodeSpec]                   # the nodes whose condition holds


def remapping_rules(spec: NodeSpec, graph_remappings: dict) -> list[tuple[str, str]]:
    """The remapping rules of one node of a graph, in the order they are given to ROS.

    Args:
        spec: the node (its own ``remappings``).
        graph_remappings: the graph's rules for every node.

    Returns:
        ``(from, to)`` pairs: the node's own first (ROS applies the first rule that matches),
        then the graph's that the node does not set itself.
    """
    return [*spec.remappings.items(), *((k, v) for k, v in graph_remappings.items() if k not in spec.remappings)]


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


def _declared_arguments(path: pathlib.Path, raw: Any) -> dict[str, GraphArgument]:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise GraphError(f"{path}: 'arguments:' must map names to defaults or to {{default, description}}")
    out = {}
    for name, value in raw.items():
        if isinstance(value, dict):
            extra = sorted(set(value) - {"default", "description"})
            if "default" not in value or extra:
                raise GraphError(f"{path}: argument '{name}' must be a default value or "
                                 f"{{default: ..., description: ...}} (got keys {sorted(value)})")
            out[name] = GraphArgument(name, value["default"], str(value.get("description") or ""))
        else:
            out[name] = GraphArgument(name, value)
    return out


def _namespace(path: pathlib.Path, value: Any) -> str:
    ns = str(value).rstrip("/") or "/"
    if not re.fullmatch(r"/|(/[A-Za-z_][A-Za-z0-9_]*)+", ns):
        raise GraphError(f"{path}: namespace {value!r} is not an absolute ROS namespace such as /s2l or /rig2")
    return ns


def read_graph(path, overrides: dict | None = None) -> Graph:
    """Resolve a graph file.

    Args:
        path: the YAML file.
        overrides: argument values by name (``parse_overrides`` of ``name:=value`` pairs).

    Returns:
        The Graph; nodes whose condition is false are left out.

    Raises:
        GraphError: the file is missing or invalid, or an override names no argument of the file
            (the message lists the arguments).
    """
    path = pathlib.Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise GraphError(f"graph file {path} not found") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("nodes"), list):
        raise GraphError(f"{path}: needs a 'nodes:' list")
    declared = _declared_arguments(path, doc.get("arguments"))
    unknown = sorted(set(overrides or {}) - set(declared))
    if unknown:
        raise GraphError(f"{path}: unknown argument(s) {', '.join(unknown)}; arguments: {', '.join(sorted(declared))}")
    args = {name: a.default for name, a in declared.items()}
    args.update(overrides or {})
    namespace = _namespace(path, _substitute(doc.get("namespace", NAMESPACE), args, f"{path}: namespace"))
    remappings = _substitute(doc.get("remappings") or {}, args, f"{path}: remappings")
    if not isinstance(remappings, dict):
        raise GraphError(f"{path}: 'remappings:' must map names to names")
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
    return Graph(path, declared, args, namespace, {str(k): str(v) for k, v in remappings.items()}, nodes)


def launch_default(value: Any) -> str:
    """An argument's default as ros2 launch holds it (text): ``true``/``false`` for booleans,
    ``str()`` otherwise; :func:`parse_overrides` reads it back to the same value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return "" if value is None else str(value)


def unknown_arguments(argv: list[str], declared) -> list[str]:
    """The ``name:=value`` arguments of a command line that name no declared argument.

    Args:
        argv: e.g. ros2 launch's launch arguments (``context.argv``).
        declared: the argument names that are accepted.

    Returns:
        The unknown names, in order.
    """
    return [a.split(":=", 1)[0] for a in argv if ":=" in a and a.split(":=", 1)[0] not in set(declared)]


def show_arguments(graph: Graph) -> str:
    """The graph's arguments as ``ros2 launch --show-args`` lists a launch file's."""
    lines = ["Arguments (pass arguments as '<name>:=<value>'):", ""]
    for a in graph.arguments.values():
        lines += [f"    '{a.name}':", f"        {a.description or 'no description given'}",
                  f"        (default: '{launch_default(a.default)}')", ""]
    return "\n".join(lines)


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

    def __init__(self, nodes: list[NodeSpec], output: str = "screen", env: dict | None = None,
                 namespace: str = NAMESPACE, remappings: dict | None = None):
        self.nodes = nodes
        self.namespace = namespace
        self.remappings = dict(remappings or {})
        self.output = output
        self.env = dict(os.environ if env is None else env)
        self.procs: dict[str, subprocess.Popen] = {}
        self.failed: str | None = None
        self._tmp = tempfile.TemporaryDirectory(prefix="s2l-graph-")
        self._threads: list[threading.Thread] = []
        self._logs: dict[str, Any] = {}
        self._lock = threading.Lock()
        self.down: set[str] = set()        # stopped on purpose (stop_node / kill): not a failure
        self.starts: dict[str, int] = {}   # times each node was started

    @classmethod
    def for_graph(cls, graph: Graph, extra_nodes: list[NodeSpec] | None = None, **kwargs) -> GraphRunner:
        """A runner for a resolved graph (its namespace and remappings), plus extra nodes run the
        same way."""
        return cls(graph.nodes + list(extra_nodes or []), namespace=graph.namespace,
                   remappings=graph.remappings, **kwargs)

    def command(self, spec: NodeSpec) -> list[str]:
        cmd = [executable_path(spec.package, spec.executable), *spec.arguments, "--ros-args",
               "-r", f"__node:={spec.name}", "-r", f"__ns:={self.namespace}"]
        # An empty list has no ROS parameter type: leave such a parameter at the node's default.
        parameters = {k: v for k, v in spec.parameters.items() if v != []}
        if parameters:
            params = pathlib.Path(self._tmp.name) / f"{spec.name}.yaml"
            # keyed by the fully qualified node name: a bare name would match only in "/"
            fqn = f"{self.namespace.rstrip('/')}/{spec.name}"
            params.write_text(yaml.safe_dump({fqn: {"ros__parameters": parameters}}))
            cmd += ["--params-file", str(params)]
        for src, dst in remapping_rules(spec, self.remappings):
            cmd += ["-r", f"{src}:={dst}"]
        return cmd

    def start(self) -> None:
        for spec in self.nodes:
            self.start_node(spec.name)

    def _spec(self, name: str) -> NodeSpec:
        for spec in self.nodes:
            if spec.name == name:
                return spec
        raise GraphError(f"no node '{name}' in the graph (nodes: {', '.join(s.name for s in self.nodes)})")

    def start_node(self, name: str, limits: dict | None = None) -> subprocess.Popen:
        """Start one node of the graph: at ``start()``, or again after ``stop_node``/``kill``.

        Args:
            name: the node's name in the graph.
            limits: resource limits of its process, by ``resource`` name or constant, e.g.
                ``{"RLIMIT_FSIZE": 2_000_000}`` (the soft limit, at most the hard one, which
                is kept). None: the runner's own limits.

        Returns:
            The process. A restarted node's log continues the same ``<node>.log``.

        Raises:
            GraphError: no such node, it is still running, or an unknown limit.
        """
        spec = self._spec(name)
        old = self.procs.get(name)
        if old is not None and old.poll() is None:
            raise GraphError(f"node '{name}' is running (pid {old.pid}): stop_node() it first")
        cmd = self.command(spec)
        n = self.starts.get(name, 0) + 1
        if self.output == "screen":
            stdout = subprocess.PIPE
        else:
            pathlib.Path(self.output).mkdir(parents=True, exist_ok=True)
            if name in self._logs:
                self._logs[name].close()
            stdout = self._logs[name] = open(pathlib.Path(self.output) / f"{name}.log", "w" if n == 1 else "a")
            if n > 1:
                stdout.write(f"--- s2l-graph: start {n} of {name}"
                             f"{' with ' + str(limits) if limits else ''} ---\n")
                stdout.flush()
        # own process group: a Ctrl-C in the terminal reaches the runner, which stops the
        # nodes in order, instead of every node at once
        proc = subprocess.Popen(cmd, env=self.env, stdout=stdout, stderr=subprocess.STDOUT,
                                text=True, bufsize=1, start_new_session=True,
                                preexec_fn=_set_limits(limits) if limits else None)
        self.procs[name] = proc
        self.starts[name] = n
        self.down.discard(name)
        if self.output == "screen":
            t = threading.Thread(target=self._pump, args=(name, proc), daemon=True)
            t.start()
            self._threads.append(t)
        return proc

    def stop_node(self, name: str, sig: int = signal.SIGINT, timeout: float = 10.0) -> int | None:
        """Stop one node with ``sig`` (SIGKILL after ``timeout`` s) and wait for it; until
        ``start_node`` it is not a failed node for ``poll()``, whether it is required or not.

        Returns:
            Its exit status (None if it was never started).
        """
        self._spec(name)
        proc = self.procs.get(name)
        self.down.add(name)
        if proc is None:
            return None
        if proc.poll() is None:
            proc.send_signal(sig)
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        return proc.returncode

    def kill(self, name: str) -> int | None:
        """SIGKILL one node (a crash) and wait for it; see ``stop_node``."""
        return self.stop_node(name, signal.SIGKILL)

    def restart(self, name: str, sig: int = signal.SIGKILL, limits: dict | None = None) -> subprocess.Popen:
        """Stop one node with ``sig`` (default: kill it, as a crash) and start it again, as a
        supervisor does; ``limits`` as for ``start_node``."""
        self.stop_node(name, sig)
        return self.start_node(name, limits)

    def _pump(self, name: str, proc: subprocess.Popen) -> None:
        for line in proc.stdout:
            with self._lock:
                sys.stdout.write(f"[{name}] {line}")
                sys.stdout.flush()

    def poll(self) -> str | None:
        """The name of a required node that has exited (the graph must stop), else None."""
        for spec in self.nodes:
            proc = self.procs.get(spec.name)
            if spec.required and proc is not None and spec.name not in self.down and proc.poll() is not None:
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


def _set_limits(limits: dict):
    """A preexec_fn that sets the resource limits in the child (before exec)."""
    pairs = []
    for key, value in limits.items():
        res = getattr(resource, key, None) if isinstance(key, str) else key
        if not isinstance(res, int) or (isinstance(key, str) and not key.startswith("RLIMIT_")):
            raise GraphError(f"unknown resource limit {key!r} (e.g. RLIMIT_FSIZE)")
        _soft, hard = resource.getrlimit(res)
        soft = int(value) if hard == resource.RLIM_INFINITY else min(int(value), hard)
        pairs.append((res, (soft, hard)))

    def preexec() -> None:   # only the setrlimit calls: nothing that takes a lock
        for res, soft_hard in pairs:
            resource.setrlimit(res, soft_hard)
    return preexec


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="s2l-graph", description="Start an s2l node graph from its YAML description.")
    ap.add_argument("graph", help="graph file, e.g. $(s2l share)/config/sim_graph.yaml or a package-relative "
                                  "name 'sim_graph'")
    ap.add_argument("overrides", nargs="*", help="argument overrides name:=value")
    ap.add_argument("--log-dir", default="screen",
                    help="write each node's output to DIR/<node>.log instead of the screen")
    ap.add_argument("--print", action="store_true", help="print the resolved commands and exit")
    ap.add_argument("--show-args", action="store_true",
                    help="list the graph's arguments with their defaults and descriptions and exit")
    args = ap.parse_intermixed_args(argv)
    try:
        path = resolve_graph_path(args.graph)
        graph = read_graph(path, parse_overrides(args.overrides))
        if args.show_args:
            print(show_arguments(graph))
            return 0
        runner = GraphRunner.for_graph(graph, output=args.log_dir)
        if args.print:
            for spec in graph.nodes:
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
