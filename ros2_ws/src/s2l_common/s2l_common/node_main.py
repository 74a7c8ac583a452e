"""The one way an s2l node executable starts, spins and shuts down.

    def main(args=None):
        run_node(MyNode, args)

- a bad parameter (`ParameterError`) or a missing device (`StartupError`) is logged as one clear
  line and the process exits with status 2 instead of a traceback;
- Ctrl-C / SIGINT and SIGTERM (noted by the handler, the spin loop ends within 0.1 s) and
  `ExternalShutdownException` end the node cleanly (status 0);
- the node's `close()` (if any) runs before `destroy_node()`, so drivers release their devices.

rclpy's own signal handler is not installed: it shuts the context down from the signal, while a
callback may still be publishing ("publisher's context is invalid"). Here the signal only stops
the executor; the context stays valid until close() and destroy_node() are done.
"""
from __future__ import annotations

import sys
from collections.abc import Callable

from .params import ParameterError


class StartupError(RuntimeError):
    """The node cannot start (device missing, driver not installed, ...).

    The message says why and what to do instead.
    """


def run_node(factory: Callable[[], object], args: list[str] | None = None,
             executor_factory: Callable[[], object] | None = None) -> int:
    """Run the node that ``factory`` builds until Ctrl-C, SIGTERM or shutdown; the exit status.

    ``args`` are rclpy's arguments (default: the process's); ``executor_factory`` defaults to a
    SingleThreadedExecutor. Returns 0, or 2 when the node refuses to start (ParameterError,
    StartupError: the reason is printed). The node's ``close()``, when it has one, runs before
    ``destroy_node()``.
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

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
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
