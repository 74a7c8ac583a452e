"""The one way an s2l node executable starts, spins and shuts down.

    def main(args=None):
        run_node(MyNode, args)

- a bad parameter (`ParameterError`) or a missing device (`StartupError`) is logged as one clear
  line and the process exits with status 2 instead of a traceback;
- Ctrl-C / SIGINT and SIGTERM (noted by the handler, the spin loop ends within 0.1 s) and
  `ExternalShutdownException` end the node cleanly (status 0);
- the node's `close()` (if any) runs before `destroy_node()`, so drivers release their devices;
- Fast DDS uses the project's participant profile (s2l_common.dds: a shared-memory segment that
  holds camera images) unless FASTRTPS_DEFAULT_PROFILES_FILE names another;
- the node lands in the namespace `/s2l` (s2l_common.topics.NAMESPACE) unless the command line
  names one: `--ros-args -r __ns:=/rig2` (or launch's `namespace=`, which passes the same rule)
  wins, because the default is appended as the last remapping rule and ROS applies the first
  rule that matches. Nodes use relative names, so `ros2 run s2l_drivers rig_sim` publishes
  /s2l/bending/raw and `... -r __ns:=/rig2` publishes /rig2/bending/raw.

rclpy's own signal handler is not installed: it shuts the context down from the signal, while a
callback may still be publishing ("publisher's context is invalid"). Here the signal only stops
the executor; the context stays valid until close() and destroy_node() are done.
"""
from __future__ import annotations

import sys
from collections.abc import Callable

from .dds import use_project_profile
from .params import ParameterError
from .topics import NAMESPACE


class StartupError(RuntimeError):
    """The node cannot start (device missing, driver not installed, ...).

    The message says why and what to do instead.
    """


def with_default_namespace(args: list[str] | None = None, namespace: str = NAMESPACE) -> list[str]:
    """The command line with the default namespace rule appended.

    Args:
        args: the process arguments (None: ``sys.argv``).
        namespace: the default namespace.

    Returns:
        ``args + ["--ros-args", "-r", "__ns:=<namespace>"]``: a namespace given earlier on the
        command line (global or for this node) wins, as ROS applies the first matching rule.
    """
    return [*(sys.argv if args is None else args), "--ros-args", "-r", f"__ns:={namespace}"]


def run_node(factory: Callable[[], object], args: list[str] | None = None,
             executor_factory: Callable[[], object] | None = None) -> int:
    """Start, spin and shut down one node (see the module doc).

    Args:
        factory: builds the node (after rclpy.init); ParameterError / StartupError refuse to start.
        args: the process arguments (None: ``sys.argv``); the default namespace is added to them.
        executor_factory: the executor class or factory (default SingleThreadedExecutor).

    Returns:
        The exit status: 0 after a clean shutdown, 2 when the node refused to start.
    """
    import signal

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop: list = []

    def _interrupt(signum, _frame):
        # only note it: an exception raised from the handler can land inside a pybind11 call of
        # rclpy (take_message) and come out as "Unable to convert call argument" (exit 1)
        stop.append(signum)

    use_project_profile()   # before the participant exists: images fit its shared memory (dds.py)
    rclpy.init(args=with_default_namespace(args), signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    node = None
    status = 0
    try:
        node = factory()
        executor = (executor_factory or SingleThreadedExecutor)()
        executor.add_node(node)
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)   # a signal ends the loop within 0.1 s
    except (ParameterError, StartupError) as exc:
        print(f"[{getattr(factory, '__name__', 'node')}] cannot start: {exc}", file=sys.stderr)
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_DFL)   # a second Ctrl-C during cleanup kills
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return status
