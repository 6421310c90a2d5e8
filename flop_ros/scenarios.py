"""Scenario files: time profiles of setpoints, pressures and loads, ROS-free (played by `flop_scenario`).

A scenario is a YAML mapping::

    name: circle_load_step            # optional, default: the file's stem
    description: what the run shows   # optional
    duration: 14.0                    # [s] of ROS time from the first sample; the run ends there
    rate_hz: 50.0                     # samples per second of ROS time (optional, default 50.0)
    n_modules: 1                      # the arm it is written for (optional, default 1)
    profiles:                         # one list of segments per topic it drives
      tip_setpoint: [...]             # 3 entries [m] in flop_base
      wrench_setpoint: [...]          # 6 entries [fx, fy, fz, tx, ty, tz] [N, N m]
      external_wrench: [...]          # 6 entries, the tip load applied by the driver
      pressure_command: [...]         # 3 n_modules entries [Pa], each >= 0

Each segment has a `type` and a `start` [s]; the segments of a profile take over from each other
(starts strictly increasing), and a topic is silent before its first segment starts. Types:

- `step`: `value`, held from `start` on.
- `ramp`: from `from` to `to` over `duration` [s], then holds `to`.
- `sine`: `offset + amplitude sin(2 pi frequency (t - start) + phase)`, keys `amplitude`,
  `frequency` [Hz], `phase` [rad, default 0; one number, or one per entry for phase-shifted inputs].
- `circle` (3-entry profiles): `center + radius (cos th u + sin th v)`, th = `phase` + 2 pi (t - start)
  / `period`, in `plane` 'xy' (default), 'yz' or 'zx' (u, v the first and second named axes);
  `clockwise: true` runs the other way. It starts at center + radius u (for phase 0): ramp there first.

`from`, `offset` and `center` default to the value the profile has when the segment starts (so a
ramp continues from wherever the previous segment left off); the first segment must give them.
`sine` and `circle` take an optional `duration` [s] after which they hold their last value.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from flop_ros.config_files import ConfigFileError, MappingReader, read_yaml

Array = NDArray[np.float64]

#: entries per profile; the pressure profile has 3 per module
VECTOR_PROFILES: dict[str, int] = {'tip_setpoint': 3, 'wrench_setpoint': 6, 'external_wrench': 6}
PRESSURE_PROFILE = 'pressure_command'
PROFILES: tuple[str, ...] = (*VECTOR_PROFILES, PRESSURE_PROFILE)
PLANES: dict[str, tuple[int, int]] = {'xy': (0, 1), 'yz': (1, 2), 'zx': (2, 0)}
TOP_LEVEL_KEYS = frozenset({'name', 'description', 'duration', 'rate_hz', 'n_modules', 'profiles'})
DEFAULT_RATE_HZ = 50.0

#: keys each segment type accepts besides `type` and `start`; the first set is required
SEGMENT_KEYS: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    'step': (frozenset({'value'}), frozenset()),
    'ramp': (frozenset({'to', 'duration'}), frozenset({'from'})),
    'sine': (frozenset({'amplitude', 'frequency'}), frozenset({'offset', 'phase', 'duration'})),
    'circle': (frozenset({'radius', 'period'}), frozenset({'center', 'phase', 'plane', 'clockwise', 'duration'})),
}


class ScenarioError(ConfigFileError):
    """A scenario file is malformed; the message names the file and the key."""


@dataclass(frozen=True)
class Segment:
    """One piece of a profile: `shape(t - start)` from `start` until the next segment starts.

    Attributes:
        kind: the segment type ('step', 'ramp', 'sine', 'circle').
        start: start time [s] from the scenario's start.
        hold_after: local time after which the segment holds its last value [s] (inf: never).
        shape: the value at local time tau >= 0, shape (length,).
    """

    kind: str
    start: float
    hold_after: float
    shape: Callable[[float], Array]

    def value(self, t: float) -> Array:
        """The segment's value at scenario time t >= start."""
        return self.shape(min(t - self.start, self.hold_after))


