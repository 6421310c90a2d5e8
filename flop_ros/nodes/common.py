"""Infrastructure every node of the suite shares.

- `Param`, `declare_parameters`, `ParameterGuard`: parameters declared with descriptors (description,
  units, range, read-only), ints accepted for doubles at run time, bad values refused with a reason.
- `declare_model_parameters(node) -> ModelConfig`: the one model of the suite (config/stiff_flop.yaml,
  `/**:`), so the driver integrates, and the controller, observer and static solver invert, one form.
- `Health`: counters of rejected inputs and throttled warnings, for the diagnostics.
- `RollingStats`: percentiles of the last N samples (step times, latencies).
- `quiet_publisher_events()`: publisher event callbacks without rclpy's default handlers (each is a
  waitable the executor adds to its wait set on every wake-up), for fast publishers.
- `SerializedMessage`: a message kept as CDR bytes whose numbers and stamps are rewritten in place, so
  a fast publisher skips rclpy's field-by-field conversion (`publisher.publish(serialized.data)`).
- `run_node(factory, args)`: the main() of every node (own SIGINT/SIGTERM handling, one executor:
  the EventsExecutor, or the SingleThreadedExecutor with FLOP_EXECUTOR=single; clean finalisation, exit code).
- `RealTimeLoop`: periodic work in a thread of its own on a steady-clock grid (the driver's real time).
- `find_config(name)`: a shipped config file (ament index, sys.prefix/share/flop_ros, source tree).
"""

from __future__ import annotations

import gc
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from rclpy.signals import SignalHandlerOptions

from flop_ros.model import ConfigError, ContactPlane, Manipulator, ModuleParams, RitzDynamics, RitzSystem
from flop_ros.model.dynamics import DAMPINGS, METHODS
from flop_ros.model.manipulator import POINTS_PER_MODULE
from flop_ros.model.params import _RANGES as MODULE_RANGES

PACKAGE = 'flop_ros'
ParamValue = bool | int | float | str | list[float] | list[str] | list[bool] | list[int]

#: Default model form of the suite: the sheared form, whose equilibrium agrees with the static solver
#: (README "Model form"); `shear: false` is the paper's faster positions-only form.
DEFAULT_SHEAR = True
DEFAULT_POINTS_PER_MODULE = 3
DEFAULT_STEPPER = 'rosenbrock2'
#: the suite's damping law: material (Kelvin-Voigt) damping on the strain rates (docs/physical-arm.md)
DEFAULT_DAMPING = 'kelvin_voigt'


# --- parameters ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Param:
    """One declared parameter.

    Attributes:
        name: parameter name.
        default: default value; its Python type is the ROS type (write doubles as 1.0, arrays of doubles
            as [0.0, ...]).
        description: what it is.
        units: SI units, '' when dimensionless.
        low, high: inclusive bounds (numbers, or every entry of a number array); None = unbounded.
        read_only: structural (fixed at start).
        choices: the allowed strings of a string parameter.
        length: the required length of an array parameter.
        positive: a number (or every entry) must be > 0 (a strict lower bound of 0).
    """

    name: str
    default: ParamValue
    description: str
    units: str = ''
    low: float | None = None
    high: float | None = None
    read_only: bool = False
    choices: tuple[str, ...] = ()
    length: int | None = None
    positive: bool = False

    def descriptor(self) -> ParameterDescriptor:
        """The ROS descriptor: description with units, range (both bounds given), read-only, constraints."""
        units = f' [{self.units}]' if self.units else ''
        desc = ParameterDescriptor(name=self.name, description=f'{self.description}{units}', read_only=self.read_only)
        constraints = []
        if self.choices:
            constraints.append(f'one of {", ".join(self.choices)}')
        if self.length is not None:
            constraints.append(f'exactly {self.length} entries')
        if self.positive:
            constraints.append('> 0')
        if self.low is not None or self.high is not None:
            constraints.append(f'in [{_bound(self.low, "-inf")}, {_bound(self.high, "inf")}]')
        desc.additional_constraints = '; '.join(constraints)
        if self.low is not None and self.high is not None:
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                desc.integer_range = [IntegerRange(from_value=int(self.low), to_value=int(self.high), step=0)]
            elif isinstance(self.default, float):
                desc.floating_point_range = [FloatingPointRange(from_value=float(self.low),
                                                                to_value=float(self.high), step=0.0)]
        return desc

    def problem(self, value: Any) -> str | None:
        """Why value is not acceptable, or None."""
        if self.choices and value not in self.choices:
            return f'`{self.name}` must be one of {list(self.choices)}, got {value!r}'
        if isinstance(self.default, list):
            entries = list(value)
            if self.length is not None and len(entries) != self.length:
                return f'`{self.name}` must have {self.length} entries, got {len(entries)}'
        elif isinstance(self.default, (int, float)) and not isinstance(self.default, bool):
            entries = [value]
        else:
            return None
        for entry in entries:
            if isinstance(entry, float) and not math.isfinite(entry):
                return f'`{self.name}` must be finite, got {value!r}'
            if self.positive and not entry > 0:
                return f'`{self.name}` must be > 0, got {value!r}'
            if (self.low is not None and entry < self.low) or (self.high is not None and entry > self.high):
                units = f' {self.units}' if self.units else ''
                interval = f'[{_bound(self.low, "-inf")}, {_bound(self.high, "inf")}]'
                return f'`{self.name}` must be in {interval}{units}, got {value!r}'
        return None


