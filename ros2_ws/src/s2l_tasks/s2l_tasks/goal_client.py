"""Sending one action goal from a plain rclpy node (no `ros2` CLI needed): wait for the server,
send, follow the feedback, wait for the result; every wait bounded and named in the error.

Used by the shell commands (s2l-collect, s2l-regrasp) and by LiveSession (the demo, the tests).
"""
from __future__ import annotations

import time
from collections.abc import Callable
from contextlib import contextmanager
from typing import Any

#: What to start when a server does not answer (the sequencer serves both actions).
START_HINT = ("start the graph first (s2l-graph rig_graph readout:=... on the rig, s2l-graph sim_graph in "
              "simulation, or ros2 launch s2l_tasks s2l_graph.launch.py graph:=...), and use the graph's "
              "ROS_DOMAIN_ID")


class GoalError(RuntimeError):
    """A goal could not be sent or finished; the message says what to do."""


@contextmanager
def client_node(name: str, args: list | None = None):
    """A node for a shell command on its own context and executor: ``with client_node("x") as
    (node, executor): ...``; shut down on exit (also after Ctrl-C).

    Args:
        name: the node name.
        args: ROS arguments (e.g. ``["--ros-args", "-r", "__ns:=/rig2"]``); None: none.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.Context()
    rclpy.init(args=args, context=context)
    node = rclpy.create_node(name, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def spin_until(executor, predicate: Callable[[], bool], timeout: float,
               check: Callable[[], None] | None = None) -> bool:
    """Spin ``executor`` until ``predicate()`` holds or ``timeout`` [s] passes (``check`` runs in
    between and may raise)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.05)
        if check is not None:
            check()
    return predicate()


def send_goal(node, executor, action_type, name: str, goal, result_timeout: float,
              server_timeout: float = 15.0, on_feedback: Callable[[Any], None] | None = None,
              check: Callable[[], None] | None = None):
    """Send ``goal`` to the action server ``name`` and return ``(status, result)``.

    Args:
        node: the rclpy node of the client.
        executor: an executor the node is added to (spun here).
        action_type: the action class, e.g. ``s2l_msgs.action.Regrasp``.
        name: the action name, e.g. ``/s2l/regrasp``.
        goal: the Goal message.
        result_timeout: longest wait for the result after acceptance [s].
        server_timeout: longest wait for the server to appear [s].
        on_feedback: called with each Feedback message.
        check: called while waiting (e.g. to notice a dead graph); may raise.

    Returns:
        ``(status, result)``: the ``action_msgs/GoalStatus`` code and the Result message.

    Raises:
        GoalError: no server, goal rejected, or no result in time (the goal is then cancelled).
        KeyboardInterrupt: Ctrl-C while waiting (the goal is cancelled first).
    """
    from rclpy.action import ActionClient

    from s2l_common.topics import qos_profile

    # the feedback as the sequencer offers it (transient local): DDS matches the two sides
    # separately, and a server whose writer matches this client after the goal started still
    # delivers the goal's first feedback (the history of other goals is ignored by goal id)
    client = ActionClient(node, action_type, name, feedback_sub_qos_profile=qos_profile("action_feedback"))
    try:
        if not spin_until(executor, client.server_is_ready, server_timeout, check):
            raise GoalError(f"no action server {name} answered within {server_timeout:g} s: {START_HINT}")
        fut = client.send_goal_async(goal,
                                     feedback_callback=(lambda m: on_feedback(m.feedback)) if on_feedback else None)
        if not spin_until(executor, fut.done, 30.0, check):
            raise GoalError(f"the {name} server did not answer the goal within 30 s (overloaded or stuck?)")
        handle = fut.result()
        if not handle.accepted:
            raise GoalError(f"the {name} goal was rejected: the sequencer is busy with another goal; wait for it "
                            "to finish or abort it (ros2 service call /s2l/sequencer/abort std_srvs/srv/Trigger)")
        res = handle.get_result_async()
        try:
            if not spin_until(executor, res.done, result_timeout, check):
                _cancel(executor, handle)
                raise GoalError(f"no {name} result within {result_timeout:g} s: the goal was cancelled; a longer "
                                "--timeout may be needed")
        except KeyboardInterrupt:
            _cancel(executor, handle)
            raise
        return res.result().status, res.result().result
    finally:
        client.destroy()


def _cancel(executor, handle) -> None:
    fut = handle.cancel_goal_async()
    spin_until(executor, fut.done, 5.0)


__all__ = ["GoalError", "START_HINT", "client_node", "spin_until", "send_goal"]
