"""Bag tools on rosbag2 directories with MCAP storage: write, read, check, repair (no ROS needed)."""

from flop_ros.bags.errors import BagError
from flop_ros.bags.reader import RawMessage, iter_messages, open_bag, read_metadata
from flop_ros.bags.repair import RepairReport, repair_bag
from flop_ros.bags.writer import BagSummary, BagWriter, TopicRecord

__all__ = ['BagError', 'BagSummary', 'BagWriter', 'RawMessage', 'RepairReport', 'TopicRecord', 'iter_messages',
           'open_bag', 'read_metadata', 'repair_bag']
