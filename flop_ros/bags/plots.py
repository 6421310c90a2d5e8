"""PNG plots of an analysed run (matplotlib, Agg): one figure per question, written only when its topics exist.

tracking_time.png   tip and setpoint x, y (one axes) and z against sim time
task_space.png      tip path and setpoints in the x-y plane
tracking_error.png  x-y and 3D distance of the tip from the held setpoint
pressures.png       applied and commanded pressure of every input, with the bounds
wrench.png          estimated against applied tip force
timing.png          achieved rate of every topic; real-time factor and missed periods over time

Long series are decimated to the figure's pixel resolution: per pixel column of consecutive samples
the smallest and the largest of every value are kept, so peaks and steps look as they
would with every sample drawn, and a 100 s, 500 Hz run draws a few thousand points per figure.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from flop_ros.bags.analyze import Run

DPI = 90
PIXELS = int(0.87 * 8 * DPI)  # width of the widest axes [px] (8 in figures, 87 % of it inside the margins)


def _thin(t: NDArray[Any], *values: NDArray[Any]) -> list[NDArray[Any]]:
    """The samples of (t, values) a line PIXELS wide needs: per bin (pixel column), each column's min and max."""
    n = len(t)
    k = n // PIXELS
    if k < 3:
        return [t, *values]
    m = PIXELS * k
    base = np.arange(0, m, k)
    keep = [base[:1], np.arange(m, n)]
    for v in values:
        bins = v[:m].reshape(PIXELS, k, -1)
        keep += [(bins.argmin(axis=1) + base[:, None]).ravel(), (bins.argmax(axis=1) + base[:, None]).ravel()]
    idx = np.unique(np.concatenate(keep))
    return [t[idx], *(v[idx] for v in values)]