def _bound(value: float | None, none: str) -> str:
    return none if value is None else f'{value:g}'


def declare_parameters(node: Node, specs: Sequence[Param]) -> dict[str, Any]:
    """Declare every spec with its descriptor and return the values (overrides from params files applied).

    Raises:
        ConfigError: a value of the wrong type (e.g. an int for a double: write 250.0, not 250) or out of range.
    """
    values: dict[str, Any] = {}
    for spec in specs:
        try:
            value = node.declare_parameter(spec.name, spec.default, spec.descriptor()).value
        except InvalidParameterTypeException as err:
            hint = ' (write doubles with a decimal point, e.g. 250.0)' if isinstance(spec.default, float) else ''
            msg = f'parameter `{spec.name}` has the wrong type{hint}: {err}'
            raise ConfigError(msg) from None
        except InvalidParameterValueException as err:
            msg = f'parameter `{spec.name}`: {err}'
            raise ConfigError(msg) from None
        if isinstance(spec.default, list):
            value = list(value)
        problem = spec.problem(value)
        if problem is not None:
            raise ConfigError(problem)
        values[spec.name] = value
    return values


class ParameterGuard:
    """Run-time parameter changes: ints coerced for doubles, values checked, accepted ones applied.

    Args:
        node: the node whose parameters `specs` declared.
        specs: the parameters (their `problem` checks run on every set).
        check: called with the proposed values of all specs (current merged with the change); returns
            a reason to refuse, or None. For constraints between parameters.
        apply: called with {name: value} of the accepted change, after it is set.
    """

    def __init__(self, node: Node, specs: Sequence[Param], check: Callable[[dict[str, Any]], str | None] | None = None,
                 apply: Callable[[dict[str, Any]], None] | None = None) -> None:
        self._node = node
        self._specs = {s.name: s for s in specs}
        self._check = check
        self._apply = apply
        node.add_pre_set_parameters_callback(self._coerce)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._applied)

    def _coerce(self, parameters: list[Parameter]) -> list[Parameter]:
        out = []
        for p in parameters:
            spec = self._specs.get(p.name)
            if spec is not None and isinstance(spec.default, float) and p.type_ == Parameter.Type.INTEGER:
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            elif (spec is not None and isinstance(spec.default, list) and spec.default
                  and isinstance(spec.default[0], float) and p.type_ == Parameter.Type.INTEGER_ARRAY):
                p = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in p.value])
            out.append(p)
        return out

    def _validate(self, parameters: list[Parameter]) -> SetParametersResult:
        proposed = {name: self._node.get_parameter(name).value for name in self._specs}
        for p in parameters:
            spec = self._specs.get(p.name)
            if spec is None:
                continue
            value = list(p.value) if isinstance(spec.default, list) else p.value
            problem = spec.problem(value)
            if problem is not None:
                return SetParametersResult(successful=False, reason=problem)
            proposed[p.name] = value
        if self._check is not None:
            reason = self._check(proposed)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _applied(self, parameters: list[Parameter]) -> None:
        changed = {p.name: (list(p.value) if isinstance(p.value, (list, tuple)) or hasattr(p.value, 'tolist')
                            else p.value) for p in parameters if p.name in self._specs}
        if changed and self._apply is not None:
            self._apply(changed)


# --- the model --------------------------------------------------------------------------------

