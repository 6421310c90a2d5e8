"""Argument checks shared by the controllers, the observer and the plants (ConfigError naming the argument)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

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
