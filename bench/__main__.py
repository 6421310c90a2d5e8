"""Run the benchmark sections: `python -m bench [SECTION ...]` (all sections by default)."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

from bench import (
    bags_analyze,
    bags_record,
    control,
    core_speed,
    dynamics,
    elastica_compare,
    envelope,
    nodes_driver,
    nodes_loop,
    nodes_tools,
    observer_dynamics,
    physical_arm,
    statics,
    sweep,
    viewer,
)

#: (name, run) in the order they run
SECTIONS: list[tuple[str, Callable[[], None]]] = [
    ('statics', statics.run),
    ('dynamics', dynamics.run),
    ('physical_arm', physical_arm.run),
    ('core_speed', core_speed.run),
    ('control', control.run),
    ('envelope', envelope.run),
    ('observer_dynamics', observer_dynamics.run),
    ('elastica', elastica_compare.run_side_by_side),
    ('nodes_driver', nodes_driver.run),
    ('nodes_loop', nodes_loop.run),
    ('nodes_tools', nodes_tools.run),
    ('bags_record', bags_record.run),
    ('bags_analyze', bags_analyze.run),
    ('sweep', sweep.run),
    ('viewer', viewer.run),
]


def main(argv: list[str]) -> int:
    names = [name for name, _ in SECTIONS]
    unknown = [a for a in argv if a not in names]
    if unknown:
        print(f'unknown section(s) {unknown}; available: {names}', file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    for name, run in SECTIONS:
        if argv and name not in argv:
            continue
        print(f'=== bench: {name} ===')
        run()
        print()
    print(f'bench finished in {time.perf_counter() - t0:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
