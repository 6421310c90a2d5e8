"""Bag analysis benchmark: `flop_analyze` on a 100 s, 500 Hz suite bag, and `flop_identify` time and accuracy.

The bag is synthetic (flop_ros.bags.synthetic: the model on a rotating pressure profile, the suite's
topics at 500 Hz, /clock, backbone at 10 Hz, diagnostics at 1 Hz). Timing is what a user gets: the
console entry point in a fresh interpreter (start-up and imports included), median of REPEATS runs,
with and without plots; then an in-process breakdown (scan, decode, metrics, plots) of one run.
Identification: the identification staircase on a plant with known E, A_p and damping, fitted in a
fresh interpreter; the target is every parameter within 5 %.
"""

from __future__ import annotations

import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from flop_ros.bags.synthetic import (
    PLANT_FACTORS,
    RunSettings,
    identification_plant_bag,
    identification_profile,
    simulate_run,
    write_suite_bag,
)
from flop_ros.model import ModuleParams

DURATION = 100.0
RATE_HZ = 500.0
REPEATS = 3
ANALYZE_TARGET_S = 2.0
IDENTIFY_TOLERANCE = 0.05
TRUE_FACTORS = PLANT_FACTORS


def _suite_bag(path: Path) -> tuple[Path, float]:
    def pressure(t: float) -> np.ndarray:
        phase = 2 * np.pi * 0.5 * t - np.array([0.0, 2 * np.pi / 3, -2 * np.pi / 3])
        return 30e3 * (1.0 + np.cos(phase))

    def setpoint(t: float) -> tuple[float, float, float]:
        return 4e-3 * np.cos(np.pi * t), 4e-3 * np.sin(np.pi * t), 0.044

    rec = simulate_run([ModuleParams.stiff_flop()], DURATION, pressure, setpoint=setpoint,
                       settings=RunSettings(rate_hz=RATE_HZ, noise_std=1e-5, wrench_noise_std=0.01))
    write_suite_bag(path, rec)
    return path, sum(f.stat().st_size for f in path.iterdir()) / 2**20


def _fresh(args: list[str]) -> tuple[float, subprocess.CompletedProcess[str]]:
    """Wall time of a fresh interpreter running args; its CPU time is in _fresh.cpu (user + sys)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300, check=False)
    elapsed = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    _fresh.cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)  # type: ignore[attr-defined]
    return elapsed, proc


def _analyze_section(work: Path) -> bool:
    bag, size = _suite_bag(work / 'suite_100s')
    print(f'bag: {DURATION:.0f} s at {RATE_HZ:.0f} Hz, {size:.1f} MB')
    results = {}
    for label, extra in (('metrics + 6 plots', []), ('metrics only', ['--no-plots'])):
        times, cpus = [], []
        for _ in range(REPEATS):
            elapsed, proc = _fresh(['-m', 'flop_ros.bags.analyze', str(bag), '--out', str(work / 'out'), *extra])
            if proc.returncode != 0:
                print(f'flop_analyze failed: {proc.stderr.strip()}')
                return False
            times.append(elapsed)
            cpus.append(_fresh.cpu)  # type: ignore[attr-defined]
        results[label] = float(np.median(times))
        print(f'flop_analyze ({label}), fresh process: median {results[label]:.2f} s wall of {REPEATS} '
              f'(min {min(times):.2f} s), {float(np.median(cpus)):.2f} s CPU')
    from flop_ros.bags.analyze import analyze, load_run
    from flop_ros.bags.columns import decode_numeric, scan_bag
    from flop_ros.bags.plots import write_plots
    t0 = time.perf_counter()
    scan = scan_bag(bag)
    t1 = time.perf_counter()
    for topic in scan.topics.values():
        if topic.msgtype.endswith(('Stamped', 'MultiArray', 'Clock')):
            decode_numeric(topic)
    t2 = time.perf_counter()
    run = load_run(bag)
    t3 = time.perf_counter()
    metrics = analyze(run)
    t4 = time.perf_counter()
    write_plots(run, metrics, work / 'out')
    t5 = time.perf_counter()
    print(f'in process: scan {t1 - t0:.2f} s ({scan.message_count} messages, '
          f'{1e6 * (t1 - t0) / scan.message_count:.2f} us each), decode {t2 - t1:.2f} s, '
          f'load_run (both) {t3 - t2:.2f} s, metrics {t4 - t3:.2f} s, plots {t5 - t4:.2f} s')
    ok = results['metrics + 6 plots'] <= ANALYZE_TARGET_S
    print(f'target: analyze a 100 s 500 Hz bag in <= {ANALYZE_TARGET_S:g} s (fresh process, with plots): '
          f'{"PASS" if ok else "MISS"} ({results["metrics + 6 plots"]:.2f} s)')
    return ok


def _identify_section(work: Path) -> bool:
    bag = identification_plant_bag(work / 'plant')
    duration = identification_profile()[2]
    print(f'plant: E x{TRUE_FACTORS["E"]}, A_p x{TRUE_FACTORS["pressure_area"]}, damping x{TRUE_FACTORS["damping"]} '
          f'of Table I; {duration:.0f} s staircase, 250 Hz, 20 um tip noise')
    import json
    ok = True
    for params in ('E,pressure_area', 'E,pressure_area,damping'):
        out = work / 'fit.json'
        elapsed, proc = _fresh(['-m', 'flop_ros.bags.identify', str(bag), '--params', params, '--json', str(out)])
        if proc.returncode != 0:
            print(f'flop_identify failed: {proc.stderr.strip()}')
            return False
        fit = json.loads(out.read_text())
        errors = {k: fit['value'][k] / (fit['nominal'][k] * TRUE_FACTORS[k]) - 1.0 for k in fit['names']}
        good = all(abs(e) <= IDENTIFY_TOLERANCE for e in errors.values())
        ok &= good
        print(f'flop_identify --params {params}: {elapsed:.1f} s fresh process ({fit["time_s"]:.1f} s fit, '
              f'{fit["evaluations"]} evaluations, {fit["n_static"]} static points, {fit["n_segments"]} segments); '
              + ', '.join(f'{k} {100 * e:+.2f} % (+-{100 * fit["ci95"][k] / fit["value"][k]:.2f} %)'
                          for k, e in errors.items())
              + f'; residual rms {fit["residual_rms"] * 1e3:.3f} mm: {"PASS" if good else "MISS"}')
    return ok


def run() -> None:
    work = Path(tempfile.mkdtemp(prefix='flop_bench_bags_'))
    try:
        a = _analyze_section(work)
        i = _identify_section(work)
        print(f'bags analysis targets: {int(a) + int(i)}/2 met')
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == '__main__':
    run()
