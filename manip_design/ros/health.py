"""Health on /diagnostics: each node's state as a diagnostic_msgs/DiagnosticArray, about 1 Hz.

A node builds a `Health` with a function that reports its state (level, one-line message,
key-value pairs); `Health` adds the node's last error and publishes one DiagnosticStatus
named '<node's full name>: <task>' every period, as diagnostic_updater does, so that
`ros2 topic echo /diagnostics`, rqt_robot_monitor and the diagnostic aggregator read it.
"""

from dataclasses import dataclass
import threading
import time
from typing import Callable, List, Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from .codes import RequestError, shorten
from .names import DIAGNOSTICS_QUEUE_DEPTH, DIAGNOSTICS_TOPIC

PERIOD_S = 1.0
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
NO_ERROR = 'none'


@dataclass(frozen=True)
class Report:
    """A node's state at one moment: its level (OK, WARN, ERROR), a line, and the details."""

    level: bytes
    message: str
    values: Sequence[Tuple[str, str]] = ()


class Health:
    """Publishes a node's Report on /diagnostics every `period_s`, with its last error.

    Parameters
    ----------
    node : rclpy.node.Node
    task : str
        What the status is about ('services', 'optimiser', 'stream').
    report : callable() -> Report
        Called from the timer: must be quick and thread-safe.
    period_s : float
    """

    def __init__(self, node: Node, task: str, report: Callable[[], Report],
                 period_s: float = PERIOD_S) -> None:
        self._node = node
        self._report = report
        self.name = f'{node.get_fully_qualified_name().lstrip("/")}: {task}'
        self._lock = threading.Lock()
        self._last_error: Optional[str] = None
        self._errors = 0
        self._publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                                DIAGNOSTICS_QUEUE_DEPTH)
        self._timer = node.create_timer(period_s, self.publish)

    def record_error(self, label: str, error: RequestError) -> None:
        """Remember a failure (a refused request, a fault) as the node's last error."""
        self.record(f'{label}: {error.code.name} {error}')

    def record(self, text: str) -> None:
        """Remember `text` as the node's last error, stamped with the wall-clock time."""
        stamp = time.strftime('%Y-%m-%dT%H:%M:%S', time.localtime())
        with self._lock:
            self._last_error = shorten(f'{stamp} {text}')
            self._errors += 1

    def status(self) -> DiagnosticStatus:
        """Return the node's DiagnosticStatus now."""
        report = self._report()
        with self._lock:
            last_error, errors = self._last_error, self._errors
        level, message = report.level, report.message
        values: List[Tuple[str, str]] = list(report.values)
        # A managed node (lifecycle.ManagedNode) says its state first.
        state = getattr(self._node, 'lifecycle_state', None)
        if state is not None:
            values.insert(0, ('lifecycle state', state))
            if state != 'active':
                level, message = max(level, WARN), f'{state}, not serving; {message}'
        values += [('errors', str(errors)), ('last error', last_error or NO_ERROR)]
        return DiagnosticStatus(
            level=level, name=self.name, message=message, hardware_id='',
            values=[KeyValue(key=key, value=value) for key, value in values])

    def publish(self) -> None:
        """Publish the node's status on /diagnostics."""
        array = DiagnosticArray(status=[self.status()])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(array)
