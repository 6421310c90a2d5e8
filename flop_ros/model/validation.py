"""Argument checks shared by the statics and the dynamics: numbers, 3-vectors, time spans, option integers.

The lowest layer of the model's Python side (it imports only `errors`), so that `manipulator` and
`dynamics` can both use it without importing each other. Every check raises `ConfigError` naming the
argument.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flop_ros.model.errors import ConfigError

Array = NDArray[np.float64]
POINTS_PER_MODULE = (3, 4, 5)


def as_float_array(value: ArrayLike, name: str) -> Array:
    """A C-contiguous float64 array of `value`, raising ConfigError naming the argument when it is not numeric.

    Numbers, sequences of numbers and numeric arrays (any integer or float dtype, any layout) are
    accepted; strings, booleans, complex numbers and objects are refused.
    """
    if type(value) is np.ndarray and value.dtype == np.float64 and value.flags.c_contiguous:
        return value  # the common case, without numpy's conversion machinery
    try:
        raw = np.asarray(value)
        if raw.dtype.kind not in 'iuf':
            raise TypeError
        return np.ascontiguousarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        msg = f'`{name}` must be an array of numbers, got {value!r}'
        raise ConfigError(msg) from None


def all_finite(arr: Array) -> bool:
    """Whether every entry is finite (for the few entries of an input, cheaper than np.isfinite)."""
    return all(map(math.isfinite, arr.ravel().tolist()))


def as_vector3(value: ArrayLike, name: str) -> Array:
    """Coerce a finite 3-vector, or raise ConfigError naming the argument."""
    arr = as_float_array(value, name)
    if arr.shape != (3,):
        msg = f'`{name}` must have shape (3,), got {arr.shape}'
        raise ConfigError(msg)
    if not all_finite(arr):
        msg = f'`{name}` must be finite, got {arr.tolist()}'
        raise ConfigError(msg)
    return arr


def positive_seconds(value: object, name: str) -> float:
    """A time span as a positive finite float [s], or ConfigError naming the argument (a bool is refused)."""
    if isinstance(value, bool):
        msg = f'`{name}` must be a positive number of seconds, got {value!r}'
        raise ConfigError(msg)
    try:
        seconds = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        msg = f'`{name}` must be a positive number of seconds, got {value!r}'
        raise ConfigError(msg) from None
    if not (seconds > 0.0 and math.isfinite(seconds)):
        msg = f'`{name}` must be a positive finite number of seconds, got {value!r}'
        raise ConfigError(msg)
    return seconds


def is_integer(value: object) -> bool:
    """Whether value is an integer option: an int or numpy integer, not a bool (3.0 and True are refused)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def check_points_per_module(value: object) -> int:
    """Series points per module including the base, one of POINTS_PER_MODULE, as an int; ConfigError otherwise."""
    if not (is_integer(value) and value in POINTS_PER_MODULE):
        msg = f'`points_per_module` must be one of {POINTS_PER_MODULE} (an integer), got {value!r}'
        raise ConfigError(msg)
    return int(value)
