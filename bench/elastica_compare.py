"""Side-by-side benchmark against PyElastica 1.0 (a reference Cosserat-rod dynamics code).

PyElastica is an optional benchmark extra (requirements-bench.txt), never a runtime dependency:
this module imports it lazily and `run()` says so and returns if it is missing.

One STIFF-FLOP module (Table I) becomes a PyElastica `CosseratRod` clamped at the base (node 0 at the
origin, tangent d3 = +z, normal d1 = +x, so the directors of the straight rod are Q = I), with our
section (DESIGN.md section 2): shear_matrix = diag(G a_c, G a_c, E a_c), bend_matrix = diag(E J_bend,
E J_bend, G J_polar), no shear correction factor, mass density a_c dl per element (lumped half/half
on the nodes) plus the end cap `tip_mass` on the tip node, mass second moment density dl diag(J_bend,
J_bend, J_polar), gravity on the nodes.

Conventions mapped (checked against elastica/rod/cosserat_rod.py and factory_function.py, 1.0.0):

- Directors are rows: director_collection[:, :, k] = Q_k = [d1; d2; d3] = R_k^T, where R (ours) has
  the local axes as columns. Q maps flop_base vectors to local ones.
- sigma = e Q t - e_z = Q r_s - e_z = v - e_z (per reference length, as our v); the internal force
  is n = Q^T S (sigma - rest_sigma) / e. kappa = inv_rotate(Q_{k+1} Q_k^T) / rest_voronoi_length = u
  (same sign as ours, verified numerically: Q_k = R_y(-k c)^T gives kappa_y = -c/dl); the couple is
  B (kappa - rest_kappa) / eps^3. So our law K_v (v - e_z) = R^T n + f_p, K_u u = R^T m + tau_p is a
  rest-strain change: rest_sigma = K_v^-1 f_p, rest_kappa = K_u^-1 tau_p. Input 1 gives tau_p,y < 0,
  kappa_y < 0: the tip bends toward -x.
- PyElastica divides the stress by the dilatation e and the couple by eps^3 (volume-conserving
  thinning, a built-in stretch softening: K_v/e and K_u/eps^3). Our model with stretch_softening=False
  has neither, and 150 kPa on inputs 1+2 stretches the rest state by e0 = 1.093 (eps0^3 = 1.31), so we
  scale S by e and B by eps^3: law='exact' (default) rescales them from the current node positions
  at every stage, before the internal forces (in a constraint's constrain_values; a Forcing runs after
  the internal forces, and that one-step lag made undamped runs blow up); law='frozen' uses the
  pressurised rest values e0 once (plain PyElastica cost, a second-order law error: 2.4 um at the tip
  under gravity); law='native' leaves PyElastica's own softening (20-100 um off our law).
- The clamp: PyElastica's OneEndFixedBC fixes node 0 and the director of element 0, which lives at
  the element midpoint s = dl/2, so it clamps R(dl/2) = I instead of R(0) = I and turns the whole
  module by u dl/2 (0.11 mm at the tip for 50 elements and 100 kPa: a first-order error).
  clamp='midpoint' (default) fixes element 0 at R(dl/2) = exp(dl/2 [u_rest]x), the rest shape's
  rotation over half an element (exact for pressure alone; under gravity it misses the gravity part
  of the base curvature over dl/2, a few um). clamp='standard' is plain OneEndFixedBC.

Damping: AnalyticalLinearDamper with a uniform constant nu [1/s] on v and omega, i.e. every mode
decays as exp(-nu t/2) (damping ratio zeta = nu / (2 omega)). Our Ritz damping (Eq. 18, 'lumped')
is strain-rate damping; for the first bending mode it acts like stiffness-proportional damping with
c/k = mu_u l / (E J_bend), i.e. zeta_1 = omega_1 mu_u l / (2 E J). Matching the first bending mode
gives nu = omega_1^2 mu_u l / (E J_bend) (`matched_damping`, computed from PyElastica's own undamped
omega_1). Higher modes are damped differently (velocity versus strain-rate damping).

Time step and accuracy: PositionVerlet at 50 elements diverges at dt = 30 us and is run at 20 us;
undamped 1 s runs are stable there with law='exact' (with 'frozen'/'native' they blew up after
~0.8 s). Both the clamp and the frequency carry a first-order error in dl (the dynamic clamp sits at
s = dl/2: a module shorter by dl/2), so the static check and the frequency are also run with 2n
elements at dt/2 and extrapolated (Richardson, 2 f_2n - f_n). Frequencies are taken from the tip
displacement along the bending direction (x for input 1): the FFT peak (Hann window, parabolic
refinement) and the mean upward zero-crossing rate; the damping ratio from the half-cycle envelope.
The step is large (a 5 mm swing through the straight shape): its first-mode frequency is ~2 % below
the small-amplitude one (12.08 Hz for a 5 kPa step at 50 elements).

Timing: time.perf_counter around the stepping loop only, after one short warm-up run (numba compiles
PyElastica's kernels on first use; NUMBA_CACHE_DIR keeps them between runs).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from flop_ros.model import Manipulator, ModuleParams
from flop_ros.model.dynamics import RitzSystem, simulate

Array = NDArray[np.float64]
#: `ours(pressures, duration, dt) -> (t, tip_xyz)`, supplied from our Ritz dynamics
Ours = Callable[[Array, float, float], tuple[ArrayLike, ArrayLike]]

GRAVITY = (0.0, 0.0, 9.81)
KPA = 1e3
CASES = [('100 kPa on input 1', np.array([100.0, 0.0, 0.0]) * KPA),
         ('150 kPa on inputs 1+2', np.array([150.0, 150.0, 0.0]) * KPA)]
N_ELEMENTS = 50
DT = 2e-5              # PositionVerlet at 50 elements: 25 us ran, 30 us diverged (Table I)
SAMPLE_DT = 2.5e-4     # tip sampling period of the recorded trajectories [s]
DURATION_DAMPED = 3.0  # long enough for the matched damping (nu ~ 3.4 1/s) to settle to ~um
DURATION_FREE = 1.0    # undamped run for the frequency (~12 periods)
DURATION_STATIC = 0.3  # first mode critically damped: the static equilibrium to ~nm
DURATION_TIMING = 0.5  # plain PyElastica (law='frozen') timing run
OURS_DT = 1e-3


def _require_elastica() -> Any:
    try:
        import elastica
    except ImportError as exc:  # pragma: no cover - optional extra
        msg = 'PyElastica is an optional benchmark extra: pip install -r requirements-bench.txt'
        raise ImportError(msg) from exc
    return elastica


def _rotation(axis_angle: Array) -> Array:
    """exp([w]x) (Rodrigues)."""
    angle = float(np.linalg.norm(axis_angle))
    if angle < 1e-300:
        return np.eye(3)
    k = axis_angle / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * kx @ kx


def rest_strains(module: ModuleParams, pressures: Array) -> tuple[Array, Array]:
    """Rest sigma = K_v^-1 f_p and rest kappa = K_u^-1 tau_p (local frame) for the pressures."""
    f_p, tau_p = module.pressure_loads(np.asarray(pressures, dtype=float))
    return f_p / module.linear_stiffness, tau_p / module.angular_stiffness


@numba.njit(cache=True)
def _linear_law(pos: Array, rest_l: Array, rest_vl: Array, k_v: Array, k_u: Array, shear: Array,
                bend: Array) -> None:  # pragma: no cover - compiled
    """S = K_v e and B = K_u eps^3 from the node positions (e, eps as PyElastica computes them)."""
    n = rest_l.shape[0]
    lengths = np.empty(n)
    for k in range(n):
        dx = pos[0, k + 1] - pos[0, k]
        dy = pos[1, k + 1] - pos[1, k]
        dz = pos[2, k + 1] - pos[2, k]
        lengths[k] = math.sqrt(dx * dx + dy * dy + dz * dz) + 1e-14  # as PyElastica
        e = lengths[k] / rest_l[k]
        for i in range(3):
            shear[i, i, k] = k_v[i] * e
    for k in range(n - 1):
        eps = 0.5 * (lengths[k] + lengths[k + 1]) / rest_vl[k]
        eps3 = eps * eps * eps
        for i in range(3):
            bend[i, i, k] = k_u[i] * eps3


def matched_damping(module: ModuleParams, omega1: float) -> float:
    """Uniform velocity-damping constant nu [1/s] with the Ritz model's first-mode damping ratio."""
    c_u = module.damping_angular * module.length  # 'lumped' reading of Table I (dynamics.py)
    return omega1**2 * c_u / (module.youngs_modulus * module.bending_inertia)


