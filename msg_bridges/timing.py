"""builtin_interfaces/Time <-> integer nanoseconds (the suite's stamps are exact integers)."""

from __future__ import annotations

from builtin_interfaces.msg import Time

NS_PER_S = 1_000_000_000


def stamp_ns(stamp: Time) -> int:
    """A stamp in integer nanoseconds, sec * 1e9 + nanosec."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def set_stamp(stamp: Time, t_ns: int) -> None:
    """Write t_ns [ns] into an existing stamp (no allocation)."""
    stamp.sec, stamp.nanosec = divmod(int(t_ns), NS_PER_S)


def time_msg(t_ns: int) -> Time:
    """A new stamp for t_ns [ns]."""
    sec, nanosec = divmod(int(t_ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)
