"""Complete message definitions (``ros2msg``) and type hashes, as rosbag2 stores them in a bag.

rosbag2 reads each type's ``.msg`` file from the package share directories and concatenates the
definitions of the type and of every field type it uses, each dependency after a delimiter line of
80 ``=`` and a ``MSG: pkg/Type`` line (rosbag2 ``docs/message_definition_encoding.md``). The text is
taken from the interface packages installed in this environment (the ROS 2 wheels put them under
``sys.prefix/share``), and from rosbags' Jazzy typestore where no ``.msg`` file is installed.
"""

from __future__ import annotations

import os
import re
import sys
from functools import cache
from pathlib import Path

from flop_ros.bags.errors import BagError

DELIMITER = '=' * 80 + '\n'
# a field type at the start of a line: "geometry_msgs/Point[] points" -> geometry_msgs/Point (rosbag2's regex)
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
                         'int32', 'uint32', 'int64', 'uint64', 'string'})
_MAX_DEPTH = 50


def _share_dirs() -> list[Path]:
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return [Path(p) / 'share' for p in prefixes]


def _split_type(msgtype: str) -> tuple[str, str]:
    """'geometry_msgs/msg/Pose' or 'geometry_msgs/Pose' -> ('geometry_msgs', 'Pose')."""
    parts = msgtype.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f'message type {msgtype!r} is not of the form package/msg/Type')


def _msg_file_text(package: str, name: str) -> str | None:
    for share in _share_dirs():
        path = share / package / 'msg' / f'{name}.msg'
        if path.is_file():
            return path.read_text(encoding='utf-8')
    return None


def _dependencies(text: str, package: str) -> list[str]:
    found = set()
    for field_type in _FIELD_TYPE.findall(text):
        if field_type in _PRIMITIVES:
            continue
        found.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(found)


@cache
def message_definition(msgtype: str) -> str:
    """The complete ``ros2msg`` definition of `msgtype` ('pkg/msg/Type'), exactly as rosbag2 writes it.

    Falls back to rosbags' generated Jazzy definition (same fields, no comments) when a ``.msg`` file
    of the type or of one of its field types is not installed. Raises BagError for an unknown type.
    """
    seen: set[str] = set()

    def expand(package: str, name: str, depth: int) -> str | None:
        text = _msg_file_text(package, name)
        if text is None or depth > _MAX_DEPTH:
            return None
        result = text
        for dep in _dependencies(text, package):
            if dep in seen:
                continue
            seen.add(dep)
            dep_text = expand(*_split_type(dep), depth + 1)
            if dep_text is None:
                return None
            result += '\n' + DELIMITER + f'MSG: {dep}\n' + dep_text
        return result

    local = expand(*_split_type(msgtype), 0)
    if local is not None:
        return local
    return _typestore_definition(msgtype)


def _typestore_definition(msgtype: str) -> str:
    from rosbags.typesys import Stores, TypesysError, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    try:
        text, _ = store.generate_msgdef(_normalised(msgtype), ros_version=2)
    except (KeyError, TypesysError):
        raise BagError(f'no message definition found for type {msgtype!r}') from None
    return text


@cache
def type_hash(msgtype: str) -> str:
    """The RIHS01 type hash of a Jazzy message type, from rosbags' typestore ('' when unknown)."""
    from rosbags.typesys import Stores, TypesysError, get_typestore

    try:
        return get_typestore(Stores.ROS2_JAZZY).hash_rihs01(_normalised(msgtype))
    except (KeyError, TypesysError):
        return ''


def _normalised(msgtype: str) -> str:
    package, name = _split_type(msgtype)
    return f'{package}/msg/{name}'
