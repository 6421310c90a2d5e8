"""Suite-like bags without ROS: rosbag2 directories (MCAP, CDR, Jazzy types) written from arrays or a model run.

`write_suite_bag` writes what a suite run publishes (DESIGN.md section 4: tip_pose, state,
applied_pressure, pressure_command, the wrenches, tip_setpoint, backbone, diagnostics and /clock) from a
`SuiteRecording`, the arrays of each topic. Tests build a recording by hand to have known answers;
`simulate_run` builds one from the model (known parameters, a pressure and tip-load profile, optional
measurement noise) for identification tests, benchmarks and sample bags.

    python -m flop_ros.bags.synthetic OUT_DIR [--duration 20] [--rate 500] [--noise 0.0001]
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flop_ros.bags.analyze import SUITE_TOPICS

Array = NDArray[np.float64]
Profile = Callable[[float], ArrayLike]

BASE_FRAME = 'flop_base'
DRIVER_STATUS = 'stiff_flop_driver: simulation'


@dataclass
class Series:
    """One topic's samples: sim times t [s], shape (n,), and values, shape (n, k) (SI units)."""

    t: NDArray[Any]
    values: NDArray[Any]

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).ravel()
        self.values = np.asarray(self.values, dtype=float).reshape(len(self.t), -1)


@dataclass
class SuiteRecording:
    """The topics of one suite run (DESIGN.md section 4); None leaves a topic out of the bag.

    Attributes:
        tip_pose: tip position [m] and orientation quaternion (x, y, z, w), k = 7.
        state: q then q_dot, k = 2 n_q, named by `state_names`.
        applied_pressure, pressure_command: flattened pressures [Pa], k = 3 n_modules.
        applied_wrench, external_wrench, estimated_wrench, wrench_setpoint: force [N], torque [N m], k = 6.
        tip_setpoint: [m], k = 3.
        backbone: points along the arm [m], k = 3 n_points (flattened (n_points, 3)).
        diagnostics: driver KeyValues per 1 Hz sample: times [s] and a dict per sample.
        realtime_factor: sim seconds per log (wall) second; log time = start + t / realtime_factor.
        clock: publish /clock at every tip_pose sample.
    """

    tip_pose: Series | None = None
    state: Series | None = None
    state_names: list[str] = field(default_factory=list)
    applied_pressure: Series | None = None
    pressure_command: Series | None = None
    applied_wrench: Series | None = None
    external_wrench: Series | None = None
    estimated_wrench: Series | None = None
    wrench_setpoint: Series | None = None
    tip_setpoint: Series | None = None
    backbone: Series | None = None
    diagnostics: list[tuple[float, dict[str, str]]] = field(default_factory=list)
    realtime_factor: float = 1.0
    clock: bool = True


