"""Small bags built without ROS (rosbags' Jazzy typestore serialises the messages) for the bag tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore

from flop_ros.bags import BagWriter

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
_INFINITE = {'sec': 9223372036, 'nsec': 854775807}
RELIABLE_QOS = {'history': 'keep_last', 'depth': 10, 'reliability': 'reliable', 'durability': 'volatile',
                'deadline': _INFINITE, 'lifespan': _INFINITE, 'liveliness': 'automatic',
                'liveliness_lease_duration': _INFINITE, 'avoid_ros_namespace_conventions': False}
POSE = 'geometry_msgs/msg/PoseStamped'
PRESSURE = 'std_msgs/msg/Float64MultiArray'
T0_NS = 1_700_000_000_000_000_000


def pose_bytes(i: int) -> bytes:
    """A serialized PoseStamped whose x and stamp encode i."""
    t = TYPESTORE.types
    msg = t[POSE](t['std_msgs/msg/Header'](t['builtin_interfaces/msg/Time'](i, 0), 'flop_base'),
                  t['geometry_msgs/msg/Pose'](t['geometry_msgs/msg/Point'](float(i), 0.5, 0.25),
                                              t['geometry_msgs/msg/Quaternion'](0.0, 0.0, 0.0, 1.0)))
    return bytes(TYPESTORE.serialize_cdr(msg, POSE))


def pressure_bytes(i: int) -> bytes:
    """A serialized Float64MultiArray of three pressures [Pa] that encode i."""
    t = TYPESTORE.types
    layout = t['std_msgs/msg/MultiArrayLayout']([], 0)
    msg = t[PRESSURE](layout, np.array([1e3 * i, 2e3, 3e3], dtype=np.float64))
    return bytes(TYPESTORE.serialize_cdr(msg, PRESSURE))


def corrupt_a_chunk(bag: Path) -> None:
    """Flip 64 bytes a third of the way into the bag's MCAP file (inside a chunk; the index stays intact)."""
    mcap_file = next(bag.glob('*.mcap'))
    data = bytearray(mcap_file.read_bytes())
    for k in range(len(data) // 3, len(data) // 3 + 64):
        data[k] ^= 0x5A
    mcap_file.write_bytes(bytes(data))


def write_sample_bag(path: Path, n: int = 100, period_ns: int = 10_000_000, compression: str = 'none',
                     **writer_options: float) -> dict[str, list[bytes]]:
    """A bag of n PoseStamped on /tip_pose and n pressures on /pressure_command, `period_ns` apart.

    Returns the serialized messages written per topic, in order.
    """
    written: dict[str, list[bytes]] = {'/tip_pose': [], '/pressure_command': []}
    with BagWriter(path, compression=compression, **writer_options) as writer:  # type: ignore[arg-type]
        pose = writer.add_topic('/tip_pose', POSE, offered_qos_profiles=[RELIABLE_QOS])
        pressure = writer.add_topic('/pressure_command', PRESSURE, offered_qos_profiles=[RELIABLE_QOS])
        for i in range(n):
            for topic, topic_id, data in (('/tip_pose', pose, pose_bytes(i)),
                                          ('/pressure_command', pressure, pressure_bytes(i))):
                writer.write(topic_id, T0_NS + i * period_ns, data)
                written[topic].append(data)
    return written