_MODULE_TEXT = {
    'length': ('undeformed length of one module l', 'm'),
    'outer_radius': ('outer radius of the body r_c2', 'm'),
    'inner_radius': ('radius of the central channel r_c1', 'm'),
    'chamber_radius': ('radius of each pressure chamber r_p1', 'm'),
    'chamber_offset': ('distance of the chamber centres from the axis r_o', 'm'),
    'youngs_modulus': ("Young's modulus E (G = E/3)", 'Pa'),
    'density': ('material density sigma', 'kg/m^3'),
    'tip_mass': ('end-cap mass at the distal end of every module m_e', 'kg'),
    'pressure_area': ('area A_p each chamber pressure acts on; 0 means pi r_p1^2', 'm^2'),
    'damping_linear': ('viscous damping mu_v', 'N s/m'),
    'damping_angular': ('viscous damping mu_u', 'N m s/rad'),
    'retardation_time': ("Kelvin-Voigt retardation time tau of the material (damping 'kelvin_voigt')", 's'),
}


def model_params() -> list[Param]:
    """The model's parameters (config/stiff_flop.yaml), all read-only, defaults Table I (planar tests)."""
    table_one = ModuleParams.stiff_flop()
    specs = []
    for name, (text, units) in _MODULE_TEXT.items():
        low, high, _ = MODULE_RANGES[name]
        default = 0.0 if name == 'pressure_area' else float(getattr(table_one, name))
        specs.append(Param(name, default, f'{text} (Table I), every module', units, low, high, read_only=True))
    return specs + [
        Param('n_modules', 1, 'number of stacked modules', '', 1, 10, read_only=True),
        Param('gravity', [0.0, 0.0, 9.81], 'gravity in the base frame', 'm/s^2', -100.0, 100.0, read_only=True,
              length=3),
        Param('stretch_softening', True, 'stretch softening of the section (Sec. II)', read_only=True),
        Param('shear', DEFAULT_SHEAR, 'kinematic form: true = sheared (agrees with the statics), '
              'false = the paper\'s positions-only form (faster, ~2 mm/N off under tip loads)', read_only=True),
        Param('points_per_module', DEFAULT_POINTS_PER_MODULE, 'series points per module, base included', '',
              min(POINTS_PER_MODULE), max(POINTS_PER_MODULE), read_only=True),
        Param('stepper', DEFAULT_STEPPER, 'time stepper of the dynamics', read_only=True, choices=METHODS),
        Param('damping', DEFAULT_DAMPING, "damping law: 'kelvin_voigt' = material damping on the strain rates "
              "(tau times each strain's stiffness), 'lumped' / 'distributed' = Table I's mu read per module / per "
              'metre (Eq. 18)', read_only=True, choices=DAMPINGS),
    ]


@dataclass(frozen=True)
class ModelConfig:
    """The suite's one model: module parameters, arm and kinematic form.

    Build it from a node (`declare_model_parameters`) or from a mapping such as the `/**:` section of
    config/stiff_flop.yaml (`from_mapping`, no ROS needed).
    """

    module: ModuleParams
    n_modules: int = 1
    gravity: tuple[float, float, float] = (0.0, 0.0, 9.81)
    stretch_softening: bool = True
    shear: bool = DEFAULT_SHEAR
    points_per_module: int = DEFAULT_POINTS_PER_MODULE
    stepper: str = DEFAULT_STEPPER
    damping: str = DEFAULT_DAMPING
    _cache: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> ModelConfig:
        """From parameter values by name; missing names take the defaults.

        Raises:
            ConfigError: a bad value (named).
        """
        merged = {p.name: p.default for p in model_params()}
        merged.update(values)
        module_values = dict(merged)
        if not module_values.get('pressure_area'):
            module_values['pressure_area'] = None
        points, stepper = merged['points_per_module'], merged['stepper']
        if points not in POINTS_PER_MODULE:
            msg = f'`points_per_module` must be one of {POINTS_PER_MODULE}, got {points!r}'
            raise ConfigError(msg)
        if stepper not in METHODS:
            msg = f'`stepper` must be one of {METHODS}, got {stepper!r}'
            raise ConfigError(msg)
        if merged['damping'] not in DAMPINGS:
            msg = f'`damping` must be one of {DAMPINGS}, got {merged["damping"]!r}'
            raise ConfigError(msg)
        n_modules = merged['n_modules']
        if not (isinstance(n_modules, int) and n_modules >= 1):
            msg = f'`n_modules` must be a positive integer, got {n_modules!r}'
            raise ConfigError(msg)
        gravity = tuple(float(g) for g in merged['gravity'])
        if len(gravity) != 3:
            msg = f'`gravity` must have 3 entries, got {len(gravity)}'
            raise ConfigError(msg)
        return cls(module=ModuleParams.from_mapping(module_values), n_modules=n_modules,
                   gravity=(gravity[0], gravity[1], gravity[2]), stretch_softening=bool(merged['stretch_softening']),
                   shear=bool(merged['shear']), points_per_module=int(points), stepper=str(stepper),
                   damping=str(merged['damping']))

    @property
    def n_inputs(self) -> int:
        """Number of pressure inputs, 3 per module."""
        return 3 * self.n_modules

    def manipulator(self) -> Manipulator:
        """The arm (one Manipulator per config, built once)."""
        if 'robot' not in self._cache:
            self._cache['robot'] = Manipulator([self.module] * self.n_modules, gravity=self.gravity,
                                               stretch_softening=self.stretch_softening)
        robot: Manipulator = self._cache['robot']
        return robot

    def dynamics(self) -> RitzDynamics:
        """A new stepping simulator of this form (the driver's; the controller and observer invert its system)."""
        return RitzDynamics(self.manipulator(), points_per_module=self.points_per_module, method=self.stepper,
                            shear=self.shear, damping=self.damping)  # type: ignore[arg-type]

    def system(self) -> RitzSystem:
        """The EOM of this form (built once)."""
        if 'system' not in self._cache:
            self._cache['system'] = RitzSystem(self.manipulator(), points_per_module=self.points_per_module,
                                               shear=self.shear, damping=self.damping)  # type: ignore[arg-type]
        system: RitzSystem = self._cache['system']
        return system

    def state_names(self) -> list[str]:
        """Names of the entries of q, as the `state` topic carries them."""
        return self.system().state_names()

    def node_names(self) -> list[str]:
        """Names of the node positions only (the first 3 (points - 1) n_modules entries of q)."""
        n_nodes = 3 * (self.points_per_module - 1) * self.n_modules
        return self.state_names()[:n_nodes]


