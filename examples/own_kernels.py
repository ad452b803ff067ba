"""Your own force model and control law in the fast simulator.

A force model or a control law is any object with the small protocol of
:mod:`ornithopter.protocols`. Give it a ``compiled_kernel()`` (a Numba
function with the documented signature and its packed parameters) and the
simulator fuses it with the dynamics, the aerodynamics and the reference into
one compiled right-hand side; without one it still works, evaluated from
Python (slower).

Here: a compiled linear damper on the tail joints added to the paper's
aerodynamics, flown with the built-in law (compiled) and with a NumPy version of
the same law (Python); both flights agree.

Run: ``python examples/own_kernels.py``
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ornithopter.protocols import FORCE_SIGNATURE, CompiledKernel
from ornithopter.scenario import default_scenario
from ornithopter.sim import Simulator, level_flight_state


@njit(FORCE_SIGNATURE, cache=True)
def tail_damper(t, p, v, x, params, W, Q, xdot):
    """Viscous damping params[0] [N m s/rad] on the joints listed (as floats) in params[1:]."""
    for k in range(1, params.size):
        j = int(params[k])
        Q[6 + j] -= params[0] * v[6 + j]


class TailDamper:
    """A force model: no states, a compiled kernel, and the same force from Python."""

    n_states = 0

    def __init__(self, damping, joints):
        self.params = np.array([damping, *joints], dtype=float)

    def initial_state(self, t, p, v):
        return np.zeros(0)

    def generalized_force(self, t, p, v, x=None):
        Q = np.zeros(v.size)
        for j in self.params[1:].astype(int):
            Q[6 + j] -= self.params[0] * v[6 + j]
        return Q, np.zeros(0)

    def compiled_kernel(self):
        return CompiledKernel(tail_damper, self.params)


class NumpyPFL:
    """Collocated partial feedback linearization written in NumPy (a Python control law)."""

    prescribed = False

    def __init__(self, kp=1e2, kd=2e1):
        self.kp, self.kd = kp, kd

    def torque(self, t, p, v, ref, M, h):
        a = ref[2] + self.kd * (ref[1] - v[6:]) + self.kp * (ref[0] - p[7:])
        ab = -np.linalg.solve(M[:6, :6], M[:6, 6:] @ a + h[:6])
        tau = np.zeros(v.size)
        tau[6:] = M[6:, :6] @ ab + M[6:, 6:] @ a + h[6:]
        return tau


def main() -> None:
    setup = default_scenario().setup({"wing.incidence": 0.2, "wing.twist_gain": 0.03})
    tail = [setup.vehicle.joint_index(j) for j in ("theta13", "theta23")]
    damper = TailDamper(0.01, tail)
    p0, v0 = level_flight_state(setup.model, airspeed=5.0, pitch=0.2, altitude=50.0)
    runs = {}
    for name, law in (("compiled", setup.controller), ("python", NumpyPFL())):
        sim = Simulator(setup.model, setup.reference, law, forces=[setup.aero, damper])
        print(f"{name:>8} law: right-hand side compiled = {sim.compiled}"
              + ("" if sim.compiled else f" ({sim.why_not_compiled})"))
        res = sim.run(sim.initial_state(p0, v0), (0.0, 0.5), output_dt=0.01, envelope=None)
        runs[name] = res
        print(f"{name:>8} law: {res.reason}, {res.nfev} evaluations in {res.wall_time:.3f} s")
    diff = np.abs(runs["compiled"].p - runs["python"].p).max()
    print(f"largest position-state difference between the two flights: {diff:.2e}")


if __name__ == "__main__":
    main()
