"""Argument checks shared by the controllers, the observer and the plants (ConfigError naming the argument)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flop_ros.model.control import _kernels as _kn
from flop_ros.model.dynamics import STATUS_MESSAGES
from flop_ros.model.errors import ConfigError

Array = NDArray[np.float64]
AXES = 'xyz'


def axes_indices(axes: str, name: str) -> NDArray[np.intp]:
    if not axes or any(a not in AXES for a in axes) or len(set(axes)) != len(axes):
        msg = f'`{name}` must be a non-empty string of distinct letters from "xyz", got {axes!r}'
        raise ConfigError(msg)
    return np.array(sorted(AXES.index(a) for a in axes), dtype=np.intp)


def check_positive(name: str, value: float, allow_zero: bool = True) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)):
        kind = 'non-negative' if allow_zero else 'positive'
        msg = f'`{name}` must be a finite {kind} number, got {value!r}'
        raise ConfigError(msg)


def vec3(value: ArrayLike, name: str) -> Array:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        msg = f'`{name}` must be an array of 3 numbers, got {value!r}'
        raise ConfigError(msg) from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        msg = f'`{name}` must be a finite array of shape (3,), got {arr!r}'
        raise ConfigError(msg)
    return arr


def finite_time(t: object) -> float:
    """A tick's time t [s] as a float, or ConfigError (a non-finite time would poison every integral)."""
    if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)) or not math.isfinite(t):
        msg = f'`t` must be a finite time [s], got {t!r}'
        raise ConfigError(msg)
    return float(t)


def check_node(node: object, name: str) -> None:
    """`node` is None, a (module, node) pair of integers or a non-empty tuple of such pairs; ConfigError otherwise."""
    def is_pair(x: object) -> bool:
        return (isinstance(x, tuple) and len(x) == 2
                and all(isinstance(i, (int, np.integer)) and not isinstance(i, bool) for i in x))
    if node is None or is_pair(node):
        return
    if isinstance(node, tuple) and node and all(is_pair(x) for x in node):
        return
    msg = f'`{name}` must be None, a (module, node) pair of integers or a tuple of such pairs, got {node!r}'
    raise ConfigError(msg)


def node_pairs(node: object, n_modules: int, points_per_module: int) -> list[tuple[int, int]]:
    """The (module, node) pairs of a checked `node` (None: the tip), each inside the arm; ConfigError otherwise."""
    check_node(node, 'node')
    if node is None:
        pairs = [(n_modules - 1, points_per_module - 1)]
    elif isinstance(node[0], (int, np.integer)):  # type: ignore[index]
        pairs = [(int(node[0]), int(node[1]))]  # type: ignore[index]
    else:
        pairs = [(int(m), int(n)) for m, n in node]  # type: ignore[attr-defined]
    for module, point in pairs:
        if not (0 <= module < n_modules and 1 <= point <= points_per_module - 1):
            msg = (f'`node` must be (module in [0, {n_modules - 1}], node in [1, {points_per_module - 1}]) or a '
                   f'tuple of such pairs, got {node}')
            raise ConfigError(msg)
    return pairs


def tick_failure(status: int) -> str:
    """What a negative status of a compiled tick (`_kernels`) means."""
    if status <= -100:
        return f'the model is undefined at this state: {STATUS_MESSAGES.get(-100 - status, "EOM failure")}'
    if status == _kn.NOT_DEFINITE:
        return 'the mass matrix or the task solve lost positive definiteness'
    return f'the tick failed (status {status})'