@dataclass(frozen=True)
class ElasticaResult:
    """One PyElastica run: sampled tip trajectory and cost."""

    t: Array             # (T,) [s]
    tip: Array           # (T, 3) [m]
    wall_time: float     # stepping loop only [s]
    duration: float      # simulated [s]
    dt: float
    n_elements: int
    damping: float       # uniform damping constant nu [1/s] (0: undamped)
    final_position: Array  # (3, n_nodes) backbone at the end [m]

    @property
    def wall_per_sim_second(self) -> float:
        return self.wall_time / self.duration


def elastica_pressure_step(module: ModuleParams, pressures: ArrayLike, n_elements: int = N_ELEMENTS,
                           dt: float = DT, duration: float = DURATION_DAMPED,
                           gravity: ArrayLike = GRAVITY, damping: float = 0.0, clamp: str = 'midpoint',
                           law: str = 'exact', sample_dt: float = SAMPLE_DT) -> ElasticaResult:
    """A pressure step at t = 0 from straight rest, simulated by PyElastica.

    Args:
        module: one module's parameters (ModuleParams.stiff_flop() for Table I).
        pressures: gauge pressures of inputs 1-3 applied from t = 0 [Pa], shape (3,).
        n_elements: rod elements.
        dt: PositionVerlet time step [s].
        duration: simulated time [s].
        gravity: acceleration in flop_base [m/s^2].
        damping: AnalyticalLinearDamper uniform_damping_constant nu [1/s]; 0 = undamped.
        clamp: 'midpoint' (element 0 fixed at R(dl/2) of the rest shape) or 'standard' (OneEndFixedBC).
        law: 'exact', 'frozen' or 'native' stiffness scaling (see the module docstring).
        sample_dt: tip sampling period [s] (rounded to whole steps).
    """
    ea = _require_elastica()
    p = np.asarray(pressures, dtype=float)
    g = np.asarray(gravity, dtype=float)
    if clamp not in ('midpoint', 'standard') or law not in ('exact', 'frozen', 'native'):
        raise ValueError(f'unknown clamp {clamp!r} or law {law!r}')

    class Sim(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
        pass

    sim = Sim()
    length, area = module.length, module.area
    dl = length / n_elements
    # base_radius only seeds the radius-based defaults; every section property is overwritten below
    rod = ea.CosseratRod.straight_rod(
        n_elements, np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), length,
        math.sqrt(area / math.pi), module.density, youngs_modulus=module.youngs_modulus,
        shear_modulus=module.shear_modulus)
    k_v, k_u = module.linear_stiffness, module.angular_stiffness
    sigma0, kappa0 = rest_strains(module, p)
    e0 = float(np.linalg.norm(sigma0 + np.array([0.0, 0.0, 1.0])))
    scale_v, scale_u = (1.0, 1.0) if law == 'native' else (e0, e0**3)
    rod.shear_matrix[:] = 0.0
    rod.bend_matrix[:] = 0.0
    for i in range(3):
        rod.shear_matrix[i, i, :] = k_v[i] * scale_v
        rod.bend_matrix[i, i, :] = k_u[i] * scale_u
    inertia = module.density * dl * np.array([module.bending_inertia, module.bending_inertia,
                                              module.polar_inertia])
    rod.mass_second_moment_of_inertia[:] = 0.0
    rod.inv_mass_second_moment_of_inertia[:] = 0.0
    for i in range(3):
        rod.mass_second_moment_of_inertia[i, i, :] = inertia[i]
        rod.inv_mass_second_moment_of_inertia[i, i, :] = 1.0 / inertia[i]
    element_mass = module.density * area * rod.rest_lengths
    rod.mass[:] = 0.0
    rod.mass[:-1] += 0.5 * element_mass
    rod.mass[1:] += 0.5 * element_mass
    rod.mass[-1] += module.tip_mass
    rod.volume[:] = area * rod.rest_lengths  # radius = sqrt(volume / length / pi): geometry only
    rod.rest_sigma[:] = sigma0[:, None]
    rod.rest_kappa[:] = kappa0[:, None]
    sim.append(rod)

    if clamp == 'standard':
        sim.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,))
    else:
        # R(dl/2) of the rest shape (R' = R [u]x), as directors: Q0 = R^T
        q0 = _rotation(kappa0 * 0.5 * dl).T.copy()

        class MidpointClamp(ea.ConstraintBase):
            def constrain_values(self, system: Any, time: float) -> None:
                system.position_collection[:, 0] = 0.0
                system.director_collection[:, :, 0] = q0

            def constrain_rates(self, system: Any, time: float) -> None:
                system.velocity_collection[:, 0] = 0.0
                system.omega_collection[:, 0] = 0.0

        sim.constrain(rod).using(MidpointClamp)
    if np.any(g):
        sim.add_forcing_to(rod).using(ea.GravityForces, acc_gravity=g)
    if law == 'exact':
        rest_l, rest_vl = rod.rest_lengths.copy(), rod.rest_voronoi_lengths.copy()

        class LinearLaw(ea.ConstraintBase):
            """Undo PyElastica's 1/e, 1/eps^3 thinning: S = K_v e, B = K_u eps^3 from the current nodes.

            A constraint so that it runs after each kinematic update and before the internal forces
            of the same stage (a Forcing would run after them and lag one step, which destabilises).
            """

            def constrain_values(self, system: Any, time: float) -> None:
                _linear_law(system.position_collection, rest_l, rest_vl, k_v, k_u, system.shear_matrix,
                            system.bend_matrix)

            def constrain_rates(self, system: Any, time: float) -> None:
                pass

        sim.constrain(rod).using(LinearLaw)
    if damping > 0.0:
        sim.dampen(rod).using(ea.AnalyticalLinearDamper, uniform_damping_constant=damping, time_step=dt)
    sim.finalize()

    stepper = ea.PositionVerlet()
    n_steps = int(round(duration / dt))
    every = max(1, int(round(sample_dt / dt)))
    n_samples = n_steps // every + 1
    t_out = np.empty(n_samples)
    tip = np.empty((n_samples, 3))
    pos = rod.position_collection
    t_out[0], tip[0] = 0.0, pos[:, -1]
    sim_t = 0.0
    j = 1
    step = stepper.step
    t0 = time.perf_counter()
    for i in range(1, n_steps + 1):
        sim_t = step(sim, sim_t, dt)
        if i % every == 0:
            t_out[j] = sim_t
            tip[j] = pos[:, -1]
            j += 1
    wall = time.perf_counter() - t0
    if not np.all(np.isfinite(tip[:j])):
        raise RuntimeError(f'PyElastica run went non-finite (dt={dt:g} s too large for {n_elements} elements?)')
    return ElasticaResult(t_out[:j], tip[:j].copy(), wall, n_steps * dt, dt, n_elements, damping,
                          np.array(pos, copy=True))


