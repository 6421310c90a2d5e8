"""`flop_bag`: inspect and repair rosbag2 MCAP recordings without ROS.

    flop_bag info BAG      what `ros2 bag info BAG` prints
    flop_bag repair BAG    rebuild the index and metadata.yaml of a killed recording

A bag that cannot be read gives one line on stderr and exit code 1, never a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys

from flop_ros.bags.errors import BagError
from flop_ros.bags.info import bag_info
from flop_ros.bags.repair import repair_bag


def main(argv: list[str] | None = None) -> int:
    """Run `flop_bag` with `argv` (default sys.argv[1:]); returns the exit code."""
    parser = argparse.ArgumentParser(prog='flop_bag', description='Inspect and repair rosbag2 MCAP recordings.')
    commands = parser.add_subparsers(dest='command', required=True)
    commands.add_parser('info', help='print what `ros2 bag info` prints').add_argument('bag')
    commands.add_parser('repair', help='rebuild index and metadata.yaml of a killed recording').add_argument('bag')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        if args.command == 'info':
            print(bag_info(args.bag))
        else:
            print(repair_bag(args.bag).describe())
        sys.stdout.flush()
    except BagError as exc:
        print(f'flop_bag {args.command}: error: {exc}', file=sys.stderr)
        return 1
    except BrokenPipeError:  # `flop_bag info BAG | head`: the reader left; stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


if __name__ == '__main__':
    sys.exit(main())
