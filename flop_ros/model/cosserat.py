"""The full Cosserat-rod boundary value problem (Eq. 1-2, 4-5) solved by shooting: the reference.

With dead loads the internal force is known in closed form, n(s) = F + mu(s) g, so the shooting
unknown is the base moment m(0); the state (p, R, m) is integrated base to tip with an adaptive
8th-order Runge-Kutta method (scipy DOP853) and m(L) = M_tip is solved by Newton's method, with load
continuation when a direct start does not converge.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from flop_ros.model._kernels import strain_from_load
from flop_ros.model.statics import Equilibrium, LoadCase, validated

Array = NDArray[np.float64]

RTOL = 1e-11
ATOL = 1e-13
SAMPLES_PER_MODULE = 64
#: Rod-equation evaluations one solve may spend (all Newton iterations and continuation steps).
#: A resolved solve takes 1e3-5e4 (about 10 us each); the cap bounds the worst case at a few seconds.
MAX_EVALUATIONS = 200_000
#: Evaluations one base-to-tip integration may spend. A resolved shape needs 100-500; a Newton trial
#: moment that coils the rod into many turns would need far more, and is treated as a failed trial.
MAX_EVALUATIONS_PER_INTEGRATION = 2_000


@njit(cache=True)
def _rod_rhs(y, n, kv, ku, fp, tp, softening, out):  # type: ignore[no-untyped-def]
    """d/ds of (p, R, m): p' = R v, R' = R [u]x, m' = -p' x n (Eq. 1, 2, 4; no distributed torque).

    Products written out (no `@`): numpy's matmul binding would add seconds of compilation.
    """
    rot = y[3:12].reshape(3, 3)
    lf = np.empty(3)
    lm = np.empty(3)
    for b in range(3):
        lf[b] = rot[0, b] * n[0] + rot[1, b] * n[1] + rot[2, b] * n[2] + fp[b]
        lm[b] = rot[0, b] * y[12] + rot[1, b] * y[13] + rot[2, b] * y[14] + tp[b]
    ok, v0, v1, v2, u0, u1, u2 = strain_from_load(lf[0], lf[1], lf[2], lm[0], lm[1], lm[2],
                                                  kv[0], kv[1], kv[2], ku[0], ku[1], ku[2], softening)
    if not ok:
        out[:] = np.nan
        return
    for i in range(3):
        out[i] = rot[i, 0] * v0 + rot[i, 1] * v1 + rot[i, 2] * v2
        # R [u]x, column b is R (u x e_b)
        out[3 + 3 * i] = rot[i, 1] * u2 - rot[i, 2] * u1
        out[4 + 3 * i] = rot[i, 2] * u0 - rot[i, 0] * u2
        out[5 + 3 * i] = rot[i, 0] * u1 - rot[i, 1] * u0
    out[12] = -(out[1] * n[2] - out[2] * n[1])
    out[13] = -(out[2] * n[0] - out[0] * n[2])
    out[14] = -(out[0] * n[1] - out[1] * n[0])


class _IntegrationError(Exception):
    """One integration cannot go on: no stretch root, a non-finite state, or too many evaluations."""


class _BudgetError(Exception):
    """The solve spent its MAX_EVALUATIONS rod-equation evaluations."""


class _Shooter:
    """Integrates the rod for a given base moment and load scale, within an evaluation budget."""

    def __init__(self, lengths: Array, case: LoadCase, max_evaluations: int) -> None:
        self.lengths = lengths
        self.case = case
        self.evaluations_left = max_evaluations
        self.failure = ''  #: why the last integration stopped early, '' when it reached the tip
        n_mod = len(lengths)
        # distal mass at the base of each module (caps of this and later modules, later bodies)
        self.distal = np.array([np.sum(case.cap_mass[k:]) + np.sum(case.line_mass[k + 1:] * lengths[k + 1:])
                                for k in range(n_mod)])

    def force(self, k: int, s: float, scale: float) -> Array:
        """n(s) on module k at local s for loads scaled by `scale`, shape (3,) [N]."""
        case = self.case
        mu = self.distal[k] + case.line_mass[k] * (self.lengths[k] - s)
        out: Array = scale * (case.force + mu * case.gravity)
        return out

    def integrate(self, m0: Array, scale: float, samples: bool = False) -> tuple[Array, list[Array]]:
        """State at the tip (and, if asked, samples per module: arc, points, tangents).

        A NaN state means the integration stopped early; `failure` says why.
        """
        case = self.case
        y = np.concatenate([np.zeros(3), np.eye(3).ravel(), m0])
        sampled: list[Array] = []
        allowance = [MAX_EVALUATIONS_PER_INTEGRATION]
        self.failure = ''
        if not np.all(np.isfinite(m0)):  # a Newton step that overflowed; solve_ivp would raise ValueError
            self.failure = 'the base moment overflowed to a non-finite value'
            return np.full(15, np.nan), sampled
        for k, length in enumerate(self.lengths):
            fp, tp = scale * case.fp[k], scale * case.tp[k]
            buf = np.empty(15)

            def rhs(s: float, state: Array, k: int = k, fp: Array = fp, tp: Array = tp,
                    buf: Array = buf) -> Array:
                self.evaluations_left -= 1
                allowance[0] -= 1
                if self.evaluations_left < 0:
                    raise _BudgetError
                if allowance[0] < 0:
                    raise _IntegrationError(f'an integration needs more than {MAX_EVALUATIONS_PER_INTEGRATION} '
                                            'evaluations (the rod coils too tightly to resolve)')
                # the sampling pass hands rows of sol.y.T: strided views the kernel's reshape refuses
                _rod_rhs(np.ascontiguousarray(state), self.force(k, s, scale), case.kv[k], case.ku[k], fp, tp,
                         case.softening, buf)
                if not np.isfinite(buf[0]):
                    # solve_ivp would retry non-finite derivatives forever
                    raise _IntegrationError('a non-finite state (no stretch root)')
                return buf.copy()

            t_eval = np.linspace(0.0, length, SAMPLES_PER_MODULE + 1) if samples else None
            try:
                with np.errstate(over='ignore', invalid='ignore'):  # an overflow is reported, not warned
                    sol = solve_ivp(rhs, (0.0, length), y, method='DOP853', rtol=RTOL, atol=ATOL, t_eval=t_eval)
            except _IntegrationError as err:
                self.failure = str(err)
                return np.full(15, np.nan), sampled
            if not sol.success or not np.all(np.isfinite(sol.y[:, -1])):
                self.failure = f'the integration failed: {sol.message}'
                return np.full(15, np.nan), sampled
            y = sol.y[:, -1].copy()
            if samples:
                sampled.append(sol.y.T.copy())
                sampled.append(np.array([rhs(s, st) for s, st in zip(sol.t, sol.y.T, strict=True)]))
        return y, sampled


def _newton(shooter: _Shooter, m0: Array, scale: float, target: Array, moment_scale: float,
            tol: float, max_iter: int) -> tuple[Array, bool, int, float]:
    """Newton on m(0) so that m(L) = target; returns (m0, converged, iterations, residual [m])."""
    def residual(m: Array) -> Array:
        out: Array = (shooter.integrate(m, scale)[0][12:15] - target) / moment_scale
        return out

    r = residual(m0)
    for it in range(max_iter + 1):
        norm = float(np.max(np.abs(r))) if np.all(np.isfinite(r)) else np.inf
        if norm <= tol:
            return m0, True, it, norm
        if it == max_iter or not np.isfinite(norm):
            return m0, False, it, norm
        jac = np.empty((3, 3))
        h = 1e-6 * moment_scale
        for c in range(3):
            mp = m0.copy()
            mp[c] += h
            jac[:, c] = (residual(mp) - r) / h
        try:
            step = np.linalg.solve(jac, -r)
        except np.linalg.LinAlgError:
            return m0, False, it, norm
        alpha = 1.0
        for _ in range(10):
            trial = m0 + alpha * step
            r_trial = residual(trial)
            if np.all(np.isfinite(r_trial)) and np.max(np.abs(r_trial)) < norm:
                break
            alpha *= 0.5
        else:
            return m0, False, it, norm
        m0, r = trial, r_trial
    return m0, False, max_iter, float(np.max(np.abs(r)))


def solve_cosserat(lengths: Array, case: LoadCase, node_arc: Array, tol: float = 1e-12,
                   max_iter: int = 30, max_evaluations: int = MAX_EVALUATIONS,
                   base_moment: Array | None = None) -> Equilibrium:
    """Cosserat-rod equilibrium by shooting on the base moment.

    Args:
        lengths: module lengths, shape (n,) [m].
        case: loads and section properties.
        node_arc: reference arc lengths at which q samples the backbone, shape (n_q/3,) [m].
        tol: tolerance on the tip-moment residual, expressed as a tip deflection [m].
        max_iter: Newton iterations per continuation step.
        max_evaluations: rod-equation evaluations the whole solve may spend (bounds its time).
        base_moment: first guess of m(0) in `flop_base`, shape (3,) [N m]; None takes the straight arm's.
            Where several equilibria exist, Newton finds the one nearest the guess.
    """
    shooter = _Shooter(lengths, case, max_evaluations)
    total = float(np.sum(lengths))
    bend = float(np.min(case.ku[:, 0]))
    moment_scale = bend / total  # a moment error of moment_scale bends the tip by about one length
    # initial guess: the straight arm's base moment
    weight = (np.sum(case.cap_mass) + np.sum(case.line_mass * lengths)) * case.gravity
    if base_moment is None:
        m_guess = case.torque + np.cross([0.0, 0.0, total], case.force) + np.cross([0.0, 0.0, 0.5 * total], weight)
    else:
        m_guess = np.array(base_moment, dtype=float)
    tol_rel = tol / total
    iterations = 0
    try:
        m0, ok, iterations, res = _newton(shooter, m_guess, 1.0, case.torque, moment_scale, tol_rel, max_iter)
        n_steps = 4
        while not ok and n_steps <= 64:
            m0 = np.zeros(3)
            iterations = 0
            for i in range(1, n_steps + 1):
                scale = i / n_steps
                m0, ok, its, res = _newton(shooter, m0, scale, scale * case.torque, moment_scale, tol_rel,
                                           max_iter)
                iterations += its
                if not ok:
                    break
            n_steps *= 4
        _, sampled = shooter.integrate(m0, 1.0, samples=True)
    except _BudgetError:
        return _failed(node_arc, total, iterations, max_evaluations,
                       f'evaluation budget exhausted ({max_evaluations} rod-equation evaluations)')
    evaluations = max_evaluations - shooter.evaluations_left
    if len(sampled) < 2 * len(lengths):
        return _failed(node_arc, total, iterations, evaluations, f'integration failed: {shooter.failure}')
    states = np.concatenate(sampled[0::2])
    derivs = np.concatenate(sampled[1::2])
    arc = np.concatenate([np.linspace(0.0, length, SAMPLES_PER_MODULE + 1) + np.sum(lengths[:k])
                          for k, length in enumerate(lengths)])
    eq = Equilibrium('cosserat', np.zeros(3 * len(node_arc)), ok,
                     'converged' if ok else 'shooting did not converge', res * total, iterations,
                     arc, states[:, 0:3].copy(), derivs[:, 0:3].copy(), states[-1, 3:12].reshape(3, 3).copy(),
                     extras={'base_moment': m0, 'evaluations': np.array(evaluations)})
    eq.q = eq.backbone_at(node_arc).ravel()
    return validated(eq, lengths, case)


def _failed(node_arc: Array, total: float, iterations: int, evaluations: int, message: str) -> Equilibrium:
    """A non-converged result without geometry (NaN), for a solve stopped before it had a backbone."""
    nan = np.full((2, 3), np.nan)
    return Equilibrium('cosserat', np.full(3 * len(node_arc), np.nan), False, message, np.inf, iterations,
                       np.array([0.0, total]), nan, nan.copy(), np.full((3, 3), np.nan),
                       extras={'evaluations': np.array(evaluations)})
