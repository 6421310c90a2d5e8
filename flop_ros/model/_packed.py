"""One packed array per dynamic model, the EOM of each kind on it, and the one-time compile of its kernel.

The steppers take the model as one float array (each array argument costs ~0.2 us of numba
dispatch): a header [kind, n_s, n_t, n_mod, n_g, softening, law], the module constants `coef`, then
the kind's arrays raveled:
    KIRCHHOFF (`_dynamics_kernels`): basis, weights, mass, gravity;
    SHEARED (`_shear_kernels`): d1, d2, d1_base, shear_basis, twist_basis, weights, mass, gravity, tip_map.

Each kind has its own compiled entry points (those built on `evaluate_kirchhoff` or `evaluate_sheared`),
so a model compiles only its own kernel. The kind-generic code above them (the steppers, the
finite-difference stiffness) is written once as `register_jitable` functions that take the kind's
`evaluate` as an argument; numba specialises them inside each entry point (`evaluate_*` are
`register_jitable` too: a compiled dispatcher passed as a value would be a dynamic global, which
numba cannot cache). Each kernel is
compiled for one signature (arrays of any layout, EOM_SIGNATURE) by `prepare_kernel` before any
entry point that calls it, and never again.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numba.extending import register_jitable

from flop_ros.model import _cache
from flop_ros.model import _dynamics_kernels as _k
from flop_ros.model import _shear_kernels as _s
from flop_ros.model._dynamics_kernels import view2, view3, view4

KIRCHHOFF = 0
SHEARED = 1
HEADER = 7


def pack(kind: int, n_s: int, n_t: int, n_g: int, softening: bool, law: int, coef: np.ndarray,
         *arrays: np.ndarray) -> np.ndarray:
    """The packed model: header, coef (n_mod rows) and the arrays in the order of the module docstring."""
    header = np.array([kind, n_s, n_t, coef.shape[0], n_g, float(softening), law], dtype=float)
    return np.concatenate([header, coef.ravel(), *(a.ravel() for a in arrays)])


@njit(cache=True)
def dimensions(model):  # type: ignore[no-untyped-def]
    """(n_mod, n_g, softening, law) from the header."""
    return int(model[3]), int(model[4]), model[5] != 0.0, int(model[6])


@njit(cache=True)
def coefficients(model, n_mod):  # type: ignore[no-untyped-def]
    """The module constants, shape (n_mod, N_COEF) or (n_mod, N_COEF_SHEAR)."""
    n_coef = _k.N_COEF if model[0] == KIRCHHOFF else _s.N_COEF_SHEAR
    return view2(model, HEADER, n_mod, n_coef)


@njit(cache=True)
def node_count(model, n_mod, n_q):  # type: ignore[no-untyped-def]
    """How many leading entries of q are node positions [m]: all of them, or all but the shear and twist ones."""
    if model[0] == KIRCHHOFF:
        return n_q
    return n_q - 2 - n_mod * (2 * int(model[1]) + int(model[2]))


@njit(cache=True)
def first_array(model, n_mod, n_g, n_q):  # type: ignore[no-untyped-def]
    """The first array after coef: KIRCHHOFF basis (n_mod, n_g + 1, 2, n_q) or SHEARED d1 (n_mod, n_g + 1, 3, n_q)."""
    n_coef, n_rows = (_k.N_COEF, 2) if model[0] == KIRCHHOFF else (_s.N_COEF_SHEAR, 3)
    o0 = HEADER + n_mod * n_coef
    return view4(model, o0, n_mod, n_g + 1, n_rows, n_q)


@njit(cache=True)
def kirchhoff_arrays(model, n_mod, n_g, n_q):  # type: ignore[no-untyped-def]
    """Views (basis, weights, coef, mass, gravity) of a KIRCHHOFF model."""
    o1 = HEADER + n_mod * _k.N_COEF + n_mod * (n_g + 1) * 2 * n_q
    o2 = o1 + n_mod * n_g
    o3 = o2 + n_q * n_q
    return (first_array(model, n_mod, n_g, n_q), view2(model, o1, n_mod, n_g), coefficients(model, n_mod),
            view2(model, o2, n_q, n_q), model[o3:o3 + n_q])


@njit(cache=True)
def sheared_arrays(model, n_mod, n_g, n_q):  # type: ignore[no-untyped-def]
    """Views (d1, d2, d1_base, shear_basis, twist_basis, weights, coef, mass, gravity, tip_map) of a SHEARED model."""
    n_s = int(model[1])
    n_t = int(model[2])
    o1 = HEADER + n_mod * _s.N_COEF_SHEAR + n_mod * (n_g + 1) * 3 * n_q
    o2 = o1 + n_mod * (n_g + 1) * 3 * n_q
    o3 = o2 + n_mod * 3 * n_q
    o4 = o3 + n_mod * (n_g + 1) * 2 * (n_s + 1)
    o5 = o4 + n_mod * (n_g + 1) * 2 * n_t
    o6 = o5 + n_mod * n_g
    o7 = o6 + n_q * n_q
    o8 = o7 + n_q
    return (first_array(model, n_mod, n_g, n_q), view4(model, o1, n_mod, n_g + 1, 3, n_q),
            view3(model, o2, n_mod, 3, n_q), view4(model, o3, n_mod, n_g + 1, 2, n_s + 1),
            view4(model, o4, n_mod, n_g + 1, 2, n_t), view2(model, o5, n_mod, n_g), coefficients(model, n_mod),
            view2(model, o6, n_q, n_q), model[o7:o8], view2(model, o8, 3, n_q))


@register_jitable
def evaluate_kirchhoff(model, n_mod, n_g, q, v, loads, softening, law, want_matrices, m, f, c):  # type: ignore[no-untyped-def]
    """M (into m), Q (into f) and C (into c) of a KIRCHHOFF model; want_matrices as `_dynamics_kernels.eom`."""
    basis, weights, coef, mass, gravity = kirchhoff_arrays(model, n_mod, n_g, q.shape[0])
    # no gradients: empty views of f stand in for their outputs (without an allocation)
    return _k.eom(q, v, loads, basis, weights, coef, mass, gravity, softening, law, want_matrices, False,
                  m, f, c, view3(f, 0, 0, 0, 4), view4(f, 0, 0, 0, 7, 0))


@register_jitable
def evaluate_sheared(model, n_mod, n_g, q, v, loads, softening, law, want_matrices, m, f, c):  # type: ignore[no-untyped-def]
    """M, Q and C of a SHEARED model as `evaluate_kirchhoff` (m and c are written for MASS and MASS_AND_DAMPING)."""
    d1, d2, d1_base, sb, tb, weights, coef, mass, gravity, tip_map = sheared_arrays(model, n_mod, n_g, q.shape[0])
    return _s.eom(q, v, loads, d1, d2, d1_base, sb, tb, weights, coef, mass, gravity, tip_map, softening, law,
                  want_matrices != _k.FORCE_ONLY, m, f, c, view3(f, 0, 0, 0, 6), np.empty(11))


#: per kind: (its kernel, the kernel's one signature, what it is called in the cold-start line, how long it compiles)
_KERNELS: dict[int, tuple[Any, Any, str, str]] = {
    KIRCHHOFF: (_k.eom, _k.EOM_SIGNATURE, 'the positions-only dynamics', 'about 20-40 s on 2 cores'),
    SHEARED: (_s.eom, _s.EOM_SIGNATURE, 'the sheared dynamics', 'about 30-60 s on 2 cores'),
}


_prepared: set[int] = set()


def prepare_kernel(kind: int) -> None:
    """Compile the EOM kernel of `kind` (or load it from numba's cache) for its one signature, then freeze it.

    Call before compiling any entry point that calls it: they then link this one version.
    """
    if kind in _prepared:
        return
    kernel, signature, what, estimate = _KERNELS[kind]
    with _cache.compiling(what, estimate):
        kernel.compile(signature)  # a no-op if a caller compiled it for this signature first
    kernel.disable_compile()
    _prepared.add(kind)


@register_jitable
def forward_difference_stiffness(evaluate, model, n_mod, n_g, q, v, loads, softening, law, q_base, step, jac):  # type: ignore[no-untyped-def]
    """Forward-difference dQ/dq at (q, v) into `jac` (n_q, n_q) [N/m]; q_base = Q(q, v), step [m].

    evaluate: the kind's `evaluate_kirchhoff` or `evaluate_sheared`.
    """
    n_q = q.shape[0]
    q_work = q.copy()
    f = np.empty(n_q)
    scratch = np.empty((0, 0))
    for j in range(n_q):
        q_work[j] = q[j] + step
        status = evaluate(model, n_mod, n_g, q_work, v, loads, softening, law, _k.FORCE_ONLY, scratch, f, scratch)
        q_work[j] = q[j]
        if status != _k.OK:
            return status
        for i in range(n_q):
            jac[i, j] = (f[i] - q_base[i]) / step
    return _k.OK


@njit(cache=True)
def stiffness_kirchhoff(model, n_mod, n_g, q, v, loads, softening, law, q_base, step, jac):  # type: ignore[no-untyped-def]
    """`forward_difference_stiffness` of a KIRCHHOFF model."""
    return forward_difference_stiffness(evaluate_kirchhoff, model, n_mod, n_g, q, v, loads, softening,  # type: ignore[no-untyped-call]
                                        law, q_base, step, jac)


@njit(cache=True)
def stiffness_sheared(model, n_mod, n_g, q, v, loads, softening, law, q_base, step, jac):  # type: ignore[no-untyped-def]
    """`forward_difference_stiffness` of a SHEARED model."""
    return forward_difference_stiffness(evaluate_sheared, model, n_mod, n_g, q, v, loads, softening,  # type: ignore[no-untyped-call]
                                        law, q_base, step, jac)