def write_suite_bag(path: Path | str, rec: SuiteRecording, *, namespace: str = '',
                    start_ns: int = 1_700_000_000 * 10**9, compress: bool = False) -> Path:
    """Write a recording as a rosbag2 directory (version 9, MCAP, CDR), the layout a suite recorder writes.

    Args:
        path: the bag directory to create (must not exist).
        rec: the topics.
        namespace: prefix of every suite topic ('' or e.g. '/arm1'); /clock stays global.
        start_ns: log time of sim time 0 [ns].
        compress: zstd chunk compression.

    Returns:
        The bag directory.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    rtf = float(rec.realtime_factor)
    if not (math.isfinite(rtf) and rtf > 0.0):
        msg = f'`realtime_factor` must be a positive number, got {rec.realtime_factor!r}'
        raise ValueError(msg)
    streams: list[tuple[str, str, NDArray[np.int64], list[bytes]]] = []
    prefix = namespace.rstrip('/')
    for role, msgtype in SUITE_TOPICS.items():
        series = getattr(rec, role, None)  # diagnostics and /clock are written below
        if not isinstance(series, Series) or len(series.t) == 0:
            continue
        payloads = _payloads(store, role, series, rec.state_names)
        streams.append((f'{prefix}/{role}', msgtype, _log_ns(series.t, start_ns, rtf), payloads))
    if rec.clock and rec.tip_pose is not None:
        t = rec.tip_pose.t
        clock = _template_payloads(store, 'rosgraph_msgs/msg/Clock', _clock(store, 0.0), t, np.empty((len(t), 0)))
        streams.append(('/clock', 'rosgraph_msgs/msg/Clock', _log_ns(t, start_ns, rtf), clock))
    if rec.diagnostics:
        t = np.array([d[0] for d in rec.diagnostics])
        streams.append((f'{prefix}/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', _log_ns(t, start_ns, rtf),
                        [bytes(store.serialize_cdr(_diagnostic(store, ti, kv), 'diagnostic_msgs/msg/DiagnosticArray'))
                         for ti, kv in rec.diagnostics]))
    out = Path(path)
    writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
    if compress:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer:
        conns = [writer.add_connection(topic, msgtype, typestore=store) for topic, msgtype, _, _ in streams]
        log = np.concatenate([s[2] for s in streams])
        which = np.concatenate([np.full(len(s[2]), i) for i, s in enumerate(streams)])
        index = np.concatenate([np.arange(len(s[2])) for s in streams])
        for k in np.argsort(log, kind='stable').tolist():
            writer.write(conns[which[k]], int(log[k]), streams[which[k]][3][index[k]])
    return out


def _log_ns(t: Array, start_ns: int, rtf: float) -> NDArray[np.int64]:
    return start_ns + np.round(np.asarray(t) / rtf * 1e9).astype(np.int64)


def _stamp(store: Any, t: float) -> Any:
    ns = int(round(t * 1e9))
    return store.types['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)


def _header(store: Any, t: float) -> Any:
    return store.types['std_msgs/msg/Header'](stamp=_stamp(store, t), frame_id=BASE_FRAME)


def _clock(store: Any, t: float) -> Any:
    return store.types['rosgraph_msgs/msg/Clock'](clock=_stamp(store, t))


def _first_message(store: Any, role: str, row: Array, t: float, names: Sequence[str]) -> Any:
    types = store.types
    vec = types['geometry_msgs/msg/Vector3']
    if role == 'tip_pose':
        pose = types['geometry_msgs/msg/Pose'](position=types['geometry_msgs/msg/Point'](*row[:3]),
                                               orientation=types['geometry_msgs/msg/Quaternion'](*row[3:7]))
        return types['geometry_msgs/msg/PoseStamped'](header=_header(store, t), pose=pose)
    if role.endswith('wrench') or role == 'wrench_setpoint':
        wrench = types['geometry_msgs/msg/Wrench'](force=vec(*row[:3]), torque=vec(*row[3:6]))
        return types['geometry_msgs/msg/WrenchStamped'](header=_header(store, t), wrench=wrench)
    if role == 'tip_setpoint':
        return types['geometry_msgs/msg/PointStamped'](header=_header(store, t),
                                                       point=types['geometry_msgs/msg/Point'](*row[:3]))
    if role in ('applied_pressure', 'pressure_command'):
        layout = types['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0)
        return types['std_msgs/msg/Float64MultiArray'](layout=layout, data=np.asarray(row, dtype=float))
    msg = f'no template for {role}'
    raise ValueError(msg)


def _payloads(store: Any, role: str, series: Series, names: Sequence[str]) -> list[bytes]:
    msgtype = SUITE_TOPICS[role]
    if role == 'state':
        n_q = len(names)
        if series.values.shape[1] != 2 * n_q:
            msg = f'`state` must have 2 len(state_names) = {2 * n_q} values per sample, got {series.values.shape[1]}'
            raise ValueError(msg)
        make = store.types['sensor_msgs/msg/JointState']
        return [bytes(store.serialize_cdr(make(header=_header(store, t), name=list(names), position=row[:n_q],
                                               velocity=row[n_q:], effort=np.empty(0)), msgtype))
                for t, row in zip(series.t.tolist(), series.values, strict=True)]
    if role == 'backbone':
        types = store.types
        pose = types['geometry_msgs/msg/Pose']
        quat = types['geometry_msgs/msg/Quaternion'](0.0, 0.0, 0.0, 1.0)
        out = []
        for t, row in zip(series.t.tolist(), series.values, strict=True):
            poses = [types['geometry_msgs/msg/PoseStamped'](header=_header(store, t),
                                                            pose=pose(position=types['geometry_msgs/msg/Point'](*p),
                                                                      orientation=quat))
                     for p in row.reshape(-1, 3).tolist()]
            out.append(bytes(store.serialize_cdr(types['nav_msgs/msg/Path'](header=_header(store, t), poses=poses),
                                                 msgtype)))
        return out
    first = _first_message(store, role, series.values[0], float(series.t[0]), names)
    stamps = series.t if msgtype != 'std_msgs/msg/Float64MultiArray' else None
    return _template_payloads(store, msgtype, first, stamps, series.values)


def _template_payloads(store: Any, msgtype: str, first: Any, stamps: Array | None, values: Array) -> list[bytes]:
    """Payloads of messages laid out like `first` (same strings and lengths).

    Each is the serialisation of `first` with the message's stamp (bytes 4..12) and float64 tail patched
    in: the layout `columns.decode_numeric` reads.
    """
    template = np.frombuffer(bytes(store.serialize_cdr(first, msgtype)), dtype=np.uint8)
    n, k = values.shape
    block = np.tile(template, (n, 1))
    if stamps is not None:
        ns = np.round(np.asarray(stamps) * 1e9).astype(np.int64)
        st = np.empty(n, dtype=[('sec', '<i4'), ('nanosec', '<u4')])
        st['sec'], st['nanosec'] = ns // 10**9, ns % 10**9
        block[:, 4:12] = st.view(np.uint8).reshape(n, 8)
    if k:
        block[:, len(template) - 8 * k:] = np.ascontiguousarray(values, dtype='<f8').view(np.uint8).reshape(n, 8 * k)
    return [row.tobytes() for row in block]


def _diagnostic(store: Any, t: float, values: dict[str, str]) -> Any:
    types = store.types
    status = types['diagnostic_msgs/msg/DiagnosticStatus'](
        level=0, name=DRIVER_STATUS, message='running', hardware_id='flop_ros',
        values=[types['diagnostic_msgs/msg/KeyValue'](key=k, value=v) for k, v in values.items()])
    return types['diagnostic_msgs/msg/DiagnosticArray'](header=_header(store, t), status=[status])


# --- a model run -------------------------------------------------------------------------------

@dataclass(frozen=True)
class RunSettings:
    """How `simulate_run` drives the model, as the driver would (DESIGN.md section 4 parameters).

    Attributes:
        rate_hz: publish rate of tip_pose, state, pressures and wrenches [Hz].
        dt: internal step [s].
        actuator_time_constant: first-order lag from commanded to applied pressure [s] (0: none).
        points_per_module, shear, method, damping: the model form (RitzDynamics options; 'lumped' keeps the
            shipped sample bags as recorded).
        noise_std: white noise added to the published tip position and q [m] (the measurement).
        wrench_noise_std: white noise of the synthetic estimated_wrench around the applied one [N, N m].
        visual_rate_hz: backbone rate [Hz] (0: no backbone).
        realtime_factor: sim seconds per log second of the written bag.
        seed: noise seed.
    """

    rate_hz: float = 500.0
    dt: float = 1e-3
    actuator_time_constant: float = 0.02
    points_per_module: int = 3
    shear: bool = False
    damping: str = 'lumped'
    method: str = 'rosenbrock2'
    noise_std: float = 0.0
    wrench_noise_std: float = 0.0
    visual_rate_hz: float = 10.0
    realtime_factor: float = 1.0
    seed: int = 0


def simulate_run(modules: Sequence[Any], duration: float, pressure: Profile, tip_force: Profile | None = None,
                 setpoint: Profile | None = None, settings: RunSettings | None = None,
                 gravity: ArrayLike = (0.0, 0.0, 9.81), stretch_softening: bool = True) -> SuiteRecording:
    """Run the model on a commanded pressure (and tip force) profile and sample it as the driver publishes.

    Args:
        modules: ModuleParams per module (the "true" parameters).
        duration: simulated time [s].
        pressure: t -> commanded pressures [Pa], shape (3 n_modules,).
        tip_force: t -> tip force in flop_base [N], shape (3,); None: no load.
        setpoint: t -> tip setpoint [m], shape (3,); None: no tip_setpoint topic.
        settings: rates, lag, form, noise.
        gravity, stretch_softening: as Manipulator.

    Returns:
        The recording; starts at rest in the equilibrium of the inputs at t = 0.

    Raises:
        DynamicsError: the model failed (see its message).
    """
    from flop_ros.model import DynamicsError, Manipulator, RitzDynamics

    cfg = settings or RunSettings()
    robot = Manipulator(list(modules), gravity=gravity, stretch_softening=stretch_softening)
    dyn = RitzDynamics(robot, cfg.points_per_module, cfg.method, shear=cfg.shear,  # type: ignore[arg-type]
                       damping=cfg.damping)  # type: ignore[arg-type]
    force_of = tip_force or (lambda t: (0.0, 0.0, 0.0))
    n_in = robot.n_inputs
    applied = np.asarray(pressure(0.0), dtype=float).reshape(n_in).copy()
    eq = dyn.equilibrium(applied, np.asarray(force_of(0.0), dtype=float))
    if not eq.converged:
        msg = f'no initial equilibrium: {eq.message}'
        raise DynamicsError(msg)
    dyn.reset(eq.q)
    per_period = max(1, round(1.0 / (cfg.rate_hz * cfg.dt)))
    n_periods = int(math.floor(duration / (per_period * cfg.dt) + 1e-9)) + 1
    visual_every = max(1, round(cfg.rate_hz / cfg.visual_rate_hz)) if cfg.visual_rate_hz > 0 else 0
    lag = math.exp(-cfg.dt / cfg.actuator_time_constant) if cfg.actuator_time_constant > 0 else 0.0
    n_q = dyn.system.n_q
    t_pub = np.arange(n_periods) * per_period * cfg.dt
    tip, state = np.empty((n_periods, 7)), np.empty((n_periods, 2 * n_q))
    applied_out, command_out = np.empty((n_periods, n_in)), np.empty((n_periods, n_in))
    wrench = np.zeros((n_periods, 6))
    bones: list[Array] = []
    force = np.asarray(force_of(0.0), dtype=float).reshape(3)
    for k in range(n_periods):
        t = float(t_pub[k])
        command = np.asarray(pressure(t), dtype=float).reshape(n_in)
        tip[k, :3], tip[k, 3:] = dyn.tip_position, dyn.tip_orientation
        state[k, :n_q], state[k, n_q:] = dyn.q, dyn.v
        # as stiff_flop_driver publishes: the applied pressure of the last step, the load of the period that ends here
        applied_out[k], command_out[k], wrench[k, :3] = applied, command, force
        force = np.asarray(force_of(t), dtype=float).reshape(3)
        if visual_every and k % visual_every == 0:
            bones.append(dyn.backbone(20).ravel())
        if k == n_periods - 1:
            break
        for _ in range(per_period):  # the driver's step: actuator lag first, then the dynamics
            applied = command + lag * (applied - command)
            dyn.step(cfg.dt, applied, force)
        if dyn.status == 'failed':
            raise DynamicsError(dyn.message)
    rng = np.random.default_rng(cfg.seed)
    if cfg.noise_std > 0.0:
        tip[:, :3] += rng.normal(0.0, cfg.noise_std, (n_periods, 3))
        state[:, :n_q] += rng.normal(0.0, cfg.noise_std, (n_periods, n_q))
    estimated = wrench + (rng.normal(0.0, cfg.wrench_noise_std, wrench.shape) if cfg.wrench_noise_std > 0 else 0.0)
    every_second = np.flatnonzero(np.diff(np.floor(t_pub), prepend=-1.0) > 0)
    diagnostics = [(float(t_pub[k]), {'status': 'running', 'sim_time': f'{t_pub[k]:.6g}',
                                      'realtime_factor': f'{cfg.realtime_factor:g}',
                                      'realtime_factor_target': f'{cfg.realtime_factor:g}',
                                      'steps': str(k * per_period), 'missed_periods': '0', 'rejected_commands': '0'})
                   for k in every_second.tolist()]
    return SuiteRecording(
        tip_pose=Series(t_pub, tip), state=Series(t_pub, state), state_names=dyn.system.state_names(),
        applied_pressure=Series(t_pub, applied_out), pressure_command=Series(t_pub, command_out),
        applied_wrench=Series(t_pub, wrench), external_wrench=Series(t_pub, wrench),
        estimated_wrench=Series(t_pub, estimated),
        tip_setpoint=None if setpoint is None else Series(t_pub, np.array([setpoint(t) for t in t_pub.tolist()])),
        backbone=Series(t_pub[::visual_every], np.array(bones)) if visual_every else None,
        diagnostics=diagnostics, realtime_factor=cfg.realtime_factor)


def staircase(levels: ArrayLike, hold: float) -> Profile:
    """A profile t -> levels[i] for t in [i hold, (i + 1) hold), the last level after; levels (n_steps, k)."""
    table = np.asarray(levels, dtype=float)
    table = table.reshape(len(table), -1)

    def at(t: float) -> Array:
        out: Array = table[min(int(t // hold), len(table) - 1)]
        return out
    return at


#: the identification plant of the tests and the benchmark: E +10 %, A_p -5 %, damping +30 % of Table I
PLANT_FACTORS = {'E': 1.10, 'pressure_area': 0.95, 'damping': 1.30}
#: the same plant with the suite's Kelvin-Voigt damping: retardation time +30 %
KELVIN_VOIGT_PLANT_FACTORS = {'E': 1.10, 'pressure_area': 0.95, 'retardation_time': 1.30}


def identification_plant_bag(path: Path, factors: Mapping[str, float] = PLANT_FACTORS) -> Path:
    """A suite bag of one Table I module scaled by `factors` on the staircase.

    `factors` scale E, pressure_area and either 'damping' (both mu, the lumped law) or 'retardation_time'
    (the Kelvin-Voigt law). The run of `identification_profile` at 250 Hz behind a 10 ms pressure lag, with
    20 um tip noise; the bag `flop_identify` should recover `factors` from. Returns the bag directory.
    """
    from flop_ros.model import ModuleParams
    nominal = ModuleParams.stiff_flop()
    true = replace(nominal, youngs_modulus=nominal.youngs_modulus * factors['E'],
                   pressure_area=nominal.pressure_area * factors['pressure_area'],
                   damping_linear=nominal.damping_linear * factors.get('damping', 1.0),
                   damping_angular=nominal.damping_angular * factors.get('damping', 1.0),
                   retardation_time=nominal.retardation_time * factors.get('retardation_time', 1.0))
    pressure, force, duration = identification_profile()
    law = 'kelvin_voigt' if 'retardation_time' in factors else 'lumped'
    rec = simulate_run([true], duration, pressure, force,
                       settings=RunSettings(rate_hz=250.0, actuator_time_constant=0.01, noise_std=2e-5,
                                            visual_rate_hz=0.0, damping=law))
    return write_suite_bag(path, rec)


def identification_profile(n_modules: int = 1, pressure_max: float = 60e3, force_max: float = 0.3,
                           hold: float = 1.0) -> tuple[Profile, Profile, float]:
    """A staircase of pressure and lateral tip-force levels that makes E, A_p and damping identifiable.

    Pressure alone fixes only A_p / E (bending and elongation both scale so); the tip-force levels fix
    E; the steps between levels excite the dynamics that fix the damping.

    Returns:
        (pressure profile [Pa], tip force profile [N], duration [s]).
    """
    unit = np.eye(3)
    pressures = [np.zeros(3), 0.5 * unit[0], unit[0], 0.6 * unit[1], 0.8 * unit[2], 0.5 * (unit[0] + unit[1]),
                 np.zeros(3), np.zeros(3), 0.4 * unit[2], 0.7 * unit[1]]
    forces = [np.zeros(3)] * 6 + [np.array([1.0, 0.0, 0.0]), np.array([0.0, -0.7, 0.0]),
                                  np.array([0.5, 0.5, 0.0]), np.array([-0.6, 0.0, 0.0])]
    p_levels = [np.tile(p * pressure_max, n_modules) for p in pressures]
    f_levels = [f * force_max for f in forces]
    return staircase(p_levels, hold), staircase(f_levels, hold), hold * len(p_levels)


def main(argv: Sequence[str] | None = None) -> int:
    """Write a synthetic suite bag of the identification profile (or a circle at --circle)."""
    parser = argparse.ArgumentParser(prog='python -m flop_ros.bags.synthetic', description=main.__doc__)
    parser.add_argument('out', type=Path, help='bag directory to create')
    parser.add_argument('--duration', type=float, default=None, help='[s] (default: the whole profile)')
    parser.add_argument('--rate', type=float, default=500.0, help='publish rate [Hz]')
    parser.add_argument('--noise', type=float, default=0.0, help='tip measurement noise std [m]')
    parser.add_argument('--youngs-modulus', type=float, default=None, help='true E [Pa] (default Table I)')
    parser.add_argument('--compress', action='store_true', help='zstd chunks')
    args = parser.parse_args(argv)
    from flop_ros.model import ModuleParams
    module = ModuleParams.stiff_flop()
    if args.youngs_modulus is not None:
        module = replace(module, youngs_modulus=args.youngs_modulus)
    pressure, force, duration = identification_profile()
    rec = simulate_run([module], args.duration or duration, pressure, force,
                       settings=RunSettings(rate_hz=args.rate, noise_std=args.noise))
    write_suite_bag(args.out, rec, compress=args.compress)
    print(f'{args.out}: {len(rec.tip_pose.t) if rec.tip_pose else 0} periods')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
