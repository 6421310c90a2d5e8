"""`flop_demo`: the paper's static comparison in four cases, printed as a table and drawn as a PNG.

Solves each case with Ritz, Ritz-Galerkin (3 and 5 points per module), constant curvature and the
Cosserat shooting reference, prints each method's tip position, solve time and tip error against
Cosserat, and writes `DIR/static_shapes.png` with the backbones of every method overlaid.
Usage: `flop_demo [--out DIR]` (default `report`).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from flop_ros.model import Equilibrium, Manipulator, ModuleParams

Array = NDArray[np.float64]

#: (method, points per module, label, short label, matplotlib style); the reference comes last
METHODS: tuple[tuple[str, int, str, str, dict[str, object]], ...] = (
    ('ritz', 3, 'Ritz (3 pts)', 'Ritz 3', {'color': 'tab:blue', 'ls': '--', 'lw': 1.6}),
    ('ritz_galerkin', 3, 'Ritz-Galerkin (3 pts)', 'R-G 3', {'color': 'tab:orange', 'ls': ':', 'lw': 2.2}),
    ('ritz_galerkin', 5, 'Ritz-Galerkin (5 pts)', 'R-G 5', {'color': 'tab:green', 'ls': '-.', 'lw': 1.4}),
    ('constant_curvature', 3, 'constant curvature', 'CC', {'color': 'tab:red', 'ls': '-', 'lw': 1.4}),
    ('cosserat', 3, 'Cosserat (reference)', 'Cosserat', {'color': '0.55', 'ls': '-', 'lw': 5.0, 'alpha': 0.45}),
)
REPEATS = 5
GRAVITY = (0.0, 0.0, 9.81)


@dataclass(frozen=True)
class DemoCase:
    """One static problem: pressures [kPa] per module (rows), tip force [N]."""

    title: str
    pressures_kpa: tuple[tuple[float, float, float], ...]
    force: tuple[float, float, float]

    @property
    def n_modules(self) -> int:
        """Number of stacked modules."""
        return len(self.pressures_kpa)

    def describe(self, sep: str = ', ') -> str:
        """The inputs in words, parts joined by `sep`."""
        parts = [f'{self.n_modules} module{"s" if self.n_modules > 1 else ""}',
                 f'tip force ({", ".join(f"{f:g}" for f in self.force)}) N']
        parts += [f'm{k} p = ({", ".join(f"{x:g}" for x in row)}) kPa' for k, row in enumerate(self.pressures_kpa)]
        return sep.join(parts)


CASES = (
    DemoCase('single curve', ((120.0, 0.0, 0.0),), (0.0, 0.0, 0.0)),
    DemoCase('S shape', ((150.0, 0.0, 0.0),), (1.0, 0.0, 0.0)),
    DemoCase('3D', ((100.0, 40.0, 0.0),), (0.0, 0.5, 0.0)),
    DemoCase('two modules', ((120.0, 0.0, 0.0), (0.0, 120.0, 0.0)), (0.5, 0.0, 0.0)),
)


def _strip_ros_args(argv: Sequence[str]) -> list[str]:
    """Argv without `--ros-args ... [--]` sections (rclpy's own rule when rclpy is installed)."""
    try:
        from rclpy.utilities import remove_ros_args
    except ImportError:
        out, skipping = [], False
        for arg in argv:
            if arg == '--ros-args':
                skipping = True
            elif skipping and arg == '--':
                skipping = False
            elif not skipping:
                out.append(arg)
        return out
    return list(remove_ros_args(list(argv)))


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Command line of `flop_demo` (ROS arguments are ignored)."""
    parser = argparse.ArgumentParser(prog='flop_demo', description=__doc__.split('\n\n')[0])
    parser.add_argument('--out', default='report', type=Path, metavar='DIR', help='output directory (default: report)')
    args = _strip_ros_args(sys.argv if argv is None else ['flop_demo', *argv])
    return parser.parse_args(args[1:])


def solve_case(case: DemoCase) -> list[tuple[str, Equilibrium, float]]:
    """(label, equilibrium, median solve time [s]) per method, timed after one warm-up solve."""
    robot = Manipulator([ModuleParams.stiff_flop()] * case.n_modules, gravity=GRAVITY, stretch_softening=True)
    pressures = np.array(case.pressures_kpa) * 1e3
    out = []
    for method, points, label, _, _ in METHODS:
        eq = robot.solve_static(pressures, case.force, method=method,  # type: ignore[arg-type]
                                points_per_module=points)
        times = []
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            eq = robot.solve_static(pressures, case.force, method=method,  # type: ignore[arg-type]
                                    points_per_module=points)
            times.append(time.perf_counter() - t0)
        out.append((label, eq, float(np.median(times))))
    return out


def print_case(index: int, case: DemoCase, results: list[tuple[str, Equilibrium, float]]) -> None:
    """One case as a table: tip position [mm], solve time [ms], tip error vs Cosserat [mm], speed-up."""
    ref_eq, ref_time = results[-1][1], results[-1][2]
    print(f'\n[{index}] {case.title}: {case.describe()}')
    print(f'    {"method":24s} {"tip x":>8s} {"tip y":>8s} {"tip z":>8s}  {"solve":>9s} {"vs cosserat":>11s} '
          f'{"speed-up":>8s}')
    for label, eq, t in results:
        tip = eq.tip_position * 1e3
        if eq is ref_eq:
            err, speed = f'{"(ref)":>11s}', f'{"1x":>8s}'
        else:
            err = f'{np.linalg.norm(eq.tip_position - ref_eq.tip_position) * 1e3:8.4f} mm'
            ratio = ref_time / t
            speed = f'{ratio:7.0f}x' if ratio >= 10 else f'{ratio:7.1f}x'
        note = '' if eq.converged else f'  NOT CONVERGED: {eq.message}'
        print(f'    {label:24s} {tip[0]:8.3f} {tip[1]:8.3f} {tip[2]:8.3f}  {t * 1e3:6.2f} ms {err} {speed}{note}')


def _box(ax: object, text: str, x: float, y: float, ha: str, va: str) -> None:
    ax.text(x, y, text, transform=ax.transAxes, fontsize=8, ha=ha, va=va, multialignment='left',  # type: ignore[attr-defined]
            bbox={'boxstyle': 'round', 'fc': 'white', 'ec': '0.7', 'alpha': 0.9})


def plot(cases: Sequence[DemoCase], all_results: Sequence[list[tuple[str, Equilibrium, float]]], path: Path) -> None:
    """Per case: backbones of every method in the x-z and y-z views [mm], and their distance to Cosserat."""
    fig = Figure(figsize=(4.2 * len(cases), 12.5), layout='constrained')
    axes = fig.subplots(3, len(cases), squeeze=False, height_ratios=(1.0, 1.0, 0.6))
    n_points = 60
    for col, (case, results) in enumerate(zip(cases, all_results, strict=True)):
        ref = results[-1][1]
        ref_pts = ref.backbone(n_points)
        arc = np.linspace(0.0, case.n_modules * ModuleParams.stiff_flop().length, n_points) * 1e3
        for row, (lateral, name) in enumerate(((0, 'x'), (1, 'y'))):
            ax = axes[row, col]
            for (method, points, label, _, style), (_, eq, _) in zip(METHODS, results, strict=True):
                pts = eq.backbone(n_points) * 1e3
                ax.plot(pts[:, lateral], pts[:, 2], label=label, **style)
                if (method, points) == ('ritz_galerkin', 3):
                    nodes = np.reshape(eq.q, (-1, 3)) * 1e3
                    ax.plot(nodes[:, lateral], nodes[:, 2], 'o', color=style['color'], ms=5,
                            label='Ritz-Galerkin (3 pts) states q')
            tip = ref.tip_position * 1e3
            ax.plot([tip[lateral]], [tip[2]], 'k+', ms=10, mew=1.5)
            ax.plot([0.0], [0.0], 'ks', ms=6)
            ax.set_aspect('equal', adjustable='datalim')
            ax.invert_yaxis()
            ax.grid(True, lw=0.4, alpha=0.6)
            ax.set_xlabel(f'{name} [mm]')
            ax.set_ylabel('z [mm] (down = along gravity)')
            title = f'{case.title}: {name}-z view'
            if row == 0:
                title = f'{case.title}\n{case.describe(chr(10))}\n\n{name}-z view'
            ax.set_title(title, fontsize=10)
        errors = [f'{short}: {np.linalg.norm(eq.tip_position - ref.tip_position) * 1e3:.3f} mm'
                  for (_, _, _, short, _), (_, eq, _) in zip(METHODS[:-1], results[:-1], strict=True)]
        # bottom corner on the side away from the tip, where no backbone runs
        if ref.tip_position[0] < 0.0:
            _box(axes[0, col], 'tip error\nvs Cosserat\n' + '\n'.join(errors), 0.97, 0.03, 'right', 'bottom')
        else:
            _box(axes[0, col], 'tip error\nvs Cosserat\n' + '\n'.join(errors), 0.03, 0.03, 'left', 'bottom')
        ax = axes[2, col]
        for (*_, style), (_, eq, _) in zip(METHODS[:-1], results[:-1], strict=True):
            dist = np.linalg.norm(eq.backbone(n_points) - ref_pts, axis=1) * 1e3
            ax.semilogy(arc[1:], np.maximum(dist[1:], 1e-6), **style)
        ax.set_ylim(5e-7, 10.0)
        ax.grid(True, which='major', lw=0.4, alpha=0.6)
        ax.set_xlabel('reference arc length s [mm]')
        ax.set_ylabel('distance to Cosserat [mm]\n(floored at 1e-6 mm)')
        ax.set_title('backbone error along the arm', fontsize=10)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc='outside lower center', ncol=len(labels), fontsize=9)
    fig.suptitle('STIFF-FLOP static shapes: Table I modules, gravity (0, 0, 9.81) m/s$^2$, stretch softening on '
                 '(+ = Cosserat tip, square = base)', fontsize=12)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `flop_demo`."""
    args = parse_args(argv)
    t0 = time.perf_counter()
    print('flop_demo: static equilibria of the STIFF-FLOP model (Sadati et al., IEEE RA-L 2018)')
    print('methods: Ritz and Ritz-Galerkin series (Eq. 21-22), constant curvature, Cosserat shooting (reference)')
    print(f'gravity {GRAVITY} m/s^2 in flop_base (+z along the undeformed backbone); input 1 bends toward -x')
    all_results = []
    for i, case in enumerate(CASES, start=1):
        results = solve_case(case)
        print_case(i, case, results)
        all_results.append(results)
    path = args.out / 'static_shapes.png'
    plot(CASES, all_results, path)
    print(f'\nwrote {path} (backbones of every method, x-z and y-z views) in {time.perf_counter() - t0:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
