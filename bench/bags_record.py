"""Recording benchmark (flop_ros.bags, flop_recorder).

- Writer throughput: `BagWriter.write` of 100,000 serialized PoseStamped (the suite's commonest
  message, 84 bytes of CDR), without and with zstd chunks; messages/s, MB/s, microseconds per message.
- The recorder as a user runs it: `flop_recorder` (console script, fresh process, every topic of its
  namespace) beside a publisher process that sends pre-serialized messages on loopback
  (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), bounded in time, then SIGINT:
  - the suite's default rates (driver 250 Hz: tip_pose, state, applied_pressure, applied_wrench, /clock;
    controller pressure_command and observer estimated_wrench 250 Hz; scenario tip_setpoint 250 Hz;
    backbone and markers 30 Hz; diagnostics 1 Hz) for 10 s;
  - 10 PoseStamped topics at 1 kHz each for 5 s.
  Loss = messages published - messages in the bag; recorder CPU = its process CPU time while the
  publisher ran, in cores (1.0 = one core busy).
- SIGKILL: the recorder killed while recording 1 kHz; `flop_bag repair` recovers the bag; data lost =
  wall time of the kill - receive time of the last recovered message (target <= 0.5 s).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent
#: targets: writer messages/s; recorder cores at the suite's rates and at 10 x 1 kHz; data lost on SIGKILL [s]
WRITER_RATE, CPU_SUITE, CPU_LOAD, KILL_LOSS = 20_000.0, 0.15, 0.5, 0.5
NS = '/bench_rec'
#: (topic, type, rate [Hz]) of the suite at its default rates
SUITE_TOPICS = [
    ('tip_pose', 'geometry_msgs/msg/PoseStamped', 250.0),
    ('state', 'sensor_msgs/msg/JointState', 250.0),
    ('applied_pressure', 'std_msgs/msg/Float64MultiArray', 250.0),
    ('applied_wrench', 'geometry_msgs/msg/WrenchStamped', 250.0),
    ('/clock', 'rosgraph_msgs/msg/Clock', 250.0),
    ('pressure_command', 'std_msgs/msg/Float64MultiArray', 250.0),
    ('estimated_wrench', 'geometry_msgs/msg/WrenchStamped', 250.0),
    ('tip_setpoint', 'geometry_msgs/msg/PointStamped', 250.0),
    ('backbone', 'nav_msgs/msg/Path', 30.0),
    ('markers', 'visualization_msgs/msg/MarkerArray', 30.0),
    ('diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 1.0),
]
LOAD_TOPICS = [(f'load_{i}', 'geometry_msgs/msg/PoseStamped', 1000.0) for i in range(10)]


def verdict(ok: bool) -> str:
    return 'PASS' if ok else 'MISS'


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('ROS_DOMAIN_ID', '42')
    config = Path(__file__).resolve().parents[1] / 'config' / 'fastdds_localhost.xml'
    if config.is_file():
        env.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(config))
    return env


def _sample(msgtype: str) -> object:
    """A message of `msgtype` sized like the suite's (3 inputs, 6 states, 21 backbone points)."""
    from flop_ros.nodes.bag_topics import message_class

    msg = message_class(msgtype)()
    if msgtype.endswith('JointState'):
        msg.name = [f'm0_{p}_{a}' for p in ('mid', 'tip') for a in 'xyz']
        msg.position = [0.01] * 6
        msg.velocity = [0.0] * 6
    elif msgtype.endswith('Float64MultiArray'):
        msg.data = [50e3, 60e3, 70e3]
    elif msgtype.endswith('Path'):
        msg.poses = [message_class('geometry_msgs/msg/PoseStamped')() for _ in range(21)]
    elif msgtype.endswith('MarkerArray'):
        marker = message_class('visualization_msgs/msg/Marker')()
        marker.points = [message_class('geometry_msgs/msg/Point')() for _ in range(21)]
        msg.markers = [marker]
    elif msgtype.endswith('DiagnosticArray'):
        status = message_class('diagnostic_msgs/msg/DiagnosticStatus')()
        status.values = [message_class('diagnostic_msgs/msg/KeyValue')(key=f'k{i}', value='1.0') for i in range(8)]
        msg.status = [status]
    return msg


