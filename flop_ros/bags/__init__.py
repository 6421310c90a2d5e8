"""Bag tools on rosbag2 directories with MCAP storage: write, read, check, repair (no ROS needed).

The names below are imported on first use, so that `flop_analyze` (which needs none of the writing
side) starts without loading it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from flop_ros.bags.errors import BagError
    from flop_ros.bags.reader import RawMessage, iter_messages, open_bag, read_metadata
    from flop_ros.bags.repair import RepairReport, repair_bag
    from flop_ros.bags.writer import BagSummary, BagWriter, TopicRecord

_HOME = {'BagError': 'errors', 'RawMessage': 'reader', 'iter_messages': 'reader', 'open_bag': 'reader',
         'read_metadata': 'reader', 'RepairReport': 'repair', 'repair_bag': 'repair', 'BagSummary': 'writer',
         'BagWriter': 'writer', 'TopicRecord': 'writer'}

__all__ = ['BagError', 'BagSummary', 'BagWriter', 'RawMessage', 'RepairReport', 'TopicRecord', 'iter_messages',
           'open_bag', 'read_metadata', 'repair_bag']


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        msg = f'module {__name__!r} has no attribute {name!r}'
        raise AttributeError(msg)
    return getattr(importlib.import_module(f'{__name__}.{_HOME[name]}'), name)
