"""Building /diagnostics messages the same way in every node.

Status names follow the ROS convention ``"<node name>: <task>"`` (diagnostic_updater's), e.g.
``"servo_driver: bus"``: `status_name` takes the node's actual name, so a renamed node
(``-r __node:=servo_left``) reports as itself; the hardware id tells devices apart.
"""
from __future__ import annotations


def status_name(node, task: str) -> str:
    """The diagnostic status name of one of a node's tasks.

    Args:
        node: the rclpy node (its ``get_name()``).
        task: what the status is about, e.g. ``"bus"``.

    Returns:
        ``"<node name>: <task>"``.
    """
    return f"{node.get_name()}: {task}"


def diagnostic_status(name: str, hardware_id: str, level: str, message: str, values: dict):
    """A diagnostic_msgs/DiagnosticStatus; level is "ok", "warn", "error" or "stale"."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    levels = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN,
              "error": DiagnosticStatus.ERROR, "stale": DiagnosticStatus.STALE}
    return DiagnosticStatus(level=levels[level], name=name, hardware_id=hardware_id, message=message,
                            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])


def diagnostic_array(node, *statuses):
    """A diagnostic_msgs/DiagnosticArray of ``statuses``, stamped with ``node``'s clock."""
    from diagnostic_msgs.msg import DiagnosticArray

    msg = DiagnosticArray(status=list(statuses))
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg


class RateMeter:
    """Messages per second over the last reporting period (call tick() per message)."""

    def __init__(self, clock):
        self._clock = clock
        self._count = 0
        self._since = clock()

    def tick(self, n: int = 1) -> None:
        """Count ``n`` more messages."""
        self._count += n

    def rate(self) -> float:
        """Messages per second since the last call (0 when no time passed); starts a new period."""
        now = self._clock()
        dt = now - self._since
        r = self._count / dt if dt > 0 else 0.0
        self._count, self._since = 0, now
        return r