# --- measurements ------------------------------------------------------------------------------
def settled(tip: Array) -> Array:
    """Mean over the last 10 % of the samples, per component trimmed to whole periods of its own
    oscillation there (between the first and last upward crossings of its mean), if it has two."""
    tail = np.asarray(tip, dtype=float)
    tail = tail[len(tail) - max(1, len(tail) // 10):]
    out = tail.mean(axis=0)
    for c in range(tail.shape[1]):
        d = tail[:, c] - out[c]
        up = np.nonzero((d[:-1] < 0.0) & (d[1:] >= 0.0))[0]
        if len(up) >= 2:
            out[c] = tail[up[0] + 1:up[-1] + 1, c].mean()
    return out


def lateral(tip: Array, direction: Array) -> Array:
    """Tip displacement along the unit xy direction of `direction` (x when it has no xy part)."""
    d = np.array([direction[0], direction[1], 0.0])
    norm = float(np.linalg.norm(d))
    d = np.array([1.0, 0.0, 0.0]) if norm < 1e-12 else d / norm
    return np.asarray(tip, dtype=float) @ d


def first_frequency(t: Array, x: Array) -> tuple[float, float]:
    """(FFT-peak frequency, mean zero-crossing frequency) [Hz] of x(t) about its mean."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    # uniform resample (ours may be non-uniform)
    tu = np.linspace(t[0], t[-1], len(t))
    xu = np.interp(tu, t, x)
    xu = xu - xu.mean()
    dt = tu[1] - tu[0]
    n_fft = 16 * len(xu)
    spec = np.abs(np.fft.rfft(xu * np.hanning(len(xu)), n_fft))
    freqs = np.fft.rfftfreq(n_fft, dt)
    spec[freqs < 1.0] = 0.0
    k = int(np.argmax(spec))
    if 0 < k < len(spec) - 1:  # parabolic refinement of the peak
        a, b, c = np.log(spec[k - 1:k + 2] + 1e-300)
        k_ref = k + 0.5 * (a - c) / (a - 2.0 * b + c)
    else:
        k_ref = k
    f_fft = float(k_ref * (freqs[1] - freqs[0]))
    # zero crossings of x about the mean of the last half (the equilibrium for a decaying response)
    xc = x - x[len(x) // 2:].mean()
    up = np.nonzero((xc[:-1] < 0.0) & (xc[1:] >= 0.0))[0]
    if len(up) >= 2:
        tc = t[up] - xc[up] * (t[up + 1] - t[up]) / (xc[up + 1] - xc[up])
        f_zc = float((len(tc) - 1) / (tc[-1] - tc[0]))
    else:
        f_zc = float('nan')
    return f_fft, f_zc


def damping_ratio(t: Array, x: Array, x_eq: float) -> float:
    """First-mode damping ratio from the envelope of x - x_eq: the largest |x - x_eq| in each half
    cycle (between sign changes), a log-linear fit over the first two decades, and the mean
    half-period for omega_d; zeta = rate / sqrt(omega_d^2 + rate^2)."""
    d = np.asarray(x, dtype=float) - x_eq
    t = np.asarray(t, dtype=float)
    cross = np.nonzero(np.signbit(d[:-1]) != np.signbit(d[1:]))[0]
    if len(cross) < 6:
        return float('nan')
    tp, ap = [], []
    for a, b in zip(cross[:-1], cross[1:], strict=True):
        i = a + 1 + int(np.argmax(np.abs(d[a + 1:b + 1])))
        tp.append(t[i])
        ap.append(abs(d[i]))
    tp_arr, ap_arr = np.array(tp), np.array(ap)
    keep = ap_arr > 1e-2 * ap_arr.max()
    if np.count_nonzero(keep) < 4:
        return float('nan')
    rate = -np.polyfit(tp_arr[keep], np.log(ap_arr[keep]), 1)[0]  # envelope decay rate [1/s]
    half_period = (t[cross[-1]] - t[cross[0]]) / (len(cross) - 1)
    omega = math.pi / half_period
    return float(rate / math.hypot(omega, rate))


# --- the table ---------------------------------------------------------------------------------
def _mm(v: Array) -> str:
    return '(' + ', '.join(f'{1e3 * c:8.3f}' for c in v) + ')'


def _um(a: Array, b: Array) -> str:
    return f'{1e6 * float(np.linalg.norm(np.asarray(a) - np.asarray(b))):8.1f}'


def _static(module: ModuleParams, p: Array, n_elements: int, dt: float, omega1: float,
            gravity: ArrayLike = GRAVITY, clamp: str = 'midpoint') -> Array:
    """PyElastica's static tip: a run whose first mode is critically damped (nu = 2 omega_1)."""
    res = elastica_pressure_step(module, p, n_elements, dt, DURATION_STATIC, gravity=gravity,
                                 damping=2.0 * omega1, clamp=clamp)
    return settled(res.tip)


def ritz_step_response(pressures: Array, duration: float, dt: float, shear: bool = False) -> tuple[Array, Array]:
    """Our side of the comparison: the production Ritz dynamics (`Ours` contract, see `run`)."""
    robot = Manipulator([ModuleParams.stiff_flop()], gravity=GRAVITY, stretch_softening=False)
    traj = simulate(robot, duration, pressures, dt=dt, q0=RitzSystem(robot, 3, shear=shear).straight_q(),
                    shear=shear)
    return traj.t, traj.tip_position


def run_side_by_side() -> None:
    """The benchmark section: PyElastica beside our Ritz dynamics, positions-only and sheared."""
    run(ours={'ours': ritz_step_response,
              'ours, sheared': lambda p, duration, dt: ritz_step_response(p, duration, dt, shear=True)})


def run(ours: dict[str, Ours] | None = None, n_elements: int = N_ELEMENTS, dt: float = DT) -> None:
    """Print the PyElastica pressure-step table and, if `ours` is given, ours beside it.

    Args:
        ours: name -> `ours(pressures, duration, dt) -> (t, tip_xyz)`: our Ritz dynamics for one Table I
            module, gravity (0, 0, 9.81), stretch_softening=False, started at t = 0 from the straight
            undeformed rest state (q = straight, v = 0) with the pressures (shape (3,) [Pa]) applied
            from t = 0; t shape (T,) [s], tip_xyz shape (T, 3) [m] in flop_base. It is called once
            with a short duration as a warm-up (numba compilation) before being timed.
            Without it our static solutions are printed as the correctness check.
        n_elements: PyElastica elements (the static check also runs 2 n_elements at dt/2).
        dt: PyElastica time step [s].
    """
    try:
        _require_elastica()
    except ImportError as exc:
        print(f'skipped: {exc}')
        return
    t_start = time.perf_counter()
    module = ModuleParams.stiff_flop()
    print('PyElastica 1.0.0 vs flop_ros: one STIFF-FLOP module (Table I), gravity (0, 0, 9.81), '
          'stretch_softening=False;')
    print(f'PyElastica: {n_elements} elements, PositionVerlet dt = {dt * 1e6:g} us, clamp=midpoint, '
          'law=exact (see module docstring); step at t = 0 from straight rest')
    # warm-up: numba compilation of PyElastica's kernels (cached in NUMBA_CACHE_DIR), both laws
    for law in ('exact', 'frozen'):
        elastica_pressure_step(module, CASES[0][1], n_elements, dt, 100 * dt, damping=1.0, law=law)
    for variant in (ours or {}).values():
        variant(CASES[0][1], 0.01, OURS_DT)

    robot = Manipulator([module], gravity=GRAVITY, stretch_softening=False)
    robot_g0 = Manipulator([module], gravity=(0.0, 0.0, 0.0), stretch_softening=False)
    for name, p in CASES:
        print(f'\n--- {name} ---')
        free = elastica_pressure_step(module, p, n_elements, dt, DURATION_FREE, damping=0.0)
        _, kappa0 = rest_strains(module, p)
        # the tangent turns toward u x e_z = (u_y, -u_x, 0): -x for input 1 (u_y < 0)
        bend_dir = np.array([kappa0[1], -kappa0[0], 0.0])
        f_free, f_free_zc = first_frequency(free.t, lateral(free.tip, bend_dir))
        free_2n = elastica_pressure_step(module, p, 2 * n_elements, 0.5 * dt, DURATION_FREE, damping=0.0)
        f_free_2n, _ = first_frequency(free_2n.t, lateral(free_2n.tip, bend_dir))
        omega1 = 2.0 * math.pi * f_free
        nu = matched_damping(module, omega1)
        damped = elastica_pressure_step(module, p, n_elements, dt, DURATION_DAMPED, damping=nu)
        plain = elastica_pressure_step(module, p, n_elements, dt, DURATION_TIMING, damping=nu, law='frozen')
        f_d, f_d_zc = first_frequency(damped.t, lateral(damped.tip, bend_dir))
        tip_settled = settled(damped.tip)
        zeta = damping_ratio(damped.t, lateral(damped.tip, bend_dir), float(lateral(tip_settled, bend_dir)))
        wall = (free.wall_time + damped.wall_time) / (free.duration + damped.duration)
        rows = [('settled tip, mean of last 10 % [mm]', _mm(tip_settled)),
                ('first bending frequency, undamped run [Hz]', f'{f_free:.3f} (zero-cross {f_free_zc:.3f})'),
                (f'  same, {2 * n_elements} el.; Richardson {n_elements}/{2 * n_elements}',
                 f'{f_free_2n:.3f}; {2.0 * f_free_2n - f_free:.3f}'),
                ('first bending frequency, damped run [Hz]', f'{f_d:.3f} (zero-cross {f_d_zc:.3f})'),
                ('first-mode damping ratio (log decrement)', f'{zeta:.4f}'),
                ('wall time per simulated second [s]', f'{wall:.3f} (plain, law=frozen: '
                                                        f'{plain.wall_per_sim_second:.3f})'),
                ('real-time factor (sim s / wall s)', f'{1.0 / wall:.3f}'),
                ('time step [s] / elements', f'{dt:g} / {n_elements}'),
                ('damping', f'nu = {nu:.3f} 1/s (0 in the undamped run)')]
        if ours is None:
            print(f'  {"":<44s} PyElastica ({DURATION_DAMPED:g} s damped, {DURATION_FREE:g} s undamped)')
            for label, value in rows:
                print(f'  {label:<44s} {value}')
        else:
            columns, walls = [], []
            for variant in ours.values():
                t_o0 = time.perf_counter()
                t_o, tip_o = variant(p, DURATION_DAMPED, OURS_DT)
                wall_o = (time.perf_counter() - t_o0) / DURATION_DAMPED
                t_o, tip_o = np.asarray(t_o, dtype=float), np.asarray(tip_o, dtype=float)
                fo, fo_zc = first_frequency(t_o, lateral(tip_o, bend_dir))
                so = settled(tip_o)
                zo = damping_ratio(t_o, lateral(tip_o, bend_dir), float(lateral(so, bend_dir)))
                columns.append([_mm(so), 'n/a (own damping)', '', f'{fo:.3f} (zero-cross {fo_zc:.3f})',
                                f'{zo:.4f}', f'{wall_o:.4f}', f'{1.0 / wall_o:.2f}', f'{OURS_DT:g} / Ritz',
                                'Eq. 18 (its own)'])
                walls.append((wall_o, so))
            print(f'  {"":<44s} {"PyElastica":<40s} ' + ''.join(f'{name:<36s}' for name in ours))
            for i, (label, value) in enumerate(rows):
                print(f'  {label:<44s} {value:<40s} ' + ''.join(f'{col[i]:<36s}' for col in columns))
            for name, (wall_o, so) in zip(ours, walls, strict=True):
                print(f'  {"wall-time ratio PyElastica / " + name:<44s} {wall / wall_o:.1f}')
                print(f'  {"|settled tip difference| [um], " + name:<44s} {_um(tip_settled, so)}')

        # correctness check: static equilibria (PyElastica: n and 2n elements, Richardson in 1/n)
        tip_n = _static(module, p, n_elements, dt, omega1)
        tip_2n = _static(module, p, 2 * n_elements, 0.5 * dt, omega1)
        tip_rich = 2.0 * tip_2n - tip_n
        tip_std = _static(module, p, n_elements, dt, omega1, clamp='standard')
        refs = {m: robot.solve_static(p, method=m) for m in ('cosserat', 'ritz_galerkin')}
        ref = refs['cosserat'].tip_position
        print('  static check, gravity on (tip [mm]; |difference to ours cosserat| [um]):')
        for m, eq in refs.items():
            print(f'    ours {m:<34s} {_mm(eq.tip_position)} {_um(eq.tip_position, ref)}'
                  f'  converged={eq.converged}')
        for label, tip in ((f'PyElastica {n_elements} el.', tip_n), (f'PyElastica {2 * n_elements} el.', tip_2n),
                           (f'PyElastica Richardson {n_elements}/{2 * n_elements}', tip_rich),
                           (f'PyElastica {n_elements} el., clamp=standard', tip_std),
                           (f'PyElastica {n_elements} el., damped run settled', tip_settled)):
            print(f'    {label:<39s} {_mm(tip)} {_um(tip, ref)}')
        if name == CASES[0][0]:
            tip_g0 = _static(module, p, n_elements, dt, omega1, gravity=(0.0, 0.0, 0.0))
            ref0 = robot_g0.solve_static(p, method='cosserat').tip_position
            print('  gravity off (DESIGN.md worked example: (-5.608, 0, 44.896) mm):')
            print(f'    ours cosserat                           {_mm(ref0)}')
            print(f'    PyElastica {n_elements} el.                      {_mm(tip_g0)} {_um(tip_g0, ref0)}')
    print(f'\nelastica_compare finished in {time.perf_counter() - t_start:.0f} s')


if __name__ == '__main__':
    run()
