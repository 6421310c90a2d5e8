"""A contact environment for the arm's tip: a plane with normal stiffness, damping and Coulomb friction.

The plane passes through `point` with unit `normal` pointing into free space. The tip penetrates by
d = -(p - point) . normal. While d > 0 the plane pushes with the penalty law

    f_n = max(0, k d - c (v . normal))      (no adhesion: the force never pulls)

and friction is Coulomb's with stick and slip (`TipContact`): where the tip touched down the plane
holds it with a tangential spring and damper of the same k and c, f_t = -k (p_t - anchor) - c v_t,
as long as |f_t| <= mu f_n (sticking); beyond, the anchor slides along with the tip so that
|f_t| = mu f_n, opposed to the motion (slipping). Unlike a velocity-regularised Coulomb law, which a
1 ms explicit hold turns into chatter (its slope mu f_n / v_slip is a huge viscous gain), every force
of this law is a spring or damper of the plane's own k and c: stable at the driver's step while
sqrt(k / m_tip) dt < 2.

Statics (`static_contact`): at rest there is no sliding velocity, so the static contact is frictionless
(Coulomb friction only bounds the tangential force a sticking tip can take); the normal force solves
f_n = k max(0, d(f_n)), where d(f_n) is the penetration of the equilibrium under the extra tip force
f_n normal. d falls as f_n grows, so the root is unique and bracketed by [0, k d(0)].
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from flop_ros.model.errors import ConfigError
from flop_ros.model.validation import as_vector3

Array = NDArray[np.float64]

#: the largest plane stiffness accepted [N/m]: the driver holds the contact force over one 1 ms step
#: (explicit penalty), stable while the tip's contact frequency sqrt(k / m_tip) stays well below 1/dt
MAX_STIFFNESS = 5000.0


@dataclass(frozen=True)
class ContactPlane:
    """A plane the tip presses against (module docstring). SI units, `flop_base`.

    Attributes:
        point: a point of the plane [m].
        normal: its normal, pointing into free space (normalised on construction).
        stiffness: normal stiffness k [N/m], in (0, MAX_STIFFNESS].
        damping: normal damping c [N s/m], >= 0.
        friction: Coulomb coefficient mu, >= 0.

    Raises:
        ConfigError: a non-finite or out-of-range value (named).
    """

    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    stiffness: float = 500.0
    damping: float = 2.0
    friction: float = 0.3

    def __post_init__(self) -> None:
        point = as_vector3(self.point, 'point')
        normal = as_vector3(self.normal, 'normal')
        length = float(np.linalg.norm(normal))
        if not length > 1e-9:
            msg = f'`normal` must be a nonzero vector, got {self.normal!r}'
            raise ConfigError(msg)
        for name, value, upper in (('stiffness', self.stiffness, MAX_STIFFNESS), ('damping', self.damping, 1e3),
                                   ('friction', self.friction, 10.0)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or not (0.0 <= value <= upper) or (name == 'stiffness' and value == 0.0):
                bracket = '(0' if name == 'stiffness' else '[0'
                msg = f'`{name}` must be in {bracket}, {upper:g}], got {value!r}'
                raise ConfigError(msg)
            object.__setattr__(self, name, float(value))
        object.__setattr__(self, 'point', (float(point[0]), float(point[1]), float(point[2])))
        unit = normal / length
        object.__setattr__(self, 'normal', (float(unit[0]), float(unit[1]), float(unit[2])))

    def penetration(self, position: ArrayLike) -> float:
        """The penetration d = -(p - point) . normal [m]: positive inside the obstacle."""
        p = np.asarray(position, dtype=float)
        return -float(np.dot(p - np.asarray(self.point), np.asarray(self.normal)))


class TipContact:
    """The tip's contact with `plane` over time: the force law and the friction anchor (module docstring)."""

    def __init__(self, plane: ContactPlane) -> None:
        self.plane = plane
        self._normal = np.asarray(plane.normal)
        #: where the tip sticks on the plane [m] (None while out of contact)
        self.anchor: Array | None = None

    def force(self, position: ArrayLike, velocity: ArrayLike) -> Array:
        """The plane's force on the tip [N] at `position` [m] moving at `velocity` [m/s]; updates the anchor."""
        out = np.zeros(3)
        plane, n = self.plane, self._normal
        p = np.asarray(position, dtype=float)
        depth = plane.penetration(p)
        if depth <= 0.0:
            self.anchor = None
            return out
        v = np.asarray(velocity, dtype=float)
        v_n = float(np.dot(v, n))
        f_n = max(0.0, plane.stiffness * depth - plane.damping * v_n)
        p_t = p - float(np.dot(p, n)) * n
        if self.anchor is None:
            self.anchor = p_t
        f_t = -plane.stiffness * (p_t - self.anchor) - plane.damping * (v - v_n * n)
        limit = plane.friction * f_n
        size = float(np.linalg.norm(f_t))
        if size > limit:  # slipping: the anchor follows the tip, the spring holds exactly mu f_n
            f_t *= limit / size
            self.anchor = p_t + f_t / plane.stiffness
        out[:] = f_n * n + f_t
        return out


def static_contact(solve: Callable[[Array], tuple[Array, bool]], plane: ContactPlane, tip_force: ArrayLike,
                   xtol: float = 1e-9) -> tuple[float, Array, bool]:
    """The normal force of the static contact and the equilibrium tip under it (module docstring).

    Args:
        solve: tip force [N] -> (tip position [m], converged) of the static equilibrium.
        plane: the contact plane.
        tip_force: the external tip force besides the contact [N].
        xtol: absolute tolerance on the normal force [N].

    Returns:
        (f_n [N], tip [m], converged): converged is False when an equilibrium along the way did not converge.
    """
    base = as_vector3(tip_force, 'tip_force')
    n = np.asarray(plane.normal)
    tip, ok = solve(base)
    if not ok:
        return 0.0, tip, False
    depth0 = plane.penetration(tip)
    if depth0 <= 0.0:
        return 0.0, tip, True
    failed = False

    def excess(f_n: float) -> float:
        nonlocal failed
        position, converged = solve(base + f_n * n)
        failed = failed or not converged
        return f_n - plane.stiffness * max(0.0, plane.penetration(position))

    f_n = float(brentq(excess, 0.0, plane.stiffness * depth0, xtol=xtol))
    tip, ok = solve(base + f_n * n)
    return f_n, tip, ok and not failed