def publish_main(spec_json: str, duration: float) -> int:
    """The publisher process: wait for the recorder on every topic, publish at the given rates, print counts."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message

    from flop_ros.nodes.bag_topics import message_class

    spec = json.loads(spec_json)
    rclpy.init()
    node = rclpy.create_node('bench_publisher', namespace=NS)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = [(node.create_publisher(message_class(t), name, qos), serialize_message(_sample(t)), 1.0 / rate)
            for name, t, rate in spec]
    deadline = time.monotonic() + 30.0
    while any(p.get_subscription_count() == 0 for p, _, _ in pubs) and time.monotonic() < deadline:
        time.sleep(0.01)
    print('publishing', flush=True)
    counts = [0] * len(pubs)
    t0 = time.monotonic()
    due = [t0] * len(pubs)
    while True:
        now = time.monotonic()
        if now - t0 >= duration:
            break
        for k, (pub, data, period) in enumerate(pubs):
            while due[k] <= now:
                pub.publish(data)
                counts[k] += 1
                due[k] += period
        time.sleep(max(0.0, min(due) - time.monotonic()))
    for pub, _, _ in pubs:
        pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
    print(json.dumps({'published': sum(counts), 'seconds': time.monotonic() - t0}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def _start_recorder(bag: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen([str(BIN / 'flop_recorder'), '--ros-args', '-p', f'output:={bag}', '-r', f'__ns:={NS}'],
                            env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)


def _stop(proc: subprocess.Popen[bytes]) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5)
    return int(proc.returncode)


def run_recorder_load(label: str, topics: list[tuple[str, str, float]], duration: float, cpu_target: float,
                      workdir: Path) -> None:
    import psutil

    from flop_ros.bags import open_bag

    bag = workdir / label.replace(' ', '_')
    recorder = _start_recorder(bag)
    publisher = subprocess.Popen([sys.executable, '-m', 'bench.bags_record', 'publish', json.dumps(topics),
                                  str(duration)], env=_env(), stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                 start_new_session=True, cwd=Path(__file__).resolve().parents[1])
    rec = psutil.Process(recorder.pid)
    try:
        assert publisher.stdout is not None
        publisher.stdout.readline()  # 'publishing': the recorder has subscribed to every topic
        cpu0, t0 = sum(rec.cpu_times()[:2]), time.monotonic()
        out, _ = publisher.communicate(timeout=duration + 60.0)
        cpu1, t1 = sum(rec.cpu_times()[:2]), time.monotonic()
    finally:
        if publisher.poll() is None:
            os.killpg(publisher.pid, signal.SIGKILL)
        code = _stop(recorder)
    published = json.loads(out.decode().strip().splitlines()[-1])['published']
    recorded = open_bag(bag).message_count if code == 0 else 0
    cores = (cpu1 - cpu0) / (t1 - t0)
    rate = published / duration
    print(f'  {label:<28} {rate:8.0f} msg/s  published {published:6d}  recorded {recorded:6d}  '
          f'lost {published - recorded:4d}  recorder CPU {cores:5.2f} cores (target <= {cpu_target:g})  '
          f'{verdict(published == recorded and cores <= cpu_target)}')


def run_writer_throughput(workdir: Path) -> None:
    from rosbags.typesys import Stores, get_typestore

    from flop_ros.bags import BagWriter

    store = get_typestore(Stores.ROS2_JAZZY)
    data = bytes(store.serialize_cdr(store.types['geometry_msgs/msg/PoseStamped'](
        store.types['std_msgs/msg/Header'](store.types['builtin_interfaces/msg/Time'](0, 0), 'flop_base'),
        store.types['geometry_msgs/msg/Pose'](store.types['geometry_msgs/msg/Point'](0.0, 0.0, 0.045),
                                              store.types['geometry_msgs/msg/Quaternion'](0.0, 0.0, 0.0, 1.0))),
        'geometry_msgs/msg/PoseStamped'))
    n = 100_000
    for compression in ('none', 'zstd'):
        t0 = time.perf_counter()
        with BagWriter(workdir / f'writer_{compression}', compression=compression) as writer:
            topic = writer.add_topic('/tip_pose', 'geometry_msgs/msg/PoseStamped')
            for i in range(n):
                writer.write(topic, 1_000_000 * i, data)
        seconds = time.perf_counter() - t0
        size = next((workdir / f'writer_{compression}').glob('*.mcap')).stat().st_size
        print(f'  BagWriter {compression:<5} {n / seconds:9.0f} msg/s  {n * len(data) / seconds / 1e6:6.1f} MB/s  '
              f'{seconds / n * 1e6:5.1f} us/msg  file {size / 1e6:5.2f} MB for {n * len(data) / 1e6:.2f} MB  '
              f'(target >= {WRITER_RATE:.0f} msg/s) {verdict(n / seconds >= WRITER_RATE)}')


def run_sigkill(workdir: Path) -> None:
    from flop_ros.bags import iter_messages, repair_bag

    bag = workdir / 'killed'
    recorder = _start_recorder(bag)
    publisher = subprocess.Popen([sys.executable, '-m', 'bench.bags_record', 'publish',
                                  json.dumps(LOAD_TOPICS[:1]), '6.0'], env=_env(), stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL, start_new_session=True,
                                 cwd=Path(__file__).resolve().parents[1])
    try:
        deadline = time.monotonic() + 40.0
        mcap_file = bag / f'{bag.name}_0.mcap'
        while time.monotonic() < deadline and not (mcap_file.is_file() and mcap_file.stat().st_size > 100_000):
            time.sleep(0.05)
        killed_at = time.time_ns()
        os.killpg(recorder.pid, signal.SIGKILL)
        recorder.wait(timeout=5)
    finally:
        os.killpg(publisher.pid, signal.SIGKILL)
        publisher.wait(timeout=5)
        _stop(recorder)
    report = repair_bag(bag)
    last = max((m.log_time_ns for m in iter_messages(bag)), default=0)
    lost = (killed_at - last) / 1e9
    print(f'  SIGKILL at 1 kHz: recovered {report.message_count} messages, data lost {lost:.3f} s '
          f'(target <= {KILL_LOSS:g} s) {verdict(lost <= KILL_LOSS)}')


def run() -> None:
    with tempfile.TemporaryDirectory(prefix='flop_bench_bags_') as tmp:
        workdir = Path(tmp)
        print('writer (in process, no ROS):')
        run_writer_throughput(workdir)
        print('flop_recorder process beside a publisher process (loopback):')
        run_recorder_load('suite default rates 10 s', SUITE_TOPICS, 10.0, CPU_SUITE, workdir)
        run_recorder_load('10 topics x 1 kHz 5 s', LOAD_TOPICS, 5.0, CPU_LOAD, workdir)
        run_sigkill(workdir)


if __name__ == '__main__':
    if len(sys.argv) == 4 and sys.argv[1] == 'publish':
        sys.exit(publish_main(sys.argv[2], float(sys.argv[3])))
    run()
