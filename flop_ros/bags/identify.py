"""`flop_identify BAG`: fit model parameters to a recording by replaying its inputs through the model.

As the paper identifies E and mu from recorded static points and dynamic motion (Sec. V):

- static points: the last `rest_window` seconds of every interval where the applied pressures and the
  applied tip load stay constant for at least `min_rest` seconds and the tip has stopped drifting; the
  model's rest state for those mean inputs (`RitzDynamics.equilibrium` of the suite's form, or
  `Manipulator.solve_static` with `--static-solver METHOD`) is compared with the mean recorded tip.
- dynamic segments: from just before each input change that leaves a static point, `dynamic_window`
  seconds of the recorded pressures (linearly interpolated: the applied pressure is continuous behind
  the actuator lag) and tip load (zero-order hold) are replayed through `RitzDynamics`, started at the
  recorded `state` (q, q_dot) when the bag has one of the replayed form, else at the model's rest
  state, and the simulated tip is compared with the recorded one.

The residual (model tip - recorded tip, [m]) is minimised with scipy's least_squares over the chosen
parameters, scaled by their nominal values; every module gets the same value. Confidence intervals come
from the Jacobian at the solution and the residual variance: cov = s^2 (J^T J)^-1, s^2 = SSR / (m - n),
95 % interval = t(0.975, m - n) * sqrt(diag cov). Pressure alone fixes only A_p / E (bending and
elongation both scale so): fitting both needs static points under tip loads; the report's correlation
says when a pair is not separable. Damping needs dynamic segments.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flop_ros.bags.analyze import AnalysisError, Run, held, load_run
from flop_ros.bags.columns import decode_messages
from flop_ros.bags.errors import BagError

Array = NDArray[np.float64]

#: name -> (the ModuleParams fields it sets, help); 'damping' scales both damping fields by one factor
PARAMETERS: dict[str, tuple[tuple[str, ...], str]] = {
    'E': (('youngs_modulus',), "Young's modulus E [Pa]"),
    'pressure_area': (('pressure_area',), 'pressure area per chamber A_p [m^2]'),
    'damping': (('damping_linear', 'damping_angular'), 'both dampings mu_v, mu_u by one factor'),
    'damping_linear': (('damping_linear',), 'linear damping mu_v [N s/m]'),
    'damping_angular': (('damping_angular',), 'angular damping mu_u [N m s/rad]'),
    'retardation_time': (('retardation_time',), "Kelvin-Voigt retardation time tau [s] (damping 'kelvin_voigt')"),
}
ALIASES = {'youngs_modulus': 'E', 'A_p': 'pressure_area', 'mu_v': 'damping_linear', 'mu_u': 'damping_angular',
           'tau': 'retardation_time'}
#: the parameters of Table I's mu (the 'lumped' and 'distributed' laws) and of the Kelvin-Voigt law
MU_DAMPING = {'damping', 'damping_linear', 'damping_angular'}
DAMPING = MU_DAMPING | {'retardation_time'}
STATIC_SOLVERS = ('dynamics', 'ritz_galerkin', 'ritz', 'cosserat', 'constant_curvature')


class IdentificationError(Exception):
    """The recording cannot support the fit asked for (no static point, missing topics, bad option)."""


@dataclass(frozen=True)
class Form:
    """The model form replayed (DESIGN.md section 3); the defaults are the suite's (config/stiff_flop.yaml).

    Precedence in flop_identify: command-line flags, then the bag's `state` names, then --config, then these.
    """

    n_modules: int = 1
    points_per_module: int = 3
    shear: bool = True
    method: str = 'rosenbrock2'
    dt: float = 1e-3
    damping: str = 'kelvin_voigt'


@dataclass
class StaticPoint:
    """Mean inputs and tip over one rest window."""

    t: float
    pressures: Array
    force: Array
    torque: Array
    tip: Array


@dataclass
class Segment:
    """A dynamic segment: recorded inputs (held) and tip samples from t_start (at rest) on."""

    t_start: float
    t_input: Array
    pressures: Array
    wrench: Array
    t_tip: Array
    tip: Array
    q0: Array | None = None
    v0: Array | None = None


@dataclass
class Recording:
    """What identification uses from a run."""

    t_tip: Array
    tip: Array
    t_input: Array
    pressures: Array
    wrench: Array
    statics: list[StaticPoint] = field(default_factory=list)
    segments: list[Segment] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def infer_form(run: Run, n_inputs: int | None, fallback: Form | None = None) -> Form:
    """n_modules, points per module and shear from the bag's `state` names (DESIGN.md section 2).

    Without a state topic: `fallback` (default Form()) with n_modules from the pressure count.
    """
    topic = run.topics.get('state')
    msgs = decode_messages(topic, indices=[0]) if topic is not None and topic.sizes else []
    if not msgs:
        return replace(fallback or Form(), n_modules=max(1, (n_inputs or 3) // 3))
    names = list(msgs[0][1].name)
    modules = sorted({n.split('_', 1)[0] for n in names if n[:1] == 'm' and n.split('_', 1)[0][1:].isdigit()})
    nodes = [n for n in names if n.startswith('m0_') and n.endswith('_x') and 'shear' not in n]
    return replace(fallback or Form(), n_modules=max(1, len(modules)), points_per_module=len(nodes) + 1,
                   shear='base_slope_x' in names)


def start_state(run: Run, t: float) -> tuple[float, Array | None, Array | None]:
    """(stamp, q, q_dot) of the last `state` message stamped at or before sim time t; (t, None, None) without."""
    topic = run.topics.get('state')
    if topic is None or not topic.sizes:
        return t, None, None
    times = topic.header_stamps()
    index = int(np.searchsorted(times, t, side='right')) - 1
    msgs = decode_messages(topic, indices=[index]) if index >= 0 else []
    if not msgs:
        return t, None, None
    msg = msgs[0][1]
    q, v = np.asarray(msg.position, dtype=float), np.asarray(msg.velocity, dtype=float)
    return float(times[index]), q, (v if v.shape == q.shape else None)


def extract(run: Run, *, min_rest: float = 0.5, rest_window: float = 0.3, rest_speed: float = 2e-3,
            pressure_tol: float = 300.0, force_tol: float = 5e-3, dynamic_window: float = 0.5,
            dynamic_rate: float = 200.0) -> Recording:
    """Static points and dynamic segments of a run (tolerances in Pa, N, s, m/s; see the module docstring).

    Raises:
        IdentificationError: no tip_pose, or neither applied_pressure nor pressure_command.
    """
    if 'tip_pose' not in run.numeric or not len(run.numeric['tip_pose'].log_time):
        msg = 'the bag has no tip_pose: nothing to fit'
        raise IdentificationError(msg)
    notes = []
    p_role = 'applied_pressure' if 'applied_pressure' in run.numeric else 'pressure_command'
    if p_role not in run.numeric:
        msg = 'the bag has neither applied_pressure nor pressure_command: no inputs to replay'
        raise IdentificationError(msg)
    if p_role == 'pressure_command':
        notes.append('no applied_pressure: replaying pressure_command (actuator lag and clamping ignored)')
    w_role = next((r for r in ('applied_wrench', 'external_wrench') if r in run.numeric), None)
    if w_role is None:
        notes.append('no applied_wrench or external_wrench: tip load taken as zero')
    t_tip, tip = run.sim_time('tip_pose'), run.numeric['tip_pose'].values[:, :3]
    t_p, p = run.sim_time(p_role), run.numeric[p_role].values
    if w_role is not None:
        t_w, w = run.sim_time(w_role), run.numeric[w_role].values
        if w_role == 'applied_wrench' and len(t_w) >= 2:  # the driver's echo: the load of the period ending there
            t_w = np.concatenate([[2 * t_w[0] - t_w[1]], t_w[:-1]])
        t_input = np.union1d(t_p, t_w)
        wrench = held(t_w, w, t_input)[0]
    else:
        t_input, wrench = t_p, np.zeros((len(t_p), 6))
    pressures = held(t_p, p, t_input)[0]
    rec = Recording(t_tip=t_tip, tip=tip, t_input=t_input, pressures=pressures, wrench=wrench, notes=notes)
    # plateaus of the inputs at the tip samples: a new one starts where the inputs leave the current one's start
    p_at, w_at = held(t_input, pressures, t_tip)[0], held(t_input, wrench, t_tip)[0]
    starts = [0]
    changed = np.flatnonzero((np.diff(p_at, axis=0) != 0).any(axis=1) | (np.diff(w_at, axis=0) != 0).any(axis=1)) + 1
    for i in changed.tolist():  # only where an input moved can a plateau end
        s = starts[-1]
        if (np.abs(p_at[i] - p_at[s]).max() > pressure_tol or np.abs(w_at[i] - w_at[s]).max() > force_tol):
            starts.append(i)
    bounds = [*starts, len(t_tip)]
    prev_static = False
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if prev_static and a > 0:  # an input change that leaves a rest state: a dynamic segment
            t0, q0, v0 = start_state(run, t_tip[a] - 0.05)
            t1 = min(t0 + dynamic_window, t_tip[b - 1])
            sel = (t_tip > t0) & (t_tip <= t1)
            keep = np.flatnonzero(sel)[::max(1, round(1.0 / (dynamic_rate * np.median(np.diff(t_tip)))))]
            in_sel = (t_input >= t0 - 1.0) & (t_input <= t1 + 0.1)
            rec.segments.append(Segment(t0, t_input[in_sel], pressures[in_sel], wrench[in_sel], t_tip[keep], tip[keep],
                                        q0, v0))
        prev_static = False
        if t_tip[b - 1] - t_tip[a] < min_rest:
            continue
        win = (t_tip >= t_tip[b - 1] - rest_window) & (np.arange(len(t_tip)) >= a) & (np.arange(len(t_tip)) < b)
        tw, xw = t_tip[win], tip[win]
        if len(tw) < 3:
            continue
        slope = np.polyfit(tw - tw.mean(), xw, 1)[0]
        if np.abs(slope).max() > rest_speed:
            notes.append(f'inputs constant at t = {tw[0]:.2f}..{tw[-1]:.2f} s but the tip drifts '
                         f'{np.abs(slope).max() * 1e3:.2g} mm/s: not a static point')
            continue
        rec.statics.append(StaticPoint(t=float(tw.mean()), pressures=p_at[win].mean(axis=0),
                                       force=w_at[win, :3].mean(axis=0), torque=w_at[win, 3:].mean(axis=0),
                                       tip=xw.mean(axis=0)))
        prev_static = True
    return rec


class Model:
    """The arm for one parameter vector, with warm starts of the static solves kept between evaluations."""

    def __init__(self, nominal: Any, names: Sequence[str], form: Form, static_solver: str, gravity: Array,
                 softening: bool) -> None:
        self.nominal, self.names, self.form = nominal, list(names), form
        self.static_solver, self.gravity, self.softening = static_solver, gravity, softening
        self.warm: dict[int, Array] = {}

    def params(self, x: Array) -> Any:
        """ModuleParams with the scaled parameters x (x = value / nominal) applied."""
        changes: dict[str, float] = {}
        for name, scale in zip(self.names, x.tolist(), strict=True):
            for f in PARAMETERS[name][0]:
                changes[f] = getattr(self.nominal, f) * scale
        return replace(self.nominal, **changes)

    def residual(self, x: Array, rec: Recording, use_static: bool, use_dynamic: bool) -> Array:
        """Model tip - recorded tip [m] over the static points then the dynamic segments, flattened."""
        from flop_ros.model import Manipulator, RitzDynamics

        robot = Manipulator([self.params(x)] * self.form.n_modules, gravity=self.gravity,
                            stretch_softening=self.softening)
        dyn = RitzDynamics(robot, self.form.points_per_module, self.form.method,  # type: ignore[arg-type]
                           shear=self.form.shear, damping=self.form.damping)  # type: ignore[arg-type]
        parts: list[Array] = []
        if use_static:
            for i, sp in enumerate(rec.statics):
                parts.append(self._static_tip(robot, dyn, i, sp) - sp.tip)
        if use_dynamic:
            for seg in rec.segments:
                parts.append((self._replay(dyn, seg) - seg.tip).ravel())
        return np.concatenate(parts) if parts else np.zeros(0)

    def _static_tip(self, robot: Any, dyn: Any, i: int, sp: StaticPoint) -> Array:
        if self.static_solver == 'dynamics':
            eq = dyn.equilibrium(sp.pressures, sp.force, sp.torque, q0=self.warm.get(i))
            if not eq.converged and i in self.warm:
                eq = dyn.equilibrium(sp.pressures, sp.force, sp.torque)
            if eq.converged:
                self.warm[i] = eq.q
                out: Array = eq.tip_position
                return out
            return np.full(3, np.nan)
        st = robot.solve_static(sp.pressures, sp.force, sp.torque, method=self.static_solver,
                                points_per_module=self.form.points_per_module)
        return np.asarray(st.tip_position) if st.converged else np.full(3, np.nan)

    def _replay(self, dyn: Any, seg: Segment) -> Array:
        dt = self.form.dt
        t_end = float(seg.t_tip[-1]) if len(seg.t_tip) else seg.t_start
        n_steps = math.ceil((t_end - seg.t_start) / dt - 1e-9)
        grid: Array = seg.t_start + dt * np.arange(n_steps + 1, dtype=np.float64)
        # step k uses the pressure at its end, as the driver does (actuator lag, then the dynamics)
        p_held = np.column_stack([np.interp(grid + dt, seg.t_input, seg.pressures[:, j])
                                  for j in range(seg.pressures.shape[1])])
        w_held = held(seg.t_input, seg.wrench, grid)[0]
        if seg.q0 is not None and seg.q0.shape == (dyn.system.n_q,):
            dyn.reset(seg.q0, seg.v0, t=seg.t_start)
        else:
            eq = dyn.equilibrium(p_held[0], w_held[0, :3], w_held[0, 3:])
            if not eq.converged:
                return np.full(seg.tip.shape, np.nan)
            dyn.reset(eq.q, t=seg.t_start)
        tips = np.empty((n_steps + 1, 3))
        tips[0] = dyn.tip_position
        for k in range(n_steps):
            dyn.step(dt, np.ascontiguousarray(p_held[k]), w_held[k, :3], w_held[k, 3:])
            if dyn.status == 'failed':
                return np.full(seg.tip.shape, np.nan)
            tips[k + 1] = dyn.tip_position
        out: Array = np.column_stack([np.interp(seg.t_tip, grid, tips[:, j]) for j in range(3)])
        return out


@dataclass
class Fit:
    """The result of `identify`.

    Attributes:
        names: fitted parameter names.
        nominal, value, ci95: per name, the start, the fit and the 95 % half-width (same unit as the value;
            'damping' as the factor on both dampings).
        correlation: correlation matrix of the fitted parameters.
        residual_rms, residual_max: tip residual [m] at the fit (static and dynamic together).
        static_rms, dynamic_rms: per kind [m] (None when unused).
        mean_error_pct_length: mean static tip distance / arm length [%] (the paper's error measure).
        n_static, n_segments, n_residuals: data used; success, message: the optimiser's verdict.
    """

    names: list[str]
    nominal: dict[str, float]
    value: dict[str, float]
    ci95: dict[str, float]
    correlation: list[list[float]]
    residual_rms: float
    residual_max: float
    static_rms: float | None
    dynamic_rms: float | None
    mean_error_pct_length: float | None
    n_static: int
    n_segments: int
    n_residuals: int
    success: bool
    message: str
    evaluations: int
    notes: list[str]
    form: dict[str, Any]
    time_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """JSON-able."""
        return dict(self.__dict__)


def nominal_value(module: Any, name: str) -> float:
    """The nominal value of a parameter (a factor 1 for 'damping')."""
    return 1.0 if name == 'damping' else float(getattr(module, PARAMETERS[name][0][0]))


def identify(rec: Recording, names: Sequence[str], nominal: Any, form: Form, *, static_solver: str = 'dynamics',
             segments: str = 'auto', gravity: Sequence[float] = (0.0, 0.0, 9.81), softening: bool = True,
             max_evaluations: int = 60) -> Fit:
    """Fit `names` (keys of PARAMETERS) to a recording; see the module docstring.

    Raises:
        IdentificationError: the data cannot support the fit (no static point, damping without segments).
    """
    from scipy.optimize import least_squares
    from scipy.stats import t as student_t

    start = time.perf_counter()
    use_dynamic = segments in ('dynamic', 'both') or (segments == 'auto' and bool(DAMPING & set(names)))
    use_static = segments in ('static', 'both', 'auto')
    if use_static and not rec.statics:
        msg = 'no static point found (inputs never held constant with the tip at rest): see --min-rest, --rest-speed'
        raise IdentificationError(msg)
    law_of = {name: 'kelvin_voigt' if name == 'retardation_time' else 'lumped or distributed'
              for name in DAMPING & set(names)}
    idle = [name for name, law in law_of.items() if (form.damping == 'kelvin_voigt') != (law == 'kelvin_voigt')]
    if idle:
        msg = (f'{", ".join(sorted(idle))} has no effect under the damping law {form.damping!r}: fit it with '
               f'--damping {law_of[idle[0]].split()[0]} (or the matching damping in --config)')
        raise IdentificationError(msg)
    if use_dynamic and not rec.segments:
        msg = 'no dynamic segment (no input change after a rest state): damping cannot be fitted'
        raise IdentificationError(msg)
    model = Model(nominal, names, form, static_solver, np.asarray(gravity, dtype=float), softening)
    evaluations = 0

    def fun(x: Array) -> Array:
        nonlocal evaluations
        evaluations += 1
        r = model.residual(x, rec, use_static, use_dynamic)
        return np.where(np.isfinite(r), r, 0.1)  # a failed solve: a large, finite residual (0.1 m)

    x0 = np.ones(len(names))
    res = least_squares(fun, x0, bounds=(0.05, 20.0), diff_step=1e-3, x_scale=1.0, max_nfev=max_evaluations,
                        xtol=1e-6, ftol=1e-9)
    r, jac = res.fun, res.jac
    m, n = len(r), len(names)
    dof = max(1, m - n)
    s2 = float(r @ r) / dof
    try:
        cov = s2 * np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        cov = np.full((n, n), np.inf)
    sd = np.sqrt(np.abs(np.diag(cov)))
    with np.errstate(invalid='ignore', divide='ignore'):
        corr = cov / np.outer(sd, sd)
    half = float(student_t.ppf(0.975, dof))
    nominal_vals = {k: nominal_value(nominal, k) for k in names}
    n_static = 3 * len(rec.statics) if use_static else 0
    static_r, dynamic_r = r[:n_static], r[n_static:]
    length = form.n_modules * float(nominal.length)
    static_err = np.linalg.norm(static_r.reshape(-1, 3), axis=1) if n_static else None
    return Fit(names=list(names), nominal=nominal_vals,
               value={k: nominal_vals[k] * float(res.x[i]) for i, k in enumerate(names)},
               ci95={k: nominal_vals[k] * half * float(sd[i]) for i, k in enumerate(names)},
               correlation=np.nan_to_num(corr, nan=0.0).tolist(),
               residual_rms=float(np.sqrt(np.mean(r**2))) if m else 0.0,
               residual_max=float(np.max(np.abs(r))) if m else 0.0,
               static_rms=float(np.sqrt(np.mean(static_r**2))) if n_static else None,
               dynamic_rms=float(np.sqrt(np.mean(dynamic_r**2))) if len(dynamic_r) else None,
               mean_error_pct_length=float(100 * static_err.mean() / length) if static_err is not None else None,
               n_static=len(rec.statics) if use_static else 0, n_segments=len(rec.segments) if use_dynamic else 0,
               n_residuals=m, success=bool(res.success), message=str(res.message), evaluations=evaluations,
               notes=list(rec.notes), form=dict(form.__dict__), time_s=time.perf_counter() - start)


def load_nominal(config: Path | None) -> tuple[Any, dict[str, Any]]:
    """ModuleParams and the raw ros__parameters of a params file (`/**:` section), Table I without one.

    A `pressure_area` of 0 means the chamber area (as in config/stiff_flop.yaml).
    """
    from flop_ros.model import ModuleParams
    if config is None:
        return ModuleParams.stiff_flop(), {}
    import yaml
    data = yaml.safe_load(config.read_text())
    section = next((v['ros__parameters'] for v in data.values() if isinstance(v, dict) and 'ros__parameters' in v),
                   None)
    if section is None:
        msg = f'{config}: no ros__parameters section'
        raise IdentificationError(msg)
    values = {k: v for k, v in section.items() if not (k == 'pressure_area' and not v)}
    return ModuleParams.from_mapping(values), section


def fit_table(fit: Fit) -> str:
    """The fit as text: one line per parameter (value +- 95 % interval, change from nominal), then residuals."""
    lines = [f'{"parameter":<16} {"nominal":>12} {"fitted":>12} {"+-95%":>11} {"change":>8}']
    for k in fit.names:
        nom, val, ci = fit.nominal[k], fit.value[k], fit.ci95[k]
        lines.append(f'{k:<16} {nom:12.5g} {val:12.5g} {ci:11.3g} {100 * (val / nom - 1):+7.2f}%')
    if len(fit.names) > 1:
        pairs = [(fit.names[i], fit.names[j], fit.correlation[i][j]) for i in range(len(fit.names))
                 for j in range(i + 1, len(fit.names))]
        lines.append('correlation: ' + ', '.join(f'{a}/{b} {c:+.3f}' for a, b, c in pairs))

    def mm(v: float | None) -> str:
        return 'n/a' if v is None else f'{v * 1e3:.4g} mm'
    lines += [f'residual rms {mm(fit.residual_rms)}, max {mm(fit.residual_max)} '
              f'(static {mm(fit.static_rms)}, dynamic {mm(fit.dynamic_rms)}) over {fit.n_residuals} values',
              f'data: {fit.n_static} static points, {fit.n_segments} dynamic segments; '
              + ('' if fit.mean_error_pct_length is None else
                 f'mean static error {fit.mean_error_pct_length:.3g} % of the length; ')
              + f'{fit.evaluations} model evaluations in {fit.time_s:.1f} s; {fit.message}']
    return '\n'.join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The flop_identify command line."""
    p = argparse.ArgumentParser(prog='flop_identify', description='Fit model parameters to a recorded flop_ros '
                                'run by replaying its inputs through the model (no ROS needed).')
    p.add_argument('bag', type=Path, help='rosbag2 directory or .mcap file')
    p.add_argument('--params', default='E', help=f'comma-separated, from {", ".join(PARAMETERS)} (aliases '
                   f'{", ".join(f"{a}={n}" for a, n in ALIASES.items())}; default E)')
    p.add_argument('--config', type=Path, default=None,
                   help='params file with the nominal model (e.g. config/stiff_flop.yaml; default Table I)')
    p.add_argument('--namespace', default=None, help='suite namespace when the bag holds several')
    p.add_argument('--segments', choices=('auto', 'static', 'dynamic', 'both'), default='auto',
                   help='data to fit: auto = static points, plus dynamic segments when a damping is fitted')
    p.add_argument('--static-solver', default='dynamics', choices=STATIC_SOLVERS,
                   help="'dynamics': the rest state of the replayed form (default, what the driver settles to); "
                   'else a Manipulator.solve_static method')
    p.add_argument('--points', type=int, default=None, help='series points per module (default: from the bag)')
    shear = p.add_mutually_exclusive_group()
    shear.add_argument('--shear', dest='shear', action='store_true', default=None, help='the sheared form')
    shear.add_argument('--no-shear', dest='shear', action='store_false', help='the positions-only form')
    p.add_argument('--stepper', default=None, help='RitzDynamics method of the dynamic replay (default: --config, '
                   'else rosenbrock2)')
    p.add_argument('--dt', type=float, default=1e-3, help='replay step [s] (the driver dt)')
    p.add_argument('--damping', default=None, choices=('kelvin_voigt', 'lumped', 'distributed'),
                   help='damping law of the replay (default: --config, else kelvin_voigt, the suite\'s)')
    p.add_argument('--min-rest', type=float, default=0.5, help='shortest constant-input interval [s]')
    p.add_argument('--rest-window', type=float, default=0.3, help='averaged end of each rest interval [s]')
    p.add_argument('--rest-speed', type=float, default=2e-3, help='largest tip drift of a static point [m/s]')
    p.add_argument('--dynamic-window', type=float, default=0.5, help='length of a dynamic segment [s]')
    p.add_argument('--max-evaluations', type=int, default=60, help='model evaluations of the optimiser')
    p.add_argument('--json', type=Path, default=None, help='also write the fit as JSON here')
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `flop_identify`; returns 0 on a fit, 1 when the bag or the fit fails, 2 on bad usage."""
    parser = build_parser()
    args = parser.parse_args(argv)
    names = [ALIASES.get(n.strip(), n.strip()) for n in args.params.split(',') if n.strip()]
    unknown = [n for n in names if n not in PARAMETERS]
    if unknown or not names or len(set(names)) != len(names):
        parser.error(f'--params: choose distinct names from {", ".join(PARAMETERS)}, got {args.params!r}')
    try:
        nominal, section = load_nominal(args.config)
        run = load_run(args.bag, args.namespace)
        n_in = run.numeric['applied_pressure'].values.shape[1] if 'applied_pressure' in run.numeric else None
        configured = Form(points_per_module=int(section.get('points_per_module', 3)),
                          shear=bool(section.get('shear', True)), method=str(section.get('stepper', 'rosenbrock2')),
                          damping=str(section.get('damping', 'kelvin_voigt')))
        form = infer_form(run, n_in, configured)
        form = replace(form, points_per_module=args.points or form.points_per_module,
                       shear=form.shear if args.shear is None else args.shear, method=args.stepper or form.method,
                       dt=args.dt, damping=args.damping or form.damping)
        rec = extract(run, min_rest=args.min_rest, rest_window=args.rest_window, rest_speed=args.rest_speed,
                      dynamic_window=args.dynamic_window)
        for warning in run.scan.warnings:
            print(f'flop_identify: warning: {warning}', file=sys.stderr)
        fit = identify(rec, names, nominal, form, static_solver=args.static_solver, segments=args.segments,
                       gravity=section.get('gravity', (0.0, 0.0, 9.81)),
                       softening=bool(section.get('stretch_softening', True)), max_evaluations=args.max_evaluations)
    except (BagError, AnalysisError, IdentificationError, OSError) as err:
        print(f'flop_identify: error: {err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except Exception as err:  # never a traceback for a bad bag or option: one line naming the failure
        print(f'flop_identify: error: {type(err).__name__}: {err}', file=sys.stderr)
        return 1
    for note in fit.notes:
        print(f'flop_identify: note: {note}', file=sys.stderr)
    print(f'model form: {form.n_modules} module(s), {form.points_per_module} points, '
          f'{"sheared" if form.shear else "positions-only"}, static solver {args.static_solver}')
    print(fit_table(fit))
    if args.json is not None:
        args.json.write_text(json.dumps(fit.as_dict(), indent=2) + '\n')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
