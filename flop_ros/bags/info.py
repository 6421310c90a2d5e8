"""`flop_bag info`: the summary `ros2 bag info` prints, from a checked bag."""

from __future__ import annotations

import time
from pathlib import Path

from flop_ros.bags.reader import mcap_path, open_bag

_LABEL = 19  # width of ros2 bag info's label column ('Topic information: ')


def _size(n_bytes: int) -> str:
    if n_bytes < 1024:
        return f'{n_bytes} B'
    size = n_bytes / 1024.0
    for unit in ('KiB', 'MiB'):
        if size < 1024.0:
            return f'{size:.1f} {unit}'
        size /= 1024.0
    return f'{size:.1f} GiB'


def _stamp(ns: int) -> str:
    sec, nsec = divmod(ns, 1_000_000_000)
    return f'{time.strftime("%b %d %Y %H:%M:%S", time.localtime(sec))}.{nsec:09d} ({sec}.{nsec:09d})'


def bag_info(bag: str | Path) -> str:
    """The text of ``ros2 bag info BAG`` for `bag`; raises BagError for a damaged or killed bag."""
    bag = Path(bag)
    summary = open_bag(bag)
    path = mcap_path(bag)
    duration = summary.end_ns - summary.start_ns if summary.message_count else 0
    lines = [
        ('Files:', path.name),
        ('Bag size:', _size(path.stat().st_size)),
        ('Storage id:', 'mcap'),
        ('ROS Distro:', summary.ros_distro or 'unknown'),
        ('Duration:', f'{duration // 1_000_000_000}.{duration % 1_000_000_000:09d}s'),
        ('Start:', _stamp(summary.start_ns)),
        ('End:', _stamp(summary.start_ns + duration)),
        ('Messages:', str(summary.message_count)),
    ]
    out = [f'{label:<{_LABEL}}{value}' for label, value in lines]
    width = max((len(t.name) for t in summary.topics), default=0)
    topics = [f'Topic: {t.name:<{width}} | Type: {t.msgtype} | Count: {t.message_count} | '
              f'Serialization Format: {t.serialization_format}' for t in summary.topics]
    out.append(f'{"Topic information:":<{_LABEL}}' + (topics[0] if topics else ''))
    out.extend(' ' * _LABEL + line for line in topics[1:])
    out.append(f'{"Service:":<{_LABEL}}0')
    out.append('Service information: ')
    return '\n'.join(out)
