"""flop_foxglove at the protocol level: a WebSocket client subscribes to tip_pose and decodes the CDR it gets.

The client speaks the Foxglove WebSocket protocol itself (the `websockets` package): it reads the
server's `advertise` (topic, `cdr` encoding, `ros2msg` schema), sends `subscribe`, and takes the binary
`messageData` frames (opcode 1, subscription id, log time, payload), whose payload rclpy deserializes
into the PoseStamped that the running driver published (the same stamp and pose a ROS subscriber got).
"""

from __future__ import annotations

import asyncio
import json
import struct

from geometry_msgs.msg import PoseStamped
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message

from flop_ros.bags.definitions import message_definition
from flop_ros.nodes.foxglove_bridge import FoxgloveBridge
from flop_ros.testing import wait_for

SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA = 0x01
TIMEOUT = 30.0


async def receive_tip_poses(url: str, count: int) -> tuple[dict, list[bytes]]:
    """Connect, find /tip_pose in the advertisements, subscribe, return (its channel, `count` payloads)."""
    from websockets.asyncio.client import connect

    async with connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        channel = None
        while channel is None:
            frame = await ws.recv()
            if isinstance(frame, str):
                op = json.loads(frame)
                if op.get('op') == 'advertise':
                    channel = next((c for c in op['channels'] if c['topic'] == '/tip_pose'), None)
        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [{'id': 7, 'channelId': channel['id']}]}))
        payloads: list[bytes] = []
        while len(payloads) < count:
            frame = await ws.recv()
            if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                subscription, _log_time = struct.unpack_from('<IQ', frame, 1)
                assert subscription == 7
                payloads.append(frame[13:])
        return channel, payloads


def test_a_protocol_client_decodes_the_tip_pose_the_driver_published(ros, launcher):
    launcher.start('stiff_flop_driver', {'rate_hz': 50.0})
    bridge = ros.add(FoxgloveBridge(context=ros.context, parameter_overrides=[Parameter('port', value=0)]))
    poses = ros.collect(PoseStamped, 'tip_pose', depth=1000)
    wait_for(lambda: len(poses) > 0 and '/tip_pose' in bridge.relays, 60.0, 'the driver publishing, relayed')
    channel, payloads = asyncio.run(asyncio.wait_for(
        receive_tip_poses(f'ws://127.0.0.1:{bridge.port}', 5), TIMEOUT))

    assert channel['encoding'] == 'cdr' and channel['schemaEncoding'] == 'ros2msg'
    assert channel['schemaName'] == 'geometry_msgs/msg/PoseStamped'
    assert channel['schema'] == message_definition('geometry_msgs/msg/PoseStamped')
    decoded = [deserialize_message(p, PoseStamped) for p in payloads]

    def stamps() -> set[tuple[int, int]]:
        return {(m.header.stamp.sec, m.header.stamp.nanosec) for m in poses.messages}
    wait_for(lambda: {(m.header.stamp.sec, m.header.stamp.nanosec) for m in decoded} <= stamps(), 10.0,
             'the ROS subscriber to have the same messages')
    by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in poses.messages}
    for msg in decoded:
        assert msg == by_stamp[(msg.header.stamp.sec, msg.header.stamp.nanosec)]
        assert msg.header.frame_id == 'flop_base'
    assert bridge.relays['/tip_pose'].messages >= 5


def test_a_topic_whose_publishers_go_is_unadvertised_and_comes_back(ros):
    bridge = ros.add(FoxgloveBridge(context=ros.context, parameter_overrides=[
        Parameter('port', value=0), Parameter('discovery_period', value=0.05)]))
    helper = ros.node('fake_driver')
    publisher = helper.create_publisher(PoseStamped, 'tip_pose', 10)
    wait_for(lambda: '/tip_pose' in bridge.relays, 10.0, 'the topic relayed')
    helper.destroy_publisher(publisher)
    wait_for(lambda: '/tip_pose' not in bridge.relays, 10.0, 'the topic dropped')
    helper.create_publisher(PoseStamped, 'tip_pose', 10)
    wait_for(lambda: '/tip_pose' in bridge.relays, 10.0, 'the topic relayed again')