def declare_model_parameters(node: Node) -> ModelConfig:
    """Declare the model's read-only parameters on node and build its ModelConfig.

    Raises:
        ConfigError: a bad value (the node should not start; `run_node` reports it and exits 2).
    """
    return ModelConfig.from_mapping(declare_parameters(node, model_params()))


#: the contact environment (flop_ros.model.contact), shared by the driver and the static solver
CONTACT_PARAMS = [
    Param('contact_enabled', False, 'press the tip against the contact plane (off: no obstacle)'),
    Param('contact_point', [0.0, 0.0, 0.05], 'a point of the contact plane (flop_base)', 'm', -10.0, 10.0, length=3),
    Param('contact_normal', [0.0, 0.0, -1.0], 'normal of the contact plane, pointing into free space (normalised)',
          '', -1.0, 1.0, length=3),
    Param('contact_stiffness', 500.0, 'normal stiffness of the contact plane', 'N/m', 1e-3, 5000.0),
    Param('contact_damping', 2.0, 'normal damping of the contact plane', 'N s/m', 0.0, 1000.0),
    Param('contact_friction', 0.3, 'Coulomb friction coefficient of the contact plane (dynamics only)', '', 0.0, 10.0),
]


def contact_plane(values: Mapping[str, Any]) -> ContactPlane | None:
    """The contact plane the `contact_*` parameter values describe, or None when `contact_enabled` is false.

    Raises:
        ConfigError: the values describe no plane (a zero normal).
    """
    if not values['contact_enabled']:
        return None
    p, n = values['contact_point'], values['contact_normal']
    return ContactPlane(point=(p[0], p[1], p[2]), normal=(n[0], n[1], n[2]), stiffness=values['contact_stiffness'],
                        damping=values['contact_damping'], friction=values['contact_friction'])


BASE_FRAME = Param('base_frame', 'flop_base', 'frame of every pose, point and wrench (DESIGN.md section 2)',
                   read_only=True)


# --- health: rejected inputs and throttled warnings -------------------------------------------------

