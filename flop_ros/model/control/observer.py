"""Shape-based tip-force estimation: Eq. 23 with the tip force unknown (`ForceObserver`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flop_ros.model.control._validation import check_positive, vec3
from flop_ros.model.control.augmented import ModelTerms, augmented_solve
from flop_ros.model.control.filters import StateVariableFilter
from flop_ros.model.dynamics import RitzDynamics, RitzSystem
from flop_ros.model.errors import ConfigError
from flop_ros.model.manipulator import Manipulator

Array = NDArray[np.float64]
AxialMode = Literal['stiffness', 'internal', 'decoupled', 'coupled']
#: bounds of the identified Young's modulus scale E_plant / E_model (`ForceObserver`, 'stiffness' mode)
SCALE_RANGE = (0.5, 2.0)


@dataclass(frozen=True)
class ObserverParams:
    """Parameters of `ForceObserver` (SI units).

    Attributes:
        cutoff: cutoff of the 2nd-order Butterworth filter of the measured tip [Hz]; it sets the
            estimate's delay (about 1.41/(2 pi cutoff)) against its noise.
        acceleration_filter: extra first-order low-pass on the filtered tip acceleration [s].
        kp, kd: stabilisation of the constraint (the paper's "PID for numerical error compensation"):
            the model tip follows the filtered tip with these gains [1/s^2], [1/s] (default: a
            critically damped 200 rad/s; above ~1000 rad/s the explicit 1 ms model step is unstable).
        force_filter: first-order low-pass on the quasi-static part of the estimate [s].
        inertial_filter: first-order low-pass on the inertial part Lambda b_tip [s] (noisy, small at
            low frequency).
        axial: 'stiffness' (default: as 'internal', with the internal axial force read as the
            Young's modulus scale of the plant, the axial tip force being `axial_prior`), 'internal'
            (the lateral tip force and a uniform internal axial force are the unknowns of the three
            tip rows), 'decoupled' (lateral tip rows only, the model's tip runs free axially, the axial
            component estimated quasi-statically) or 'coupled' (the tip force alone, all three tip
            rows, as in the paper); see `ForceObserver`.
        axial_prior: known axial tip force [N] applied to the model in 'stiffness' and 'decoupled' mode
            and added to the axial estimate.
        axial_damping: damping [N s/m] of the model's free axial tip motion toward the filtered tip
            velocity ('decoupled' mode; the model's first axial mode is almost undamped).
        axial_filter: first-order low-pass on the reported axial component [s].
        axial_limit: clamp of the reported axial component [N].
        stiffness_every: ticks between refreshes of the model's axial tip stiffness ('decoupled').
        stiffness_uncertainty: relative stiffness error for `ObserverOutput.stiffness_sensitivity`.
        scale_filter: time constant of the identification of the Young's modulus scale ('stiffness' mode) [s].
        scale_prior_force: weight of the nominal scale s = 1 in that identification, as an axial
            force [N]: the model's axial elastic force at which the stretch reading and the nominal
            E count equally (the axial force uncertainty over the prior uncertainty of s, e.g.
            0.05 N / 0.1); see `ForceObserver`.
    """

    cutoff: float = 30.0
    acceleration_filter: float = 0.02
    kp: float = 4e4
    kd: float = 400.0
    force_filter: float = 0.002
    inertial_filter: float = 0.05
    axial: AxialMode = 'stiffness'
    axial_prior: float = 0.0
    axial_damping: float = 4.0
    axial_filter: float = 0.05
    axial_limit: float = 2.0
    stiffness_every: int = 200
    stiffness_uncertainty: float = 0.1
    scale_filter: float = 0.1
    scale_prior_force: float = 0.5

    def __post_init__(self) -> None:
        check_positive('cutoff', self.cutoff, allow_zero=False)
        for name in ('acceleration_filter', 'kp', 'kd', 'force_filter', 'inertial_filter', 'axial_damping',
                     'axial_filter', 'axial_limit', 'stiffness_uncertainty', 'scale_filter',
                     'scale_prior_force'):
            check_positive(name, getattr(self, name))
        if not (isinstance(self.axial_prior, (int, float)) and math.isfinite(self.axial_prior)):
            msg = f'`axial_prior` must be a finite force [N], got {self.axial_prior!r}'
            raise ConfigError(msg)
        if self.axial not in ('stiffness', 'internal', 'decoupled', 'coupled'):
            msg = f"`axial` must be 'stiffness', 'internal', 'decoupled' or 'coupled', got {self.axial!r}"
            raise ConfigError(msg)
        if not (isinstance(self.stiffness_every, int) and self.stiffness_every >= 1):
            msg = f'`stiffness_every` must be a positive integer, got {self.stiffness_every!r}'
            raise ConfigError(msg)


@dataclass(frozen=True)
class ObserverOutput:
    """One tick of `ForceObserver.update`.

    Attributes:
        force: filtered tip-force estimate in `flop_base` [N], shape (3,); the axial component is
            slow-filtered and clamped to +-axial_limit (see `ForceObserver`).
        raw_force: this tick's unfiltered estimate [N], shape (3,) (the Eq. 23 solution laterally).
        tip_filtered: filtered measured tip position [m], shape (3,).
        tip_model: the model's tip x_hat [m], shape (3,).
        stiffness_sensitivity: first-order change of the model's estimate for a relative stiffness
            error of `stiffness_uncertainty` at the current configuration [N], shape (3,): the
            conditioning per axis (before the 'stiffness' mode's correction).
        youngs_scale: identified E_plant / E_model ('stiffness' mode; 1 in the other modes).
    """

    force: Array
    raw_force: Array
    tip_filtered: Array
    tip_model: Array
    stiffness_sensitivity: Array
    youngs_scale: float = 1.0


class ForceObserver:
    """Shape-based tip-force estimation: Eq. 23 with the tip force unknown.

    The observer keeps its own model state (q_hat, v_hat). Each tick it filters the measured tip
    with a 2nd-order state-variable filter (x_f, v_f, a_f; Butterworth at `cutoff`), then solves

        [ M(q_hat)  -C_f ] [ q_ddot ]   [ h(q_hat, v_hat) + C_p p + C_tau tau             ]
        [ A1          0  ] [ f      ] = [ a_f + kd (v_f - A1 v_hat) + kp (x_f - A1 q_hat) ]

    (A1 selects the tip components, C_f the matching columns), integrates q_hat, v_hat with q_ddot
    (semi-implicit Euler, one step per tick) and reports f in `flop_base`. f is linear in the
    tip rows' right-hand side b: f = Lambda b + f_s with the effective tip mass
    Lambda = (A1 M^-1 C_f)^-1. The inertial part Lambda b carries the noise of the measurement's second
    derivative and is filtered with `inertial_filter`; the quasi-static part f_s (elastic, pressure,
    weight, damping, the mid point's inertia through the model) only with `force_filter`, so at low
    frequency the estimate is delayed by the tip filter alone.

    Axial conditioning (DESIGN.md model notes): the axial tip stiffness (~1440 N/m unpressurised)
    is ~14 times the lateral one, so the same relative stiffness error (or position noise) reads
    ~14 times larger axially: a 10 % error on the axial elastic force that balances 50 kPa of
    common-mode pressure (~3 N) reads as ~0.3 N. With all three tip rows and the tip force as the
    only unknown (axial 'coupled', the paper's form) that spurious axial force also leaks into the
    lateral estimate through the tilt of the tip tangent (a 0.2 N lateral force tilts the tip by
    ~0.1 rad): measured (bench/control.py), a 10 % softer plant gave 18-23 % lateral error coupled.
    Four modes:

    - 'internal': all three tip rows, and the unknowns are the lateral tip force and a uniform
      internal axial force N added to every module's axial pressure force (a common-mode pressure /
      axial stiffness correction). The model then takes the measured stretch, so stretch softening
      and the lever arms match the plant, and the axial mismatch is absorbed along the tangent
      instead of leaking laterally. What is left is the stiffness-based estimate's own error: the
      lateral force balances the elastic force (proportional to E, Eq. 11, 13) plus a small
      E-independent part (weight and the pressure forces on the bent backbone, ~5 % of the elastic
      one at 50 kPa), so a plant with E scaled by s reads f (1 + g)/(s + g), g ~ 0.05: +10.5 % at
      s = 0.9, -8.7 % at s = 1.1 (noise-free, straight arm). An external axial tip force and N cannot
      be told apart from the tip alone (one module, both stretch it), so the reported axial
      component is N read as the equivalent tip force: right for the matched model, off by ~eps
      times the axial elastic force under a stiffness error eps (0.35 N at 50 kPa, eps = -10 %).
    - 'stiffness' (default): as 'internal', but the axial channel identifies E instead of an axial
      force. The pressures are known, so the stretch they cause measures the axial stiffness E a:
      with the axial tip force known (`axial_prior`), the N that the model needs to take the
      measured stretch is the model's stiffness error, N = (1/s - 1) times the pressure force. The
      model's elastic forces are scaled by an identified s (Eq. 11, 13 with E -> s E: h gains
      (s - 1) (Q(q_hat, 0, 0) - gravity)), and s is driven to zero the quasi-static N (the estimate
      minus Lambda b; N is linear in s with slope d, the model's axial elastic force read at the tip)
      through a low-pass `scale_filter`, blended with the nominal s = 1 by d^2 / (d^2 + d0^2),
      d0 = `scale_prior_force`: at 50 kPa (d ~ 3.1 N) s moves 97.5 % of the way, at 0 kPa (the
      weight alone, d ~ 0.1 N) it stays near 1 and the estimate is the 'internal' one. As the scale
      is in the model (not a correction of the output), the interior nodes settle where the plant's
      are, which a pressure bending moment needs (80/20/50 kPa: an output-only correction read 25 %
      off). Measured against +-10 % E at 50 kPa: lateral error 0.6-0.8 %, s within 0.3 % of the truth.
      The price: an unknown axial tip force F_z is read as stiffness, s off by -F_z / d (0.1 N at
      50 kPa: 3 %, lateral error ~6 % where 'internal' gives 3-14.5 % with +-10 % E), and the
      axial component reported is axial_prior plus the residual N (an axial force faster than
      `scale_filter` shows in it transiently). A uniform E error only: a wrong cross-section would
      scale E a and E J differently.
    - 'decoupled': lateral tip rows only; the model's tip runs free axially under the known axial
      load `axial_prior` (plus a damping `axial_damping` toward the filtered measured axial velocity,
      which adds no stiffness), and the axial component is f_z = axial_prior + k_ax (z_f - z_hat)
      with the model's axial tip stiffness k_ax (Schur complement of dQ/dq, refreshed every
      `stiffness_every` ticks), never fed back into the model. The model's stretch is then its own
      (a 10 % softer plant: ~14 % lateral error through stretch softening and the arm length).
    - 'coupled': the paper's form, for comparison.

    In every mode the axial component is reported through a slow filter (`axial_filter`) and
    clamped to +-`axial_limit`. Each output also carries `stiffness_sensitivity`, the estimate's
    first-order change for a relative stiffness error `stiffness_uncertainty` at the current
    configuration: the quasi-static part scales with the elastic force, so it is
    eps Lambda A1 M^-1 (gravity - Q(q_hat, 0, 0)) (one more evaluation; axially 0 in 'decoupled'),
    the conditioning of the model's estimate whether or not 'stiffness' mode identifies E.

    Args:
        robot: the nominal arm (the observer's model).
        params: filters and gains.
        points_per_module: series points per module of the model.
        damping: damping reading of the model.

    Attributes:
        system: the model.
        q_hat, v_hat: the model state, shape (n_q,).
        axial_stiffness: k_ax [N/m] ('decoupled' mode).
        youngs_scale: identified s = E_plant / E_model ('stiffness' mode; 1 otherwise).
    """

    def __init__(self, robot: Manipulator, params: ObserverParams | None = None, points_per_module: int = 3,
                 damping: Literal['lumped', 'distributed'] = 'lumped') -> None:
        self.params = ObserverParams() if params is None else params
        self.system = RitzSystem(robot, points_per_module, damping=damping)
        self.terms = ModelTerms(self.system)
        self._dyn = RitzDynamics(robot, points_per_module, damping=damping)
        self.tip = self.terms.tip
        n_q = self.system.n_q
        self._rows3 = np.zeros((3, n_q))
        self._rows3[:, self.tip] = np.eye(3)
        self._axes = np.arange(2) if self.params.axial == 'decoupled' else np.arange(3)
        self._rows = self._rows3[self._axes]
        self.q_hat = self.system.straight_q()
        self.v_hat = np.zeros(n_q)
        self.axial_stiffness = math.nan
        self.reset()

    def reset(self, q0: ArrayLike | None = None, v0: ArrayLike | None = None,
              pressures: ArrayLike | None = None, tip_torque: ArrayLike | None = None) -> None:
        """Restart the model (default: at rest in the equilibrium for `pressures` and the axial prior) and the filters.

        Raises:
            ConfigError: a malformed argument.
        """
        system, par = self.system, self.params
        p = np.zeros(3 * system.n_modules) if pressures is None else system.pressures_vector(pressures)
        tau = np.zeros(3) if tip_torque is None else vec3(tip_torque, 'tip_torque')
        prior = np.array([0.0, 0.0, par.axial_prior if par.axial in ('stiffness', 'decoupled') else 0.0])
        if q0 is None:
            eq = self._dyn.equilibrium(p, prior, tau)
            self.q_hat = eq.q.copy() if eq.converged else system.straight_q()
        else:
            self.q_hat = system.validated_state(q0, 'q0').copy()
        self.v_hat = np.zeros(system.n_q) if v0 is None else system.validated_state(v0, 'v0').copy()
        self.filter = StateVariableFilter(2.0 * math.pi * par.cutoff)
        self._a_filt: Array | None = None
        self._f_static: Array | None = None
        self._f_inertial = np.zeros(3)
        self._f_axial: float | None = None
        self._d_bar: float | None = None  # low-passed d = dN_s/ds, 'stiffness' mode
        self.youngs_scale = 1.0
        self._t: float | None = None
        self._ticks = 0
        self._p_last, self._tau_last = p, tau
        self.axial_stiffness = math.nan
        if par.axial == 'decoupled':
            self._refresh_axial_stiffness(p, prior, tau)
        self.force = np.zeros(3)

    def _refresh_axial_stiffness(self, p: Array, f: Array, tau: Array) -> None:
        """k_ax = 1 / (K^-1)_zz at the tip, K = -dQ/dq at (q_hat, 0) with the current inputs."""
        system = self.system
        k_mat = -system.stiffness(self.q_hat, np.zeros(system.n_q), self.terms.loads(p, f, tau))
        iz = self.tip.start + 2
        try:
            compliance = float(np.linalg.solve(k_mat, np.eye(system.n_q)[iz])[iz])
        except np.linalg.LinAlgError:
            return
        if compliance > 0.0 and math.isfinite(compliance):
            self.axial_stiffness = 1.0 / compliance

    def update(self, t: float, tip_measured: ArrayLike, pressures: ArrayLike,
               tip_torque: ArrayLike | None = None) -> ObserverOutput:
        """One observer tick at time t [s].

        Args:
            t: time [s]; the first call only initialises the filters.
            tip_measured: measured tip position in `flop_base`, shape (3,) [m] (noisy).
            pressures: applied pressures, shape (n_modules, 3) or (3 n_modules,) [Pa].
            tip_torque: known tip torque, shape (3,) [N m].

        Returns:
            The estimate.

        Raises:
            ConfigError: a malformed argument (the observer state is unchanged).
            DynamicsError: the model became undefined (q_hat degenerate).
        """
        par, system = self.params, self.system
        x_m = vec3(tip_measured, 'tip_measured')
        p = system.pressures_vector(pressures)
        tau = np.zeros(3) if tip_torque is None else vec3(tip_torque, 'tip_torque')
        t = float(t)
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t
        x_f, v_f, a_f = self.filter.update(dt, x_m)
        if self._a_filt is None or par.acceleration_filter <= 0.0 or dt <= 0.0:
            self._a_filt = a_f.copy()
        else:
            self._a_filt = self._a_filt + (1.0 - math.exp(-dt / par.acceleration_filter)) * (a_f - self._a_filt)
        tip = self.tip
        ax, n_ax = self._axes, len(self._axes)
        decoupled, identify = par.axial == 'decoupled', par.axial == 'stiffness'
        f_known = np.zeros(3)
        if decoupled:
            f_known[2] = par.axial_prior + par.axial_damping * (v_f[2] - self.v_hat[tip.start + 2])
        elif identify:
            f_known[2] = par.axial_prior
        terms = self.terms.at(self.q_hat, self.v_hat, p, f_known, tau, want_force=True)
        assert terms.force is not None
        h = terms.h + terms.force @ f_known  # the known axial load, not estimated
        if par.axial in ('internal', 'stiffness'):  # lateral tip force and a uniform internal axial force
            assert terms.inputs is not None
            c_u = np.column_stack([terms.force[:, :2], terms.inputs[:, self.terms.axial_load_rows].sum(axis=1)])
        else:
            c_u = terms.force[:, ax]
        # -(elastic force): Q(q, 0, 0) = gravity + elastic, the elastic part proportional to E (Eq. 11, 13)
        zero = np.zeros(system.n_q)
        internal = system.gravity_force - system.evaluate(self.q_hat, zero, self.terms.loads(
            np.zeros_like(p), np.zeros(3), np.zeros(3))).force
        if identify:
            h = h - (self.youngs_scale - 1.0) * internal  # the model's elastic forces scaled by s
        b_tip = (self._a_filt + par.kd * (v_f - self.v_hat[tip]) + par.kp * (x_f - self.q_hat[tip]))[ax]
        qdd, u = augmented_solve(terms.mass, h, c_u, self._rows, np.zeros((n_ax, n_ax)), b_tip)
        # the split u = Lambda b + u_s (u is linear in b) and d = du/ds (u is linear in h)
        sol = np.linalg.solve(terms.mass, np.column_stack([c_u, internal]))
        lam = np.linalg.inv(self._rows @ sol[:, :n_ax])
        lam_b = np.zeros(3)
        lam_b[ax] = lam @ b_tip
        f_raw = np.zeros(3)
        f_raw[ax] = u
        d_scale = lam @ (self._rows @ sol[:, n_ax])
        if identify:
            self._identify_scale(dt, float(u[2] - (lam @ b_tip)[2]), float(d_scale[2]))
            f_raw[2] += par.axial_prior
        sens = np.zeros(3)
        sens[ax] = d_scale
        if not decoupled:
            lam_b[2] = 0.0  # the axial reading is slow-filtered as a whole below
        sens = par.stiffness_uncertainty * np.abs(sens)
        # integrate the model (semi-implicit Euler)
        if dt > 0.0:
            self.v_hat = self.v_hat + dt * qdd
            self.q_hat = self.q_hat + dt * self.v_hat
        if decoupled:
            self._ticks += 1
            if self._ticks % par.stiffness_every == 0 or not math.isfinite(self.axial_stiffness):
                self._refresh_axial_stiffness(p, np.array([0.0, 0.0, par.axial_prior]), tau)
            f_raw[2] = par.axial_prior + self.axial_stiffness * (x_f[2] - self.q_hat[tip.start + 2])
        f_stat = f_raw - lam_b
        # output filters
        if self._f_static is None or dt <= 0.0:
            self._f_static, self._f_inertial = f_stat.copy(), np.zeros(3)
        else:
            a_s = 1.0 - math.exp(-dt / par.force_filter) if par.force_filter > 0.0 else 1.0
            a_i = 1.0 - math.exp(-dt / par.inertial_filter) if par.inertial_filter > 0.0 else 1.0
            self._f_static = self._f_static + a_s * (f_stat - self._f_static)
            self._f_inertial = self._f_inertial + a_i * (lam_b - self._f_inertial)
        est = self._f_static + self._f_inertial
        if self._f_axial is None or dt <= 0.0:
            self._f_axial = float(f_raw[2])
        else:
            a_z = 1.0 - math.exp(-dt / par.axial_filter) if par.axial_filter > 0.0 else 1.0
            self._f_axial += a_z * (float(f_raw[2]) - self._f_axial)
        est[2] = float(np.clip(self._f_axial, -par.axial_limit, par.axial_limit))
        self.force = est
        return ObserverOutput(force=est.copy(), raw_force=f_raw, tip_filtered=x_f.copy(),
                              tip_model=self.q_hat[tip].copy(), stiffness_sensitivity=sens,
                              youngs_scale=self.youngs_scale)

    def _identify_scale(self, dt: float, n_static: float, d_n: float) -> None:
        """Move s = E_plant / E_model toward the scale that zeroes the quasi-static internal axial force.

        N_s is linear in s at the current state with slope d (the model's axial elastic force read at
        the tip), so s - N_s / d zeroes it (a Newton step). The step is blended with the nominal s = 1
        by w = d_bar^2 / (d_bar^2 + scale_prior_force^2) (d_bar: d low-passed), which weighs the
        stretch reading against the prior by its conditioning, and s follows the blend through a
        first-order low-pass (`scale_filter`); clamped to `SCALE_RANGE`.
        """
        par = self.params
        a = 1.0 - math.exp(-dt / par.scale_filter) if (par.scale_filter > 0.0 and dt > 0.0) else 1.0
        self._d_bar = d_n if self._d_bar is None else self._d_bar + a * (d_n - self._d_bar)
        if dt <= 0.0:
            return
        d_bar = self._d_bar
        w = d_bar * d_bar / (d_bar * d_bar + par.scale_prior_force**2) if d_bar != 0.0 else 0.0
        target = w * (self.youngs_scale - n_static / d_bar) + (1.0 - w) if w > 0.0 else 1.0
        lo, hi = SCALE_RANGE
        self.youngs_scale = float(np.clip(self.youngs_scale + a * (target - self.youngs_scale), lo, hi))
