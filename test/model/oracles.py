"""Shared test oracles of the dynamics tests: perturbed states, energy histories and the energy-gradient check."""

import numpy as np


def near_state(system, rng, scale=3e-4, planar=False, extra_scale=None):
    """The straight arm plus noise of `scale` [m]; planar zeroes y.

    extra_scale (sheared model): replaces the noise of the shear and twist entries.
    """
    q = system.straight_q() + scale * rng.standard_normal(system.n_q)
    if planar:
        q[1::3] = 0.0
    if extra_scale is not None:
        q[system.series.n_q:] = extra_scale * rng.standard_normal(system.n_q - system.series.n_q)
    return q


def assert_forces_are_minus_energy_gradient(dyn, q, pressures, force, rtol):
    """Q(q, 0) = -dU/dq with U = elastic + pressure + gravity + tip-load potential (central differences)."""
    system = dyn.system
    zero = np.zeros(system.n_q)

    def potential(x):
        e = dyn.energy(pressures, force, q=x, v=zero)
        return e.elastic + e.pressure + e.gravity + e.load

    h = 1e-7
    grad = np.array([(potential(q + h * e) - potential(q - h * e)) / (2 * h) for e in np.eye(system.n_q)])
    force_q = system.evaluate(q, zero, system.loads(pressures, force)).force
    np.testing.assert_allclose(force_q, -grad, atol=rtol * np.max(np.abs(force_q)))


def energy_history(dyn, pressures, force, dt, n_steps, every=1):
    """Total and kinetic energy [J] at the start and after every `every` of n_steps steps of dt, loads held."""
    e = dyn.energy(pressures, force)
    totals, kinetic = [e.total], [e.kinetic]
    for i in range(n_steps):
        dyn.step(dt, pressures, force)
        if i % every == every - 1:
            e = dyn.energy(pressures, force)
            totals.append(e.total)
            kinetic.append(e.kinetic)
    return np.array(totals), np.array(kinetic)
