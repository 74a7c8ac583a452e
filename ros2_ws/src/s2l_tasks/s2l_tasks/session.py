"""A live session on the graph: start a graph description, then drive it over ROS 2 as a user
would — the Regrasp and CollectTrials actions, the recorder's stop service — while watching the
COM estimates. Used by the demo, the fixture recorder and the end-to-end tests. The session's
own node joins the graph's namespace with its remappings (e.g. its /clock), so every name it uses
is relative and a session drives the graph it started, whatever its namespace.

    with LiveSession("sim_graph", {"payload_position": "+3", "rate_factor": 2.0}, log_dir) as s:
        s.wait_until_recorded()          # the bag holds the whole story from here on
        result = s.regrasp("bar", on_feedback=print)
        s.collect(2, "bar", 60.0, "+3")
        s.stop_recorder()
"""
from __future__ import annotations

import pathlib
import time
from collections.abc import Callable

from .graph import GraphRunner, NodeSpec, read_graph, resolve_graph_path

#: What a session waits for the recorder to record before its first goal (relative names): the
#: streams a trial is decoded and replayed from, and the goals' story (the actions' volatile
#: feedback and status, the sequencer's goal log).
RECORDED_BEFORE_A_GOAL = ("bending/raw", "servo/state", "trial/events", "task/state", "task/goals",
                          *(f"{a}/_action/{k}" for a in ("regrasp", "collect_trials") for k in ("feedback", "status")))


class SessionError(RuntimeError):
    """The session cannot go on; the message says why and which log to read."""


