"""Discovery canary (DESIGN.md section 7): a new process is heard quickly with the shipped Fast DDS profile.

A tiny publisher process stamps each message with the monotonic time (system-wide on Linux) at which it
created its node; the test measures from there to the first message it receives, so the child's
interpreter start-up (seconds on a loaded machine) is not counted, only discovery and delivery.
The profile re-announces every 0.5 s, so a participant whose first announcements were missed is
found within about half a second: under load 7-10 on 2 cores the worst of 14 trials was 0.9 s, while
Fast DDS's 3 s announcement period made 4 of 11 trials take 3.1-3.4 s. The bound lies between the two.
"""

import os
import sys

from std_msgs.msg import Float64MultiArray

from flop_ros.testing import NodeProcess
from test.integration.conftest import CONFIG

DISCOVERY_BOUND = 2.5  # [s] from the publisher's node creation to the first message received
START_TIMEOUT = 60.0  # [s] for the child's imports and first message (a loaded machine)

CHILD = '''
import signal, threading, time
import rclpy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64MultiArray
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
stop = threading.Event()
signal.signal(signal.SIGINT, lambda *_: stop.set())
created = time.monotonic()
node = rclpy.create_node('discovery_canary_publisher')
publisher = node.create_publisher(Float64MultiArray, 'discovery_canary', 10)
end = created + 120.0
while not stop.wait(0.02) and time.monotonic() < end:
    publisher.publish(Float64MultiArray(data=[created, time.monotonic()]))
node.destroy_node()
rclpy.try_shutdown()
'''


def test_a_new_process_is_discovered_within_seconds_with_the_shipped_profile(ros, tmp_path):
    profile = str(CONFIG / 'fastdds_localhost.xml')
    assert os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] == profile, 'the test process runs without the profile'
    received = ros.collect(Float64MultiArray, 'discovery_canary')
    child = NodeProcess([sys.executable, '-c', CHILD], tmp_path / 'canary.log',
                        {**os.environ, 'FASTRTPS_DEFAULT_PROFILES_FILE': profile})
    try:
        first = received.wait_count(1, START_TIMEOUT)[0]
        latency = received.times[0] - first.data[0]
    finally:
        code = child.stop()
    assert code == 0, child.output()
    assert 0.0 < latency < DISCOVERY_BOUND, f'first message {latency:.2f} s after the publisher was created'