class Health:
    """Counters of rejected inputs and throttled warnings of one node.

    Args:
        node: the node whose logger warns.
        warn_period: at most one warning per key per this many seconds [s, wall clock]; the next one says
            how many were suppressed.
    """

    def __init__(self, node: Node, warn_period: float = 2.0) -> None:
        self._logger = node.get_logger()
        self.warn_period = warn_period
        self.counts: dict[str, int] = {}
        self._last_warning: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def count(self, counter: str, n: int = 1) -> None:
        """Add n to a counter."""
        self.counts[counter] = self.counts.get(counter, 0) + n

    def reject(self, counter: str, reason: str) -> None:
        """Count a rejected input under `counter` (e.g. 'rejected_commands') and warn, throttled."""
        self.count(counter)
        self.warn(counter, f'{counter.replace("_", " ")} #{self.counts[counter]}: {reason}')

    def warn(self, key: str, text: str) -> None:
        """Log a warning unless one with the same key was logged less than warn_period ago."""
        now = time.monotonic()
        last = self._last_warning.get(key)
        if last is not None and now - last < self.warn_period:
            self._suppressed[key] = self._suppressed.get(key, 0) + 1
            return
        suppressed = self._suppressed.pop(key, 0)
        self._last_warning[key] = now
        more = f' ({suppressed} similar suppressed)' if suppressed else ''
        self._logger.warning(text + more)

    def values(self, *counters: str) -> dict[str, int]:
        """The named counters (0 when never counted), for the diagnostics."""
        return {c: self.counts.get(c, 0) for c in counters}


class RollingStats:
    """The last `size` samples of a quantity (a ring buffer) and their percentiles."""

    def __init__(self, size: int = 1000) -> None:
        self._buf = np.zeros(size)
        self._n = 0

    def add(self, value: float) -> None:
        """Record one sample."""
        self._buf[self._n % self._buf.size] = value
        self._n += 1

    def clear(self) -> None:
        """Forget every sample."""
        self._n = 0

    def percentile(self, q: float) -> float:
        """The q-th percentile of the samples held (nan when empty)."""
        if self._n == 0:
            return math.nan
        return float(np.percentile(self._buf[:min(self._n, self._buf.size)], q))


# --- publishing without rclpy's message conversion -------------------------------------------------

def quiet_publisher_events() -> PublisherEventCallbacks:
    """Event callbacks for `create_publisher(..., event_callbacks=...)` that register no event handler.

    By default rclpy gives every publisher two handlers (incompatible QoS, incompatible type) that only
    log a warning; each is a waitable that the SingleThreadedExecutor re-adds to its wait set on every
    wake-up (the driver's 8 publishers: 16 of its ~24). The subscribing side still warns about an
    incompatible QoS (its own default handlers).
    """
    return PublisherEventCallbacks(use_default_callbacks=False)