class LiveSession:
    def __init__(self, graph: str, overrides: dict, log_dir, extra_nodes: list[NodeSpec] | None = None):
        self.graph = read_graph(resolve_graph_path(graph), overrides)
        self.log_dir = pathlib.Path(log_dir)
        self.runner = GraphRunner.for_graph(self.graph, extra_nodes, output=str(self.log_dir))
        self.nodes = self.runner.nodes
        self.estimates: list = []
        self.exit_codes: dict = {}
        self._node = None
        self._watchers: list[Callable[[], None]] = []

    # --- lifecycle ----------------------------------------------------------------------
    def __enter__(self) -> LiveSession:
        import rclpy

        from s2l_common.topics import qos_profile
        from s2l_msgs.msg import ComEstimate

        self.runner.start()
        self._rclpy = rclpy
        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        remaps = [x for src, dst in self.graph.remappings.items() for x in ("-r", f"{src}:={dst}")]
        self._node = rclpy.create_node(
            "s2l_session", namespace=self.graph.namespace, context=self._context,
            cli_args=["--ros-args", *remaps] if remaps else None,
            parameter_overrides=[rclpy.parameter.Parameter("use_sim_time", value=True)])
        self._executor = rclpy.executors.SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._node.create_subscription(ComEstimate, "com/estimate", self.estimates.append,
                                       qos_profile("com/estimate"))
        return self

    def __exit__(self, *exc) -> None:
        # The graph first: its processes end (SIGINT, then SIGTERM/SIGKILL) whatever the teardown
        # of this process's own rclpy node does after; with Fast DDS that has been seen to block.
        try:
            self.exit_codes = self.runner.stop()
        finally:
            if self._node is not None:
                self._executor.shutdown(timeout_sec=5.0)
                self._node.destroy_node()
                self._rclpy.shutdown(context=self._context)
                self._node = None

    def kill(self, name: str) -> None:
        """SIGKILL one node (a crash) and wait for it; it is not a failure of the graph until it is
        started again (``restart``, ``runner.start_node``)."""
        self.runner.kill(name)

    def restart(self, name: str, limits: dict | None = None, sig: int | None = None):
        """Kill one node (or stop it with ``sig``) and start it again, as a supervisor does;
        ``limits``: resource limits of the new process (``GraphRunner.start_node``)."""
        import signal

        return self.runner.restart(name, signal.SIGKILL if sig is None else sig, limits)

    # --- waiting ------------------------------------------------------------------------
    def watch(self, fn: Callable[[], None]) -> None:
        """Call ``fn()`` between spins whenever the session waits (``spin_until``, a goal): e.g.
        a fault campaign injecting faults at sim times, or a supervisor restarting a node."""
        self._watchers.append(fn)

    @property
    def node(self):
        """The session's own rclpy node (in the graph's namespace, on sim time): for extra
        subscriptions and service clients; it is spun whenever the session waits."""
        return self._node

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self._executor.spin_once(timeout_sec=0.05)
            self._check_graph()
        return predicate()

    def _check_graph(self) -> None:
        """Run the watchers; raise SessionError (with the node's log tail) when a required node has
        exited."""
        for fn in list(self._watchers):
            fn()
        failed = self.runner.poll()
        if failed:
            name = failed.split("'")[1]
            raise SessionError(f"{failed}; its log ({self.log_dir / (name + '.log')}) ends with:\n"
                               f"{self.runner.log_tail(name)}")

    def wait_until_recorded(self, topics=RECORDED_BEFORE_A_GOAL, recorder: str = "recorder",
                            timeout: float = 60.0) -> None:
        """Wait until the recorder records each of ``topics`` (names relative to the graph's
        namespace; by default RECORDED_BEFORE_A_GOAL): it subscribes to the topic, a publisher has
        matched its subscription, and its clock runs. Until then a topic's messages would be missing
        from the bag (a volatile one's, such as an action's first feedback) or logged late (a
        latched event reaches a late subscriber at matching time; messages before the first /clock
        all get its time). The recorder says so on /diagnostics (keys "clock" and
        "without_publisher").

        Raises:
            SessionError: not recorded within ``timeout`` (the message says what is missing).
        """
        from diagnostic_msgs.msg import DiagnosticArray

        from s2l_common.topics import DIAGNOSTICS, qos_profile

        names = [self._node.resolve_topic_name(t) for t in topics]
        fq_name = f"{self.graph.namespace.rstrip('/')}/{recorder}"
        latest: dict[str, str] = {}

        def on_diagnostics(msg) -> None:
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                if values.get("node") == fq_name:
                    latest.clear()
                    latest.update(values)

        sub = self._node.create_subscription(DiagnosticArray, DIAGNOSTICS.name, on_diagnostics,
                                             qos_profile(DIAGNOSTICS.name))

        def missing() -> list[str]:
            if not latest:
                return [f"a diagnostics report from {fq_name}"]
            if latest.get("clock") != "running":
                return [f"the clock ({latest.get('clock')})"]
            unmatched = set(latest.get("without_publisher", "").split())
            return [f"{n} (no publisher matched)" if n in unmatched else f"{n} (not subscribed)" for n in names
                    if n in unmatched or not any(i.node_name == recorder
                                                 for i in self._node.get_subscriptions_info_by_topic(n))]

        try:
            if not self.spin_until(lambda: not missing(), timeout):
                raise SessionError(f"the {recorder} does not record yet after {timeout:g} s: missing "
                                   f"{', '.join(missing())}")
        finally:
            self._node.destroy_subscription(sub)

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    # --- actions and services -----------------------------------------------------------
    def _goal(self, action_type, name: str, goal, timeout: float, on_feedback=None):
        from .goal_client import GoalError, send_goal

        try:
            _status, result = send_goal(self._node, self._executor, action_type, name, goal, timeout,
                                        server_timeout=60.0, on_feedback=on_feedback, check=self._check_graph)
        except GoalError as exc:
            raise SessionError(str(exc)) from None
        return result

    def regrasp(self, container: str, timeout: float = 180.0, on_feedback=None):
        from s2l_msgs.action import Regrasp

        return self._goal(Regrasp, "regrasp", Regrasp.Goal(container=container), timeout, on_feedback)

    def collect(self, count: int, container: str, payload_mass_g: float, label: str, timeout: float = 600.0,
                on_feedback=None):
        from s2l_msgs.action import CollectTrials

        goal = CollectTrials.Goal(count=count, container=container, payload_mass_g=payload_mass_g, label=label)
        return self._goal(CollectTrials, "collect_trials", goal, timeout, on_feedback)

    def stop_recorder(self, service: str = "recorder/stop") -> str:
        """Stop (close) the recording; returns the recorder's message."""
        from std_srvs.srv import Trigger

        client = self._node.create_client(Trigger, service)
        if not client.wait_for_service(timeout_sec=10.0):
            raise SessionError(f"{service} is not available")
        fut = client.call_async(Trigger.Request())
        if not self.spin_until(fut.done, 20.0) or not fut.result().success:
            raise SessionError(f"{service} failed: {fut.result().message if fut.done() else 'no answer'}")
        return fut.result().message

    def estimate_for(self, trial_id: str):
        """The trial's (final) ComEstimate, or None; provisional anytime estimates are skipped."""
        return next((e for e in reversed(self.estimates) if e.trial_id == trial_id and not e.provisional), None)
