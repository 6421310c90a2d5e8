"""`flop_sweep STUDY.yaml [--out DIR] [--workers N | --scheduler tcp://HOST:PORT]` and `flop_sweep report DIR`.

Runs a study (flop_ros.sweep.study) on a Dask LocalCluster of N worker processes (default 2, one
thread each), on an existing cluster, or serially (`--workers 0`); results stream into DIR (default
sweep_<name>) and an interrupted study resumes there. `report DIR` redraws the plots from DIR's table.
Exit codes: 0 done (failed runs are recorded, not an error), 1 a bad study or directory, 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from flop_ros.config_files import ConfigFileError


def _study_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='flop_sweep', description='Run a study of flop_ros closed-loop runs on Dask '
                                '(`flop_sweep report DIR` redraws the plots of a finished one).')
    p.add_argument('study', type=Path, help='the study file (YAML; see docs/studies.md)')
    p.add_argument('--out', type=Path, default=None, help='output directory (default: sweep_<study name>); '
                   'a study interrupted there resumes')
    p.add_argument('--workers', type=int, default=2, help='LocalCluster worker processes, one thread each '
                   '(default 2; 0 runs serially in this process)')
    p.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                   help='run on this existing Dask scheduler instead of a LocalCluster')
    p.add_argument('--retry-failed', action='store_true', help='run the runs recorded as failed or timed out again')
    p.add_argument('--no-plots', action='store_true', help='the table only')
    p.add_argument('--quiet', action='store_true', help='no progress line')
    return p


def _report_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='flop_sweep report', description='Redraw the plots of a study directory.')
    p.add_argument('dir', type=Path, help='the study\'s output directory')
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `flop_sweep`; returns the exit code."""
    args_in = list(sys.argv[1:] if argv is None else argv)
    try:
        if args_in[:1] == ['report']:
            args = _report_parser().parse_args(args_in[1:])
            from flop_ros.sweep.results import write_plots
            paths = write_plots(args.dir)
            print(f'flop_sweep: {len(paths)} plots in {args.dir / "plots"}')
            return 0
        args = _study_parser().parse_args(args_in)
        if args.workers < 0:
            print('flop_sweep: error: --workers must be >= 0', file=sys.stderr)
            return 2
        from flop_ros.sweep.execute import run_study
        from flop_ros.sweep.study import load_study
        study = load_study(args.study)
        out = args.out if args.out is not None else Path(f'sweep_{study.name}')
        where = (f'scheduler {args.scheduler}' if args.scheduler else
                 'serially' if args.workers == 0 else f'a LocalCluster of {args.workers} workers')
        print(f'flop_sweep: study {study.name} ({study.design} design, backend {study.run.backend}) on {where}, '
              f'results in {out}')
        summary = run_study(study, out, workers=args.workers, scheduler=args.scheduler,
                            retry_failed=args.retry_failed, progress=not args.quiet, plots=not args.no_plots)
    except ConfigFileError as err:
        print(f'flop_sweep: error: {err}', file=sys.stderr)
        return 1
    except (OSError, TimeoutError) as err:  # an unreachable scheduler, an unwritable output directory
        print(f'flop_sweep: error: {type(err).__name__}: {err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('flop_sweep: interrupted; rerun the same command to resume', file=sys.stderr)
        return 130
    print(f'flop_sweep: {summary.total} runs: {summary.skipped} already finished, {summary.ran} run now '
          f'({summary.failed} failed) in {summary.wall_s:.1f} s; table {summary.table}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
