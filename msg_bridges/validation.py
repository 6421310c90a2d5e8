"""The error every bridge raises and the checks they share."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


class BridgeError(ValueError):
    """A message does not carry what the contract says it must (the text says what and why)."""


def finite_values(values: Sequence[float], what: str, length: int | None = None) -> Array:
    """The values as a new float64 array, checked for length and finiteness.

    Args:
        values: a message field (array.array('d'), list or tuple of floats).
        what: the message and field named in the error, e.g. 'pressure command'.
        length: the required number of entries; None accepts any.

    Raises:
        BridgeError: wrong length or a NaN/inf entry.
    """
    if length is not None and len(values) != length:
        msg = f'{what} has {len(values)} entries, expected {length}'
        raise BridgeError(msg)
    for value in values:
        if not math.isfinite(value):
            msg = f'{what} has non-finite entries: {list(values)}'
            raise BridgeError(msg)
    return np.array(values, dtype=np.float64)


def check_frame(frame_id: str, base_frame: str, what: str) -> None:
    """Accept `base_frame` and the empty frame (read as `base_frame`); BridgeError for any other frame."""
    if frame_id not in ('', base_frame):
        msg = f"{what} is in frame '{frame_id}', expected '{base_frame}' (or empty)"
        raise BridgeError(msg)