def write_plots(run: Run, metrics: dict[str, Any], out: Path) -> list[Path]:
    """Write every plot whose topics the run has into `out`; returns the files written."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    # fixed margins instead of a layout engine: tight or constrained layout doubles the drawing time
    # a fixed title height: matplotlib otherwise measures every tick label to place each title
    plt.rcParams.update({'figure.subplot.left': 0.1, 'figure.subplot.right': 0.97, 'figure.subplot.bottom': 0.13,
                         'figure.subplot.top': 0.93, 'figure.subplot.hspace': 0.3, 'axes.titley': 1.0})

    written: list[Path] = []

    def save(fig: Any, name: str) -> None:
        path = out / name
        fig.savefig(path, dpi=DPI, pil_kwargs={'compress_level': 1})
        plt.close(fig)
        written.append(path)

    num, t0 = run.numeric, run.t0
    if 'tip_pose' in num and len(num['tip_pose'].log_time):
        t_tip, tip = run.sim_time('tip_pose') - t0, num['tip_pose'].values[:, :3] * 1e3
        has_sp = 'tip_setpoint' in num and len(num['tip_setpoint'].log_time) > 0
        if has_sp:
            t_sp, sp = run.sim_time('tip_setpoint') - t0, num['tip_setpoint'].values * 1e3
        # x and y share one axes (the tracked directions), z (near the length) has its own
        fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True, gridspec_kw={'height_ratios': [2, 1]})
        for ax, components in zip(axes, ((0, 1), (2,)), strict=True):
            for i in components:
                line, = ax.plot(*_thin(t_tip, tip[:, i]), lw=1.0, label=f'tip {"xyz"[i]}')
                if has_sp:
                    ax.step(*_thin(t_sp, sp[:, i]), where='post', lw=1.0, ls='--', color=line.get_color(),
                            label=f'setpoint {"xyz"[i]}')
            ax.grid(alpha=0.3)
            ax.legend(loc='upper right', fontsize=7, ncol=2)
        axes[0].set_ylabel('x, y [mm]')
        axes[1].set_ylabel('z [mm]')
        axes[0].set_title('tip against setpoint')
        axes[-1].set_xlabel('sim time [s]')
        save(fig, 'tracking_time.png')

        fig, ax = plt.subplots(figsize=(6, 6))
        path = _thin(np.arange(len(tip)), tip[:, :2])[1]
        ax.plot(path[:, 0], path[:, 1], lw=1.0, label='tip')
        if has_sp:
            path = _thin(np.arange(len(sp)), sp[:, :2])[1]
            ax.plot(path[:, 0], path[:, 1], ls='--', lw=1.0, label='setpoint')
        ax.set_xlabel('x [mm]')
        ax.set_ylabel('y [mm]')
        ax.set_aspect('equal', adjustable='datalim')
        ax.grid(alpha=0.3)
        ax.legend(loc='upper right')
        ax.set_title('task space (flop_base, x-y)')
        save(fig, 'task_space.png')

        if has_sp:
            from flop_ros.bags.analyze import held
            t_all = run.sim_time('tip_pose')
            target, valid = held(run.sim_time('tip_setpoint'), num['tip_setpoint'].values, t_all)
            err = (num['tip_pose'].values[:, :3] - target)[valid] * 1e3
            t_err = t_all[valid] - t0
            xy, xyz = np.hypot(err[:, 0], err[:, 1]), np.linalg.norm(err, axis=1)
            fig, ax = plt.subplots(figsize=(8, 3.5))
            ax.plot(*_thin(t_err, xy), lw=1.0, label='x-y')
            ax.plot(*_thin(t_err, xyz), lw=0.8, alpha=0.7, label='3D')
            rms = ((metrics.get('tracking') or {}).get('xy_m') or {}).get('rms')
            if rms is not None:
                ax.axhline(rms * 1e3, color='k', lw=0.8, ls=':', label=f'x-y rms {rms * 1e3:.3g} mm')
            ax.set_xlabel('sim time [s]')
            ax.set_ylabel('tracking error [mm]')
            ax.grid(alpha=0.3)
            ax.legend(loc='upper right')
            save(fig, 'tracking_error.png')

    pressure_roles = [r for r in ('applied_pressure', 'pressure_command') if r in num and len(num[r].log_time)]
    if pressure_roles:
        fig, ax = plt.subplots(figsize=(8, 4))
        colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
        for role, style in zip(pressure_roles, ('-', '--'), strict=False):
            t_p, p = run.sim_time(role) - t0, num[role].values * 1e-3
            for i in range(p.shape[1]):
                label = f'{"applied" if role == "applied_pressure" else "command"} m{i // 3}_p{i % 3 + 1}'
                ax.plot(*_thin(t_p, p[:, i]), ls=style, lw=1.0, color=colors[i % len(colors)], label=label)
        ax.axhline(0.0, color='k', lw=0.8)
        bound = (metrics.get('pressure') or {}).get('pressure_max_pa')
        if bound is not None:
            ax.axhline(bound * 1e-3, color='r', lw=0.8, ls=':', label='pressure_max')
        ax.set_xlabel('sim time [s]')
        ax.set_ylabel('pressure [kPa]')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2, loc='upper right')
        ax.set_title('pressures against their bounds')
        save(fig, 'pressures.png')

    truth_role = 'applied_wrench' if 'applied_wrench' in num else 'external_wrench'
    if 'estimated_wrench' in num or truth_role in num:
        fig, ax = plt.subplots(figsize=(8, 4))
        colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
        for w_role in (truth_role, 'estimated_wrench'):
            style, width = ('--', 0.8) if w_role == 'estimated_wrench' else ('-', 1.5)
            if w_role not in num or not len(num[w_role].log_time):
                continue
            t_w, w = run.sim_time(w_role) - t0, num[w_role].values
            for i in range(3):
                ax.plot(*_thin(t_w, w[:, i]), ls=style, lw=width, color=colors[i],
                        label=f'{w_role.split("_")[0]} F{"xyz"[i]}')
        ax.set_ylabel('tip force [N]')
        ax.set_xlabel('sim time [s]')
        ax.grid(alpha=0.3)
        ax.legend(loc='upper right', fontsize=7, ncol=2)
        ax.set_title('estimated against applied tip force')
        save(fig, 'wrench.png')

    save_timing(run, metrics, plt, save)
    return written


def save_timing(run: Run, metrics: dict[str, Any], plt: Any, save: Any) -> None:
    """Achieved rates per topic (bars) and the real-time factor / missed periods over log time."""
    topics = metrics['topics']
    names = [n for n in topics if topics[n].get('rate_hz')]
    fig, (ax_rate, ax_rtf) = plt.subplots(2, 1, figsize=(8, 2.0 + 0.25 * len(names) + 2.5),
                                          gridspec_kw={'height_ratios': [max(1.0, 0.25 * len(names)), 1.2]})
    fig.subplots_adjust(left=0.3, right=0.9, hspace=0.45)
    ax_rate.barh(names, [topics[n]['rate_hz'] for n in names], label='log time')
    sim = [topics[n].get('rate_sim_hz') or 0.0 for n in names]
    ax_rate.barh(names, sim, height=0.3, label='sim time')
    ax_rate.set_xlabel('achieved rate [Hz]')
    ax_rate.legend(fontsize=7, loc='lower right')
    ax_rate.tick_params(axis='y', labelsize=7)
    ref_role = 'clock' if 'clock' in run.numeric else 'tip_pose'
    ref = run.numeric.get(ref_role)
    log0 = min(t.log_time.min() for t in run.scan.topics.values() if t.log_ns)
    if ref is not None and len(ref.log_time) >= 2:
        edges = np.arange(ref.log_time[0], ref.log_time[-1] + 1e-9, 1.0)
        if len(edges) >= 2:
            sim_at = np.interp(edges, ref.log_time, ref.stamp)
            ax_rtf.step(edges[1:] - log0, np.diff(sim_at) / np.diff(edges), where='pre', lw=1.0,
                        label=f'real-time factor ({run.topics[ref_role].topic})')
    ax_rtf.set_xlabel('log time [s]')
    ax_rtf.set_ylabel('sim s / wall s')
    ax_rtf.grid(alpha=0.3)
    missed = [(t - log0, float(v['missed_periods'])) for t, v in run.driver if _is_number(v.get('missed_periods'))]
    if missed:  # the driver's counter, scaled onto the real-time factor's axes
        top = max(m for _, m in missed)
        scale = (ax_rtf.get_ylim()[1] / top) if top > 0 else 1.0
        ax_rtf.step([t for t, _ in missed], [m * scale for _, m in missed], where='post', color='r', lw=1.0,
                    label=f'missed periods (max {top:g}, scaled)' if top > 0 else 'missed periods: 0')
    if ax_rtf.get_legend_handles_labels()[0]:
        ax_rtf.legend(fontsize=7, loc='upper left')
    save(fig, 'timing.png')


def _is_number(text: str | None) -> bool:
    try:
        float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False
    return True
