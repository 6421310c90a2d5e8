"""Exception hierarchy of the model core."""

from __future__ import annotations


class FlopError(Exception):
    """Base class of every error raised by flop_ros."""


class ConfigError(FlopError, ValueError):
    """A parameter or input is outside its allowed range or has the wrong shape."""


class StaticSolveError(FlopError, RuntimeError):
    """A static equilibrium solve did not converge and a converged result was required."""
