"""Tip-force estimation: Eq. 23 with the tip force unknown, read by a momentum observer (`ForceObserver`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flop_ros.model.control import _kernels as _kn
from flop_ros.model.control._validation import check_positive, finite_time, tick_failure, vec3
from flop_ros.model.control.augmented import ModelTerms
from flop_ros.model.control.filters import second_order_transition
from flop_ros.model.dynamics import Damping, RitzDynamics, RitzSystem
from flop_ros.model.errors import ConfigError
from flop_ros.model.manipulator import Manipulator

Array = NDArray[np.float64]
AxialMode = Literal['stiffness', 'internal', 'decoupled', 'coupled']
Estimator = Literal['momentum', 'split']
#: bounds of the identified Young's modulus scale E_plant / E_model (`ForceObserver`, 'stiffness' mode)
SCALE_RANGE = (0.5, 2.0)
#: ticks between refreshes of the model Jacobians of the linearly implicit model step (sheared model)
_JACOBIAN_EVERY = 100


@dataclass(frozen=True)
class ObserverParams:
    """Parameters of `ForceObserver` (SI units).

    Attributes:
        estimator: 'momentum' (default: the generalized-momentum observer, one first-order filter of gain
            `momentum_gain` on the whole lateral force; see `ForceObserver`) or 'split' (the former
            estimate: its quasi-static part through `force_filter`, its inertial part through
            `inertial_filter`; it reads the arm's ring as force).
        momentum_gain: K_O [1/s] of the momentum observer: the estimate follows the force as
            K_O / (s + K_O) (within 10 % of a step after 2.3 / K_O plus the tip filter's delay).
        cutoff: cutoff of the 2nd-order Butterworth filter of the measured tip [Hz] (and, with the
            'momentum' estimator, of the applied pressures the model takes); it sets the estimate's
            delay (about 1.41/(2 pi cutoff)) against its noise.
        acceleration_filter: extra first-order low-pass on the filtered tip acceleration [s].
        kp, kd: stabilisation of the constraint (the paper's "PID for numerical error compensation"):
            the model tip follows the filtered tip with these gains [1/s^2], [1/s] (default: a
            critically damped 200 rad/s; above ~1000 rad/s the explicit 1 ms model step is unstable).
        force_filter: first-order low-pass on the quasi-static part of the estimate [s] ('split').
        inertial_filter: first-order low-pass on the inertial part Lambda b_tip [s] (noisy, small at
            low frequency; 'split').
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
        max_step: largest model step per tick [s]: a longer tick interval (a gap) advances the model
            by max_step only (a 0.2 s gap in one explicit step would diverge); the stabilisation
            then pulls the model onto the filtered tip. The step is semi-implicit Euler when that is
            stable at max_step (with 25 % margin; positions-only, 3 points, at 1 ms), else linearly
            implicit with the model's Jacobians refreshed every 100 ticks (the sheared model's
            shear modes reach ~5100 rad/s).
        outlier_distance, outlier_speed: a measurement farther than outlier_distance [m] +
            outlier_speed [m/s] * dt from the filtered tip is rejected as an outlier (the tick is
            held), up to `outlier_ticks` ticks in a row; a jump that persists longer is accepted as
            the arm's position and restarts the tip filter there.
    """

    estimator: Estimator = 'momentum'
    momentum_gain: float = 80.0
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
    max_step: float = 1e-3
    outlier_distance: float = 0.01
    outlier_speed: float = 1.0
    outlier_ticks: int = 3

    def __post_init__(self) -> None:
        check_positive('cutoff', self.cutoff, allow_zero=False)
        for name in ('acceleration_filter', 'kp', 'kd', 'force_filter', 'inertial_filter', 'axial_damping',
                     'axial_filter', 'axial_limit', 'stiffness_uncertainty', 'scale_filter',
                     'scale_prior_force'):
            check_positive(name, getattr(self, name))
        if not (isinstance(self.axial_prior, (int, float)) and math.isfinite(self.axial_prior)):
            msg = f'`axial_prior` must be a finite force [N], got {self.axial_prior!r}'
            raise ConfigError(msg)
        if self.estimator not in ('momentum', 'split'):
            msg = f"`estimator` must be 'momentum' or 'split', got {self.estimator!r}"
            raise ConfigError(msg)
        check_positive('momentum_gain', self.momentum_gain, allow_zero=False)
        if self.axial not in ('stiffness', 'internal', 'decoupled', 'coupled'):
            msg = f"`axial` must be 'stiffness', 'internal', 'decoupled' or 'coupled', got {self.axial!r}"
            raise ConfigError(msg)
        check_positive('max_step', self.max_step, allow_zero=False)
        check_positive('outlier_distance', self.outlier_distance, allow_zero=False)
        check_positive('outlier_speed', self.outlier_speed)
        if not (isinstance(self.outlier_ticks, int) and self.outlier_ticks >= 0):
            msg = f'`outlier_ticks` must be a non-negative integer, got {self.outlier_ticks!r}'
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
        held: the tick was rejected (an outlier, a measurement beyond the arm's reach, a model step
            that failed): the previous estimate is returned and the observer state is unchanged.
        message: why the tick was held ('' otherwise).
    """

    force: Array
    raw_force: Array
    tip_filtered: Array
    tip_model: Array
    stiffness_sensitivity: Array
    youngs_scale: float = 1.0
    held: bool = False
    message: str = ''


class ForceObserver:
    """Shape-based tip-force estimation: Eq. 23 with the tip force unknown, read by a momentum observer.

    Estimator (docs/observer.md): by default ('momentum') the estimate is the generalized-momentum
    observer of De Luca and Mattone, r = K_O (p - p(0) - int (h + M_dot v + r) dt) with p = M v, read
    at the tip rows (F = Lambda A1 M^-1 r): from the tip (`update`) on the observer's own model state
    below, whose momentum changes by the force of each model step (the implicit step's correction
    included), so the estimate is that force through one first-order filter K_O / (s + K_O), with the
    applied pressures through the tip's filter (the model takes both with the same delay); from the
    measured full state (`update_state`) on that state itself. The former estimate ('split': the
    start-of-step force, its inertial part filtered at `inertial_filter`, the rest at `force_filter`,
    the pressures unfiltered) read the arm's ~11 Hz ring as force. What follows describes the model
    and the axial channel, which both estimators share.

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

    The tick after the argument checks is one compiled call (`_kernels.observer_tick`). Bad input:
    a malformed or non-finite argument (t included) raises ConfigError and changes nothing; an
    outlier (`outlier_distance`), a measurement beyond twice the arm's length or a model step that
    fails returns the previous estimate with `ObserverOutput.held`, changing nothing; a gap between
    ticks advances the model by at most `max_step`.

    Args:
        robot: the nominal arm (the observer's model).
        params: filters and gains.
        points_per_module: series points per module of the model.
        damping: damping reading of the model.
        shear: the sheared kinematic form (as the driver's, e.g. 5 points per module); its model step
            is linearly implicit (see `ObserverParams.max_step`).

    Attributes:
        system: the model.
        q_hat, v_hat: the model state, shape (n_q,).
        axial_stiffness: k_ax [N/m] ('decoupled' mode).
        youngs_scale: identified s = E_plant / E_model ('stiffness' mode; 1 otherwise).
    """

    def __init__(self, robot: Manipulator, params: ObserverParams | None = None, points_per_module: int = 3,
                 damping: Damping = 'lumped', shear: bool = False) -> None:
        self.params = ObserverParams() if params is None else params
        self.system = RitzSystem(robot, points_per_module, damping=damping, shear=shear)
        self.terms = ModelTerms(self.system)
        self._dyn = RitzDynamics(robot, points_per_module, damping=damping, shear=shear)
        self.tip = self.terms.tip
        n_q = self.system.n_q
        self._axes = np.arange(2) if self.params.axial == 'decoupled' else np.arange(3)
        # the compiled model step: the loads columns of the unknowns and how they combine into C_u
        terms = self.terms
        force_cols = [int(np.flatnonzero(terms.per_force[:, c])[0]) for c in range(3)]
        if self.params.axial in ('internal', 'stiffness'):  # lateral tip force, a uniform internal axial force
            cols = force_cols[:2] + [int(r) for r in terms.axial_load_rows]
            combine = np.zeros((len(cols), 3))
            combine[0, 0] = combine[1, 1] = 1.0
            combine[2:, 2] = 1.0
        else:
            cols = [force_cols[int(a)] for a in self._axes]
            combine = np.eye(len(cols))
        if not np.all([terms.per_force[force_cols[c], c] == 1.0 for c in range(3)]):
            msg = 'the tip force does not enter RitzSystem.loads as a unit entry'
            raise ConfigError(msg)
        self._columns = np.array(cols, dtype=np.int64)
        self._combine = combine
        self._reach = 2.0 * float(sum(robot.lengths))
        self._tip_q = np.array([self.tip.start + c for c in range(3)], dtype=np.int64)
        self._load_map = np.ascontiguousarray(np.column_stack([terms.per_pressure, terms.per_force, terms.per_torque]))
        par = self.params
        cfg = np.zeros(_kn.N_OBS_CFG)
        cfg[_kn.OBS_KP], cfg[_kn.OBS_KD] = par.kp, par.kd
        cfg[_kn.OBS_CUTOFF], cfg[_kn.OBS_ZETA] = 2.0 * math.pi * par.cutoff, 1.0 / math.sqrt(2.0)
        cfg[_kn.OBS_ACCEL_FILTER], cfg[_kn.OBS_FORCE_FILTER] = par.acceleration_filter, par.force_filter
        cfg[_kn.OBS_INERTIAL_FILTER], cfg[_kn.OBS_AXIAL_FILTER] = par.inertial_filter, par.axial_filter
        cfg[_kn.OBS_AXIAL_LIMIT], cfg[_kn.OBS_AXIAL_PRIOR] = par.axial_limit, par.axial_prior
        cfg[_kn.OBS_AXIAL_DAMPING] = par.axial_damping
        cfg[_kn.OBS_MODE] = {'stiffness': _kn.STIFFNESS, 'internal': _kn.INTERNAL, 'decoupled': _kn.DECOUPLED,
                             'coupled': _kn.COUPLED}[par.axial]
        cfg[_kn.OBS_SCALE_FILTER], cfg[_kn.OBS_SCALE_PRIOR] = par.scale_filter, par.scale_prior_force
        cfg[_kn.OBS_UNCERTAINTY], cfg[_kn.OBS_MAX_STEP] = par.stiffness_uncertainty, par.max_step
        cfg[_kn.OBS_SCALE_LO], cfg[_kn.OBS_SCALE_HI] = SCALE_RANGE
        cfg[_kn.OBS_ESTIMATOR] = {'momentum': _kn.MOMENTUM, 'split': _kn.SPLIT}[par.estimator]
        cfg[_kn.OBS_MOMENTUM_GAIN] = par.momentum_gain
        self._cfg = cfg
        self._state = np.zeros(_kn.S_Q + 2 * n_q + 2 * 3 * self.system.n_modules)
        self._out = np.zeros(_kn.O_CORE + 3 * len(self._axes))
        self._phi = np.array([1.0, 0.0, 0.0, 1.0])
        self._phi_dt = -1.0
        self._a_q = self._a_v = np.zeros((n_q, n_q))
        self.reset()
        a_q, a_v = self._constrained_jacobians()
        cfg[_kn.OBS_IMPLICIT] = float(not _explicit_step_stable(a_q, a_v, 1.25 * par.max_step))
        if cfg[_kn.OBS_IMPLICIT]:
            self._a_q, self._a_v = a_q, a_v

    def _constrained_jacobians(self, pressures: Array | None = None, tip_torque: Array | None = None
                               ) -> tuple[Array, Array]:
        """The observer model's linearised acceleration A_q dq + A_v dv at q_hat (at rest) under the inputs.

        The inputs (default none; the axial prior in 'stiffness' and 'decoupled' mode) change the
        stiffness (the pressure forces follow the sections, stretch softening): with the Jacobian of
        other inputs the implicit step's slow modes would be off (a W-method is first order only).

        The model follows the filtered tip through the constraint rows (Eq. 23 with the tip force
        unknown and the kp, kd stabilisation); with K = dQ/dq, D = dQ/dq_dot, G = M^-1 C_u Lambda A1:
        A_q = (I - G) M^-1 K - kp M^-1 C_u Lambda A1, A_v = (I - G) M^-1 D - kd M^-1 C_u Lambda A1.
        """
        system, par = self.system, self.params
        n_q = system.n_q
        zero = np.zeros(n_q)
        p = np.zeros(3 * system.n_modules) if pressures is None else pressures
        tau = np.zeros(3) if tip_torque is None else tip_torque
        loads = self.terms.loads(p, self._prior_force(), tau)
        stiff = system.stiffness(self.q_hat, zero, loads)
        terms = system.evaluate(self.q_hat, zero, loads)
        _, _, b_loads = system.force_and_inputs(self.q_hat, zero)
        c_u = b_loads[:, self._columns] @ self._combine
        rows = np.zeros((len(self._axes), n_q))
        rows[np.arange(len(self._axes)), self.tip.start + self._axes] = 1.0
        m_inv = np.linalg.inv(terms.mass)
        pull = m_inv @ c_u @ np.linalg.inv(rows @ m_inv @ c_u) @ rows
        proj = np.eye(n_q) - pull
        a_q: Array = proj @ m_inv @ stiff - par.kp * pull
        a_v: Array = proj @ m_inv @ (-terms.damping) - par.kd * pull
        return a_q, a_v

    @property
    def q_hat(self) -> Array:
        """The model's coordinates, shape (n_q,) [m] (a view of the observer state)."""
        n_q = self.system.n_q
        return self._state[_kn.S_Q:_kn.S_Q + n_q]

    @property
    def v_hat(self) -> Array:
        """The model's rates, shape (n_q,) [m/s] (a view of the observer state)."""
        n_q = self.system.n_q
        return self._state[_kn.S_Q + n_q:_kn.S_Q + 2 * n_q]

    @property
    def youngs_scale(self) -> float:
        """Identified s = E_plant / E_model ('stiffness' mode; 1 otherwise)."""
        return float(self._state[_kn.S_SCALE])

    @property
    def axial_stiffness(self) -> float:
        """k_ax [N/m] of the model's tip ('decoupled' mode; nan otherwise)."""
        return float(self._state[_kn.S_KAX])

    def reset(self, q0: ArrayLike | None = None, v0: ArrayLike | None = None,
              pressures: ArrayLike | None = None, tip_torque: ArrayLike | None = None) -> None:
        """Restart the model (default: at rest in the equilibrium for `pressures` and the axial prior) and the filters.

        Raises:
            ConfigError: a malformed argument (the observer is unchanged).
        """
        system, par = self.system, self.params
        p = np.zeros(3 * system.n_modules) if pressures is None else system.pressures_vector(pressures)
        tau = np.zeros(3) if tip_torque is None else vec3(tip_torque, 'tip_torque')
        prior = self._prior_force()
        q_start = None if q0 is None else system.validated_state(q0, 'q0')
        v_start = np.zeros(system.n_q) if v0 is None else system.validated_state(v0, 'v0')
        if q_start is None:
            eq = self._dyn.equilibrium(p, prior, tau)
            q_start = eq.q if eq.converged else system.straight_q()
        self._state[:] = 0.0
        self.q_hat[:], self.v_hat[:] = q_start, v_start
        self._state[_kn.S_SCALE] = 1.0
        self._state[_kn.S_KAX] = math.nan
        self._t: float | None = None
        self._ticks = 0
        if par.axial == 'decoupled':
            self._refresh_axial_stiffness(p, prior, tau)
        self.force = np.zeros(3)
        self._rejected = 0
        self._last: ObserverOutput | None = None
        if self._cfg[_kn.OBS_IMPLICIT]:  # the implicit step's Jacobians under the inputs it starts with
            self._a_q, self._a_v = self._constrained_jacobians(p, tau)

    def _prior_force(self) -> Array:
        """The known tip force the model carries: the axial prior in 'stiffness' and 'decoupled' mode."""
        par = self.params
        return np.array([0.0, 0.0, par.axial_prior if par.axial in ('stiffness', 'decoupled') else 0.0])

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
            self._state[_kn.S_KAX] = 1.0 / compliance

    def update(self, t: float, tip_measured: ArrayLike, pressures: ArrayLike,
               tip_torque: ArrayLike | None = None) -> ObserverOutput:
        """One observer tick at time t [s] from the measured tip.

        Args:
            t: time [s]; the first call only initialises the filters.
            tip_measured: measured tip position in `flop_base`, shape (3,) [m] (noisy).
            pressures: applied pressures, shape (n_modules, 3) or (3 n_modules,) [Pa].
            tip_torque: known tip torque, shape (3,) [N m].

        Returns:
            The estimate; a rejected tick (an outlier, a failed model step) returns the previous one
            with `held` set and its `message`, the observer state unchanged.

        Raises:
            ConfigError: a malformed or non-finite argument (named; the observer state is unchanged).
        """
        t = finite_time(t)
        x_m = vec3(tip_measured, 'tip_measured')
        return self._tick(t, x_m, None, None, pressures, tip_torque)

    def update_state(self, t: float, q: ArrayLike, v: ArrayLike, pressures: ArrayLike,
                     tip_torque: ArrayLike | None = None) -> ObserverOutput:
        """One observer tick at time t [s] from the measured full state (q, q_dot): the momentum observer.

        The measured state replaces the model's (no tip filter, no model step): the generalized
        momentum p = M(q) q_dot of the measured state, r = K_O (p - p(0) - int (h + M_dot q_dot + r) dt),
        read at the tip rows (see `ForceObserver`). One tick per measurement, whatever its interval
        (`max_step` does not apply). 'decoupled' mode is refused (its axial channel is the model's
        free axial motion, which the measured state does not have).

        Args:
            t: time [s]; the first call only initialises the residual.
            q, v: the measured generalised coordinates [m] and rates [m/s], shape (n_q,) each.
            pressures: applied pressures, shape (n_modules, 3) or (3 n_modules,) [Pa].
            tip_torque: known tip torque, shape (3,) [N m].

        Returns:
            The estimate (`update`'s).

        Raises:
            ConfigError: a malformed or non-finite argument, or 'decoupled' mode (the state is unchanged).
        """
        if self.params.axial == 'decoupled':
            msg = "update_state needs an axial mode other than 'decoupled' (no model of its own to run free axially)"
            raise ConfigError(msg)
        t = finite_time(t)
        q_m = self.system.validated_state(q, 'q')
        v_m = self.system.validated_state(v, 'v')
        return self._tick(t, q_m[self.tip].copy(), q_m, v_m, pressures, tip_torque)

    def _tick(self, t: float, x_m: Array, q_m: Array | None, v_m: Array | None, pressures: ArrayLike,
              tip_torque: ArrayLike | None) -> ObserverOutput:
        """The checks and the compiled tick of `update` (q_m None) and `update_state`."""
        par, system = self.params, self.system
        p = system.pressures_vector(pressures)
        tau = np.zeros(3) if tip_torque is None else vec3(tip_torque, 'tip_torque')
        use_state = q_m is not None and v_m is not None
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        if max(abs(x_m[0]), abs(x_m[1]), abs(x_m[2])) > self._reach:
            return self._held(f'measurement {x_m.tolist()} m lies beyond the reach of the arm: rejected')
        jump = float(np.abs(x_m - self._state[_kn.S_XF:_kn.S_XF + 3]).max()) if self._t is not None else 0.0
        if jump > par.outlier_distance + par.outlier_speed * dt and self._rejected < par.outlier_ticks:
            self._rejected += 1
            return self._held(f'measurement {x_m.tolist()} m is {jump:.3g} m from the filtered tip: rejected as an '
                              'outlier')
        # a jump that persisted past the outlier ticks is the arm, not a glitch: restart the filter there
        restart = 0 < par.outlier_ticks <= self._rejected and jump > par.outlier_distance + par.outlier_speed * dt
        if dt > 0.0 and dt != self._phi_dt:
            self._phi[:] = second_order_transition(self._cfg[_kn.OBS_CUTOFF], self._cfg[_kn.OBS_ZETA], dt)
            self._phi_dt = dt
        if par.axial == 'decoupled' and dt > 0.0 and (
                (self._ticks + 1) % par.stiffness_every == 0 or not math.isfinite(self.axial_stiffness)):
            self._refresh_axial_stiffness(p, np.array([0.0, 0.0, par.axial_prior]), tau)
        out = self._out
        if self._cfg[_kn.OBS_IMPLICIT] and not use_state and dt > 0.0 and (self._ticks + 1) % _JACOBIAN_EVERY == 0:
            self._a_q, self._a_v = self._constrained_jacobians(p, tau)
        tick = _kn.OBSERVER_TICKS[system.kind]
        q_in = self._state[:0] if q_m is None else q_m
        v_in = self._state[:0] if v_m is None else v_m
        status = tick(system.model, self._cfg, self._columns, self._combine, system.gravity_force, self._tip_q,
                      self._load_map, x_m, q_in, v_in, use_state, p, tau, dt, restart, self._phi, self._a_q,
                      self._a_v, self._state, out)
        if status != _kn.OK:
            return self._held(tick_failure(-100 - status if status > 0 else status))
        self._t = t
        self._rejected = 0
        if dt > 0.0:
            self._ticks += 1
        tip = self.tip
        self.force = out[_kn.O_FORCE:_kn.O_FORCE + 3].copy()
        self._last = ObserverOutput(force=self.force.copy(), raw_force=out[_kn.O_RAW:_kn.O_RAW + 3].copy(),
                                    tip_filtered=self._state[_kn.S_XF:_kn.S_XF + 3].copy(),
                                    tip_model=self.q_hat[tip].copy(),
                                    stiffness_sensitivity=out[_kn.O_SENS:_kn.O_SENS + 3].copy(),
                                    youngs_scale=self.youngs_scale)
        return self._last

    def _held(self, message: str) -> ObserverOutput:
        """The output of a rejected tick: the previous estimate flagged (zeros before the first good tick)."""
        if self._last is None:
            zero = np.zeros(3)
            return ObserverOutput(force=zero, raw_force=zero.copy(), tip_filtered=self.q_hat[self.tip].copy(),
                                  tip_model=self.q_hat[self.tip].copy(), stiffness_sensitivity=zero.copy(),
                                  youngs_scale=self.youngs_scale, held=True, message=message)
        return replace(self._last, held=True, message=message)


def _explicit_step_stable(a_q: Array, a_v: Array, h: float) -> bool:
    """Whether semi-implicit Euler with step h is stable on dq_dd = A_q dq + A_v dv (spectral radius <= 1).

    One step maps (dq, dv) by [[I + h^2 A_q, h (I + h A_v)], [h A_q, I + h A_v]]. Positions-only
    with 3 points it is at 1 ms (fastest mode ~930 rad/s); the sheared model with 5 points (shear
    modes up to ~5100 rad/s) is not, and the observer then takes the linearly implicit step.
    """
    eye = np.eye(a_q.shape[0])
    step = np.block([[eye + h * h * a_q, h * (eye + h * a_v)], [h * a_q, eye + h * a_v]])
    return bool(np.max(np.abs(np.linalg.eigvals(step))) <= 1.0 + 1e-9)
