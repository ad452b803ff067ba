"""Conservation laws over 10 s of free motion (nothing does work)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ornithopter.dynamics import Model
from ornithopter.rotations import quat_from_euler
from ornithopter.vehicle import slow_hawk
from ornithopter.vehicle.random import random_vehicle


def _integrate(model, p0, v0, t_end=10.0):
    nq = model.nq
    zeros = np.zeros(model.nv)

    def rhs(t, x):
        p, v = x[:nq], x[nq:]
        return np.concatenate([model.position_derivative(p, v), model.forward_dynamics(p, v, zeros)])

    sol = solve_ivp(rhs, (0.0, t_end), np.concatenate([p0, v0]), method="DOP853",
                    rtol=1e-12, atol=1e-12, t_eval=np.linspace(0.0, t_end, 21))
    assert sol.success, sol.message
    return sol


def _flapping_state(model, rng):
    p = np.concatenate([[0.0, 0.0, -10.0], quat_from_euler(0.3, 0.2, -0.1), rng.uniform(-0.3, 0.3, model.n)])
    v = np.concatenate([[5.0, 0.2, -0.3], [0.5, -0.8, 0.3], rng.uniform(-8.0, 8.0, model.n)])
    return p, v


def test_free_tumbling_conserves_energy_and_momentum():
    model = Model(slow_hawk(), gravity=0.0)
    rng = np.random.default_rng(0)
    p0, v0 = _flapping_state(model, rng)
    v0[6:8] = 2 * np.pi * 4.7 * 0.5  # both wings flapping up at mid-stroke rate
    sol = _integrate(model, p0, v0)
    nq = model.nq
    T, P, L = [], [], []
    for x in sol.y.T:
        p, v = model.normalize(x[:nq]), x[nq:]
        T.append(model.kinetic_energy(p, v))
        P.append(model.linear_momentum(p, v))
        L.append(model.angular_momentum(p, v))
    T, P, L = np.array(T), np.array(P), np.array(L)
    assert np.abs(T - T[0]).max() < 1e-8 * T[0]
    assert np.abs(P - P[0]).max() < 1e-8 * np.linalg.norm(P[0])
    assert np.abs(L - L[0]).max() < 1e-8 * np.linalg.norm(L[0])
    # the motion is not trivial: the joints swing and the body tumbles
    assert np.ptp(sol.y[7], axis=0) > 0.5
    assert np.abs(sol.y[nq + 3:nq + 6]).max() > 0.5


def test_total_energy_conserved_with_gravity():
    model = Model(random_vehicle(41, 5))
    rng = np.random.default_rng(1)
    p0, v0 = _flapping_state(model, rng)
    sol = _integrate(model, p0, v0)
    nq = model.nq
    E, T, Pxy = [], [], []
    for x in sol.y.T:
        p, v = model.normalize(x[:nq]), x[nq:]
        E.append(model.total_energy(p, v))
        T.append(model.kinetic_energy(p, v))
        Pxy.append(model.linear_momentum(p, v)[:2])
    E, T, Pxy = np.array(E), np.array(T), np.array(Pxy)
    assert np.abs(E - E[0]).max() < 1e-8 * T.max()
    # it falls: kinetic energy grows by far more than the tolerance
    assert T[-1] - T[0] > 100.0
    # horizontal momentum is conserved (gravity is vertical)
    assert np.abs(Pxy - Pxy[0]).max() < 1e-8 * np.abs(Pxy[0]).max()
    # vertical momentum grows at m g
    m = model.vehicle.total_mass
    Pz = [model.linear_momentum(model.normalize(x[:nq]), x[nq:])[2] for x in sol.y.T]
    assert Pz[-1] - Pz[0] == pytest.approx(m * model.gravity * 10.0, rel=1e-8)
