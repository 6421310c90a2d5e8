"""Checked reading of the suite's YAML files (scenarios, bringup): errors name the file and the key path."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import yaml
from numpy.typing import NDArray

from flop_ros.model.errors import ConfigError

Array = NDArray[np.float64]


class ConfigFileError(ConfigError):
    """A YAML file of the suite is missing or malformed; the message names the file and the key."""


def read_yaml(path: Path, what: str, error: type[ConfigFileError] = ConfigFileError) -> object:
    """The parsed YAML of a file; `what` ('scenario file') is quoted when it cannot be read.

    Raises:
        error: the file cannot be read or is not YAML.
    """
    try:
        text = path.read_text()
    except OSError as err:
        msg = f'{path}: cannot read the {what} ({err.strerror})'
        raise error(msg) from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        msg = f'{path}: not valid YAML ({err})'
        raise error(msg) from None


class MappingReader:
    """Checked access to one mapping of a file.

    Args:
        source: the file name quoted in errors.
        path: the key path of this mapping ('' at the top, 'profiles.tip_setpoint[1]' deeper).
        data: the parsed mapping.
        error: the exception class raised.
    """

    def __init__(self, source: str, path: str, data: object, error: type[ConfigFileError] = ConfigFileError) -> None:
        self.source, self.path, self.error = source, path, error
        if not isinstance(data, Mapping):
            self.fail(f'must be a mapping, got {type(data).__name__}')
        self.data: Mapping[str, Any] = data

    def child(self, key: str, data: object) -> MappingReader:
        """A reader of a nested mapping at `key` (e.g. 'nodes[2]')."""
        return MappingReader(self.source, f'{self.path}.{key}' if self.path else key, data, self.error)

    def fail(self, what: str, key: str | None = None) -> NoReturn:
        """Raise the error for this mapping (or its `key`)."""
        where = self.path if key is None else (f'{self.path}.{key}' if self.path else key)
        msg = f'{self.source}: `{where or "<top level>"}` {what}'
        raise self.error(msg)

    def check_keys(self, allowed: frozenset[str]) -> None:
        """Refuse keys outside `allowed` (typos)."""
        unknown = sorted(set(self.data) - allowed)
        if unknown:
            self.fail(f'has unknown key(s) {unknown}; allowed: {sorted(allowed)}')

    def number(self, key: str, default: float | None = None, positive: bool = False) -> float:
        """A finite number (required when default is None)."""
        if key not in self.data:
            if default is None:
                self.fail('is required', key)
            return float(default)
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.fail(f'must be a finite number, got {value!r}', key)
        if positive and value <= 0.0:
            self.fail(f'must be positive, got {value!r}', key)
        return float(value)

    def vector(self, key: str, length: int) -> Array:
        """A list of `length` finite numbers (the key must be present)."""
        value = self.data[key]
        if (not isinstance(value, list) or len(value) != length
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                           for v in value)):
            self.fail(f'must be a list of {length} finite numbers, got {value!r}', key)
        return np.array(value, dtype=float)

    def text(self, key: str, default: str) -> str:
        """A string."""
        value = self.data.get(key, default)
        if not isinstance(value, str):
            self.fail(f'must be a string, got {value!r}', key)
        return value

    def flag(self, key: str, default: bool) -> bool:
        """A boolean."""
        value = self.data.get(key, default)
        if not isinstance(value, bool):
            self.fail(f'must be true or false, got {value!r}', key)
        return value

    def strings(self, key: str) -> list[str]:
        """A list of strings (empty when absent)."""
        value = self.data.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            self.fail(f'must be a list of strings, got {value!r}', key)
        return list(value)

    def mapping(self, key: str) -> dict[str, Any]:
        """A mapping with string keys (empty when absent)."""
        value = self.data.get(key, {})
        if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
            self.fail(f'must be a mapping with string keys, got {value!r}', key)
        return dict(value)
