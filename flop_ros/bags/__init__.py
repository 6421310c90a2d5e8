"""Record, replay, analyse and identify on rosbag2 directories with MCAP storage."""
