"""`diagnostics` (diagnostic_msgs/DiagnosticArray): one DiagnosticStatus per node, values as KeyValue text."""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE


def _text(value: object) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return str(value)


def diagnostic_status(name: str, level: bytes | int, message: str, values: Mapping[str, object],
                      hardware_id: str = '') -> DiagnosticStatus:
    """A DiagnosticStatus; values become KeyValue pairs (floats as %.6g, bools as true/false)."""
    level_byte = level if isinstance(level, bytes) else bytes([level])
    return DiagnosticStatus(level=level_byte, name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()])


def diagnostic_array(header: Header, statuses: list[DiagnosticStatus]) -> DiagnosticArray:
    """A DiagnosticArray of statuses."""
    return DiagnosticArray(header=header, status=statuses)


def status_values(status: DiagnosticStatus) -> dict[str, str]:
    """The KeyValue pairs of a status as a dict (for readers: tests, the command-line tool)."""
    return {kv.key: kv.value for kv in status.values}


def find_status(msg: DiagnosticArray, name_prefix: str) -> DiagnosticStatus | None:
    """The first status whose name starts with name_prefix, or None."""
    for status in msg.status:
        if status.name.startswith(name_prefix):
            return status
    return None