class SerializedMessage:
    """A message kept as serialized (CDR) bytes whose float64 fields and stamp are rewritten in place.

    rclpy converts a Python message field by field on every publish (~15 us for a PoseStamped, ~350 us
    for the driver's 21-pose Path on this machine); `publisher.publish(bytes)` skips that. The slots are
    found once: the msg_bridges `fill` function writes random sentinel values into msg, msg is
    serialized (rclpy.serialization: the bytes a normal publish sends), and every occurrence of each
    sentinel's bytes is a slot of that value (the header shared by a Path's poses is one stamp written
    22 times). Two independent sentinel sets must give the same slots, so a chance match cannot pass.
    Constant fields (frame ids, names, sequence lengths, zero efforts, colours) stay as serialized:
    only use it for messages whose strings and sequence lengths do not change.

    Args:
        msg: a pre-allocated message (its constant fields are kept; its variable ones end as `initial`).
        fill: a msg_bridges `fill_*(msg, *values)` function that writes the variable float64 fields.
        initial: the first values given to fill (their shapes fix the slots), e.g. (q, v).
        stamp: the Time object inside msg that holds the message's stamp(s) (a header's stamp), if any.

    Raises:
        ValueError: a value fill writes is not found in the serialized bytes (fill writes it converted or
            not at all) or the sentinel sets disagree.
    """

    def __init__(self, msg: Any, fill: Callable[..., None] | None = None, initial: Sequence[Any] = (),
                 stamp: Any = None) -> None:
        self._fill = fill
        self._shapes = [np.shape(v) for v in initial]
        self._sizes = [int(np.prod(shape)) for shape in self._shapes]
        self._stamp = stamp
        rng = np.random.default_rng(20260901)
        data, value_slots, stamp_slots = self._locate(msg, rng)
        if self._locate(msg, rng)[1:] != (value_slots, stamp_slots):
            text = f'SerializedMessage: two sentinel sets found different slots in a {type(msg).__name__}'
            raise ValueError(text)
        self._buffer = bytearray(data)
        # slots as indices into typed views of the buffer, one view per alignment class of the offsets
        self._value_index = [self._indices(slots, np.float64) for slots in value_slots]
        self._stamp_index = [(view, sec, sec + 1) for view, sec, _ in self._indices([stamp_slots], np.uint32)]
        if stamp is not None:
            self.set_stamp(int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec))
        if fill is not None:
            self.fill(*initial)
            fill(msg, *initial)

    def _locate(self, msg: Any, rng: np.random.Generator) -> tuple[bytes, list[list[list[int]]], list[int]]:
        """Serialize msg with sentinels in every slot: (bytes, per value per entry its offsets, stamp offsets)."""
        sentinels = [rng.uniform(1.0, 2.0, shape) for shape in self._shapes]  # 52 random mantissa bits each
        if self._fill is not None:
            self._fill(msg, *sentinels)
        pattern = b''
        if self._stamp is not None:
            saved = (self._stamp.sec, self._stamp.nanosec)
            self._stamp.sec, self._stamp.nanosec = int(rng.integers(2**20, 2**31)), int(rng.integers(0, 10**9))
            pattern = np.array([self._stamp.sec, self._stamp.nanosec], dtype=np.uint32).tobytes()
        data = serialize_message(msg)
        if self._stamp is not None:
            self._stamp.sec, self._stamp.nanosec = saved
        what = type(msg).__name__
        value_offsets = [[_occurrences(data, entry.tobytes(), f'{what} value {i} entry {j}')
                          for j, entry in enumerate(values.reshape(-1))] for i, values in enumerate(sentinels)]
        stamp_offsets = _occurrences(data, pattern, f'{what} stamp') if pattern else []
        return data, value_offsets, stamp_offsets

    def _indices(self, slots: list[list[int]], dtype: type) -> list[tuple[Any, Any, Any]]:
        """(typed view, element index, entry index) per alignment class of the byte offsets slots[entry]."""
        width = np.dtype(dtype).itemsize
        classes: dict[int, tuple[list[int], list[int]]] = {}
        for entry, offsets in enumerate(slots):
            for offset in offsets:
                elements, entries = classes.setdefault(offset % width, ([], []))
                elements.append(offset // width)
                entries.append(entry)
        return [(np.frombuffer(self._buffer, dtype=dtype, count=(len(self._buffer) - rest) // width, offset=rest),
                 np.array(elements, dtype=np.intp), np.array(entries, dtype=np.intp))
                for rest, (elements, entries) in classes.items()]

    def fill(self, *values: Any) -> None:
        """Write float64 values (as many as `initial`, same sizes) into their slots."""
        for value, size, index in zip(values, self._sizes, self._value_index, strict=True):
            flat = np.ascontiguousarray(value, dtype=np.float64).reshape(-1)
            if flat.size != size:
                text = f'SerializedMessage.fill: a value of {flat.size} entries for a slot of {size}'
                raise ValueError(text)
            for view, elements, entries in index:
                view[elements] = flat[entries]

    def set_stamp(self, t_ns: int) -> None:
        """Write the stamp t_ns [ns] into every stamp slot (nothing when built without a stamp)."""
        sec, nanosec = divmod(t_ns, 1_000_000_000)
        for view, elements, next_elements in self._stamp_index:
            view[elements] = sec
            view[next_elements] = nanosec

    @property
    def data(self) -> bytes:
        """The serialized message as it is now, for `publisher.publish(data)`."""
        return bytes(self._buffer)


def _occurrences(data: bytes, pattern: bytes, what: str) -> list[int]:
    """Every offset of pattern in data; ValueError naming `what` when there is none."""
    found = []
    start = data.find(pattern)
    while start >= 0:
        found.append(start)
        start = data.find(pattern, start + 1)
    if not found:
        text = f'SerializedMessage: {what} is not in the serialized bytes (the fill function must write it as float64)'
        raise ValueError(text)
    return found


# --- periodic work in a thread of its own ----------------------------------------------------------

#: the GIL hand-over interval while a RealTimeLoop runs [s] (Python's default is 5 ms: a tick due while the
#: executor's thread runs Python would wait up to that long)
SWITCH_INTERVAL = 2e-4
_PR_SET_TIMERSLACK = 29  # prctl(2): the calling thread's timer slack [ns] (Linux default 50 us)


class RealTimeLoop:
    """A thread that calls `tick(due_ns)` on a steady-clock grid: at due_ns = anchor + j period, j = 1, 2, ...

    The pattern of ros2_control's update loop: the periodic work runs in its own thread with absolute
    deadlines, not as an executor timer, so its timing depends neither on the executor's other
    callbacks nor on the rebuild of its wait set, and a late tick never shifts the later ones: a tick
    that ran late is followed at once by the one that is due (every period gets its tick, unlike an
    rclpy timer, which skips missed periods), unless the loop fell more than `max_lag_ns` behind,
    which moves it to the next deadline on the grid. `tick` runs holding `lock`; the node's executor
    callbacks that touch the same state take it too. While a loop runs, the process's GIL switch
    interval is SWITCH_INTERVAL. With `prepare`, each period runs in two phases: `prepare(due_ns)` at
    due_ns - lead_ns (the computation), then `tick(due_ns)` at due_ns (the output), so the output leaves
    on its deadline whatever the computation's duration (up to lead_ns); each phase holds the lock, the
    wait between them does not. With `priority` > 0 the thread asks for SCHED_FIFO at that priority
    (as ros2_control's `thread_priority`; needs root or an rtprio limit, see `ulimit -r`); without the
    permission it runs at normal priority, and `scheduling` says which it got.
    """

    def __init__(self, name: str, period_ns: int, tick: Callable[[int], None], lock: threading.Lock,
                 max_lag_ns: int, priority: int = 0, prepare: Callable[[int], None] | None = None,
                 lead_ns: int = 0) -> None:
        self.name, self.period_ns, self.tick, self.lock, self.max_lag_ns = name, period_ns, tick, lock, max_lag_ns
        self.priority, self.prepare, self.lead_ns = priority, prepare, lead_ns
        self.scheduling = 'not started'
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._started = threading.Event()

    def start(self, anchor_ns: int) -> None:
        """Run from the steady-clock time anchor_ns [ns, time.monotonic_ns] on."""
        self.stop()
        sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL))
        self._stop = threading.Event()
        self._started.clear()
        self._thread = threading.Thread(target=self._run, args=(anchor_ns, self._stop), name=self.name, daemon=True)
        self._thread.start()
        self._started.wait(1.0)  # `scheduling` is known when start returns

    def stop(self) -> None:
        """Stop and join the thread (a tick in progress finishes first). Call without holding the lock."""
        thread, self._thread = self._thread, None
        self._stop.set()
        if thread is not None and thread is not threading.current_thread():
            thread.join()

    def _run(self, anchor_ns: int, stop: threading.Event) -> None:
        _tighten_timer_slack()
        self.scheduling = _ask_for_fifo(self.priority)
        self._started.set()
        period = self.period_ns
        due = anchor_ns + period
        while True:
            if self.prepare is not None:
                if not _sleep_until(due - self.lead_ns, stop):
                    return
                with self.lock:
                    self.prepare(due)
            if not _sleep_until(due, stop):
                return
            with self.lock:
                self.tick(due)
            due += period
            lag = time.monotonic_ns() - due
            if lag > self.max_lag_ns:
                due += (lag // period + 1) * period


def _sleep_until(deadline_ns: int, stop: threading.Event) -> bool:
    """Wait until the steady-clock time deadline_ns [ns]; False when stop was set meanwhile."""
    now = time.monotonic_ns()
    if now < deadline_ns and stop.wait((deadline_ns - now) * 1e-9):
        return False
    return not stop.is_set()


def _ask_for_fifo(priority: int) -> str:
    """SCHED_FIFO at `priority` for the calling thread if permitted; what it runs at."""
    if priority <= 0:
        return 'normal'
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as err:
        return f'normal (SCHED_FIFO {priority} refused: {err})'
    return f'SCHED_FIFO {priority}'


def _tighten_timer_slack() -> None:
    """Wake the calling thread within ~1 us of its deadlines instead of Linux's default 50 us (best effort)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_TIMERSLACK, 1000, 0, 0, 0)
    except (OSError, AttributeError):
        pass


# --- running a node -------------------------------------------------------------------------------

class Finishing(Protocol):
    """A node that can end its process: `exit_code()` returns None while it should keep running."""

    def exit_code(self) -> int | None:
        """None while running; the process's exit code once the node is done."""


def find_config(name: str) -> Path:
    """A shipped config file (e.g. 'stiff_flop.yaml', 'scenarios/circle.yaml').

    Looked up through the ament index (AMENT_PREFIX_PATH, a colcon or ROS install), then
    sys.prefix/share/flop_ros/config (pip install), then the source tree's config/, in that order.

    Raises:
        FileNotFoundError: in none of them (the message lists where it looked).
    """
    places = []
    for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        if (Path(prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE).is_file():
            places.append(Path(prefix) / 'share' / PACKAGE / 'config')
    places.append(Path(sys.prefix) / 'share' / PACKAGE / 'config')
    places.append(Path(__file__).resolve().parents[2] / 'config')
    for place in places:
        if (place / name).is_file():
            return place / name
    msg = f"config file '{name}' not found in: {', '.join(str(p) for p in places)}"
    raise FileNotFoundError(msg)


FASTDDS_PROFILE = 'fastdds_localhost.xml'


def use_fast_discovery() -> None:
    """Point Fast DDS at the shipped profile (faster discovery, DESIGN.md section 7) unless the user set one."""
    if 'FASTRTPS_DEFAULT_PROFILES_FILE' not in os.environ:
        try:
            os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(find_config(FASTDDS_PROFILE))
        except FileNotFoundError:
            pass


EXECUTOR_ENV = 'FLOP_EXECUTOR'  # environment variable that picks run_node's executor
EXECUTORS = ('events', 'single')
DEFAULT_EXECUTOR = 'events'


def make_executor(kind: str | None = None, context: Any = None) -> Executor:
    """The executor a node runs on: 'events' (the default) or 'single'.

    'events' is rclpy.experimental.EventsExecutor (rclpy >= 7.1.4): callbacks are queued by the
    middleware's events, so no wait set is rebuilt per turn; per callback it costs a fraction of the
    SingleThreadedExecutor's CPU, which on this 2-core budget decides whether a closed loop keeps up
    (bench/nodes_driver.py, bench/nodes_loop.py measure both). 'single' is rclpy's SingleThreadedExecutor.

    Args:
        kind: 'events' or 'single'; None reads the FLOP_EXECUTOR environment variable (unset or empty: 'events').
        context: the rclpy Context (None: the default one).

    Raises:
        ConfigError: any other kind.
    """
    chosen = kind if kind is not None else (os.environ.get(EXECUTOR_ENV, '') or DEFAULT_EXECUTOR)
    if chosen == 'single':
        return SingleThreadedExecutor(context=context)
    if chosen == 'events':
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    text = f'executor (`{EXECUTOR_ENV}`) must be one of {", ".join(EXECUTORS)}, got {chosen!r}'
    raise ConfigError(text)


def run_node(factory: Callable[[], Node | Sequence[Node]], args: Sequence[str] | None = None,
             executor: str | None = None) -> int:
    """The main() of a node: init, build, spin on one executor until stopped, finalise.

    The executor is `make_executor(executor)`: the EventsExecutor unless `executor` or the
    FLOP_EXECUTOR environment variable says 'single'. Once the nodes are built, the objects that exist
    (imports, models, compiled kernels) are moved out of the garbage collector's reach (gc.freeze), so
    a full collection never walks them during a run. SIGINT and SIGTERM set a flag that ends spinning
    (rclpy's own handler is off, so nothing shuts the context down under the executor); then every node
    is destroyed (override `destroy_node` to finalise) and the context shut down. A node with
    `exit_code()` (see `Finishing`) ends the run when that returns a code.

    Returns:
        0 on a clean stop; 2 when the node refused its configuration (ConfigError/ValueError at build,
        logged) or the executor is unknown; a node's own exit_code() otherwise.
    """
    use_fast_discovery()
    rclpy.init(args=list(args) if args is not None else None, signal_handler_options=SignalHandlerOptions.NO)
    try:
        chosen = make_executor(executor)
    except ConfigError as err:
        rclpy.logging.get_logger(PACKAGE).error(f'bad configuration: {err}')
        rclpy.try_shutdown()
        return 2
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    nodes: list[Node] = []
    code: int | None = None
    try:
        gc.collect()  # the imports' garbage, before any node (and any real-time thread) exists
        try:
            built = factory()
        except (ConfigError, ValueError) as err:
            rclpy.logging.get_logger(PACKAGE).error(f'bad configuration: {err}')
            return 2
        nodes = [built] if isinstance(built, Node) else list(built)
        for node in nodes:
            chosen.add_node(node)
        gc.freeze()  # cheap; a collection now would hold the GIL for ~0.1 s against a running real-time thread
        finishing = [n for n in nodes if callable(getattr(n, 'exit_code', None))]
        while code is None and not stop.is_set() and rclpy.ok():
            chosen.spin_once(timeout_sec=0.1)
            for node in finishing:
                code = node.exit_code()  # type: ignore[attr-defined]
                if code is not None:
                    break
        return 0 if code is None else code
    finally:
        chosen.shutdown(timeout_sec=1.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
