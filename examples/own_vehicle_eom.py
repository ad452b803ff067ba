"""Equations of motion M(p) v' + C(p, v) v + E(p) = tau of your own vehicle, in five lines.

Builds a three-body flapper from a TOML description (a fuselage and two wings),
evaluates M, C and E at a flapping state and checks two properties of them:
M is symmetric positive definite, and the Coriolis factorization makes
M_dot - 2 C skew-symmetric.

Run: ``python examples/own_vehicle_eom.py``
"""

import numpy as np

from ornithopter import loads_vehicle
from ornithopter.dynamics import Model

VEHICLE = """
[vehicle]
name = "simple_flapper"
[bodies.fuselage]
mass = 0.30
com = [0.0, 0.0, 0.0]
inertia = [[2.0e-4, 0.0, 0.0], [0.0, 1.5e-3, 0.0], [0.0, 0.0, 1.5e-3]]
[bodies.right_wing]
parent = "fuselage"
mass = 0.05
com = [-0.05, 0.20, 0.0]
inertia = [[7.0e-4, 0.0, 0.0], [0.0, 1.0e-4, 0.0], [0.0, 0.0, 8.0e-4]]
joint = { name = "right_flap", axis = [-1.0, 0.0, 0.0], origin = [0.03, 0.01, -0.02] }
[bodies.left_wing]
parent = "fuselage"
mass = 0.05
com = [-0.05, -0.20, 0.0]
inertia = [[7.0e-4, 0.0, 0.0], [0.0, 1.0e-4, 0.0], [0.0, 0.0, 8.0e-4]]
joint = { name = "left_flap", axis = [1.0, 0.0, 0.0], origin = [0.03, -0.01, -0.02] }
"""

# the five lines
model = Model(loads_vehicle(VEHICLE))                               # or Model(load_vehicle("file.toml"))
p = np.r_[0.0, 0.0, -10.0, 1.0, 0.0, 0.0, 0.0, 0.3, 0.3]            # r (NED), quaternion (scalar first), theta
v = np.r_[5.0, 0.0, 0.5, 0.0, 0.2, 0.0, 4.0, 4.0]                   # v, omega (body frame), theta_dot
M, C, E = model.mass_matrix(p), model.coriolis_matrix(p, v), model.generalized_gravity(p)
vdot = model.forward_dynamics(p, v, tau=np.r_[np.zeros(6), 0.1, 0.1])  # 0.1 N m on each wing joint

np.set_printoptions(precision=4, suppress=True, linewidth=120)
print(f"{model.nv} velocity states; M =\n{M}")
print(f"E = {E}\nC v = {C @ v}\nvdot = {vdot}")
print(f"M symmetric: {np.allclose(M, M.T)}, smallest eigenvalue {np.linalg.eigvalsh(M).min():.3e} > 0")

# M_dot along the motion by a central difference of M(theta(t)), theta_dot = v[6:]
h = 1e-6
pd = model.position_derivative(p, v)
Mdot = (model.mass_matrix(p + h * pd) - model.mass_matrix(p - h * pd)) / (2 * h)
N = Mdot - 2 * C
print(f"|M_dot - 2C + (M_dot - 2C)^T| / |M_dot| = {np.abs(N + N.T).max() / np.abs(Mdot).max():.1e} (skew-symmetric)")