@dataclass(frozen=True)
class Profile:
    """The time profile of one topic: segments taking over from each other."""

    topic: str
    length: int
    segments: tuple[Segment, ...]

    def value(self, t: float) -> Array | None:
        """The value at scenario time t [s], or None before the first segment starts."""
        active = None
        for segment in self.segments:
            if segment.start > t:
                break
            active = segment
        return None if active is None else active.value(t)


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario file (see the module docstring for the format)."""

    name: str
    description: str
    duration: float
    rate_hz: float
    n_modules: int
    profiles: dict[str, Profile]
    source: str

    def sample(self, t: float) -> dict[str, Array]:
        """Every profile that is active at scenario time t [s] (clamped to [0, duration]), by topic."""
        t = min(max(t, 0.0), self.duration)
        out = {}
        for topic, profile in self.profiles.items():
            value = profile.value(t)
            if value is not None:
                out[topic] = value
        return out

    def finished(self, t: float) -> bool:
        """Whether scenario time t [s] is at or past the end."""
        return t >= self.duration


def _segment(reader: MappingReader, length: int, entry_value: Array | None) -> Segment:
    """Parse one segment; entry_value is the profile's value where the segment starts (None: silent)."""
    kind = reader.data.get('type')
    if kind not in SEGMENT_KEYS:
        reader.fail(f'must be one of {sorted(SEGMENT_KEYS)}, got {kind!r}', 'type')
    required, optional = SEGMENT_KEYS[str(kind)]
    reader.check_keys(required | optional | {'type', 'start'})
    for key in sorted(required):
        if key not in reader.data:
            reader.fail(f'is required for a {kind} segment', key)
    start = reader.number('start')
    if start < 0.0:
        reader.fail(f'must be >= 0, got {start!r}', 'start')

    def continued(key: str) -> Array:
        if key in reader.data:
            return reader.vector(key, length)
        if entry_value is None:
            reader.fail(f'is required: the {kind} segment starts where its profile has no value yet', key)
        return entry_value.copy()

    hold_after = math.inf
    if 'duration' in reader.data:
        hold_after = reader.number('duration', positive=True)
    if kind == 'step':
        value = reader.vector('value', length)
        return Segment('step', start, hold_after, lambda tau: value)
    if kind == 'ramp':
        low, high = continued('from'), reader.vector('to', length)
        return Segment('ramp', start, hold_after, lambda tau: low + (high - low) * (tau / hold_after))
    if kind == 'sine':
        offset, amplitude = continued('offset'), reader.vector('amplitude', length)
        omega = 2.0 * math.pi * reader.number('frequency', positive=True)
        phases = reader.vector('phase', length) if isinstance(reader.data.get('phase'), list) else \
            np.full(length, reader.number('phase', default=0.0))
        return Segment('sine', start, hold_after, lambda tau: offset + amplitude * np.sin(omega * tau + phases))
    phase = reader.number('phase', default=0.0)
    if length != 3:
        reader.fail(f'is a circle, which needs a 3-entry profile (this one has {length})', 'type')
    center = continued('center')
    radius = reader.number('radius', positive=True)
    period = reader.number('period', positive=True)
    plane = reader.text('plane', 'xy')
    if plane not in PLANES:
        reader.fail(f'must be one of {sorted(PLANES)}, got {plane!r}', 'plane')
    clockwise = reader.flag('clockwise', False)
    u, v = (np.eye(3)[i] for i in PLANES[plane])
    omega = (-1.0 if clockwise else 1.0) * 2.0 * math.pi / period

    def circle(tau: float) -> Array:
        angle = phase + omega * tau
        out: Array = center + radius * (math.cos(angle) * u + math.sin(angle) * v)
        return out
    return Segment('circle', start, hold_after, circle)


def _profile(reader: MappingReader, topic: str, length: int, entries: object) -> Profile:
    if not isinstance(entries, list) or not entries:
        reader.fail(f'must be a non-empty list of segments, got {entries!r}', topic)
    segments: list[Segment] = []
    for i, entry in enumerate(entries):
        seg_reader = reader.child(f'{topic}[{i}]', entry)
        entry_value = Profile(topic, length, tuple(segments)).value(seg_reader.number('start'))
        segment = _segment(seg_reader, length, entry_value)
        if segments and segment.start <= segments[-1].start:
            seg_reader.fail(f'must be later than the previous segment\'s start ({segments[-1].start:g} s)', 'start')
        segments.append(segment)
    return Profile(topic, length, tuple(segments))


def parse_scenario(data: object, source: str) -> Scenario:
    """A Scenario from the parsed YAML `data`; `source` (a file name) is quoted in errors.

    Raises:
        ScenarioError: a missing, unknown or malformed key, named with its path (`profiles.tip_setpoint[1].to`),
            or a pressure profile that goes negative.
    """
    top = MappingReader(source, '', data, ScenarioError)
    top.check_keys(TOP_LEVEL_KEYS)
    duration = top.number('duration', positive=True)
    rate_hz = top.number('rate_hz', default=DEFAULT_RATE_HZ, positive=True)
    n_modules = top.data.get('n_modules', 1)
    if isinstance(n_modules, bool) or not isinstance(n_modules, int) or n_modules < 1:
        top.fail(f'must be a positive integer, got {n_modules!r}', 'n_modules')
    lengths = {**VECTOR_PROFILES, PRESSURE_PROFILE: 3 * n_modules}
    profiles_reader = top.child('profiles', top.data.get('profiles'))
    profiles_reader.check_keys(frozenset(PROFILES))
    if not profiles_reader.data:
        profiles_reader.fail(f'names no profile; give at least one of {list(PROFILES)}')
    profiles = {topic: _profile(profiles_reader, topic, lengths[topic], entries)
                for topic, entries in profiles_reader.data.items()}
    scenario = Scenario(name=top.text('name', Path(source).stem), description=top.text('description', ''),
                        duration=duration, rate_hz=rate_hz, n_modules=n_modules, profiles=profiles, source=source)
    if PRESSURE_PROFILE in profiles:
        _check_pressures(scenario, profiles[PRESSURE_PROFILE])
    return scenario


def _check_pressures(scenario: Scenario, profile: Profile) -> None:
    """Pressures are gauge and chambers only push: refuse a profile that goes below 0 Pa anywhere."""
    for t in np.linspace(0.0, scenario.duration, max(2, int(scenario.duration * scenario.rate_hz) + 1)):
        value = profile.value(float(t))
        if value is not None and float(np.min(value)) < 0.0:
            msg = (f'{scenario.source}: `profiles.{PRESSURE_PROFILE}` goes negative at t = {t:.3f} s '
                   f'({np.round(value, 1).tolist()} Pa); pressures are gauge pressures >= 0')
            raise ScenarioError(msg)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Raises:
        ScenarioError: the file is missing, is not YAML, or is malformed (the message names file and key).
    """
    return parse_scenario(read_yaml(Path(path), 'scenario file', ScenarioError), str(path))
