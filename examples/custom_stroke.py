"""A user-defined wing stroke: a smooth spin-up, tracked by partial feedback linearization.

The wings start at rest at the stroke bias and their amplitude ramps up over
the first ``RAMP`` seconds (a smoothstep), then they flap at 4.7 Hz; the tail
is held at the paper's -0.3491 rad. The stroke is a :class:`JointReference`
with a user function supplying the angle and its first two derivatives.

1. Without aerodynamics and without gravity: the vehicle centre of mass stays
   where it was (no external force) while the fuselage bobs and pitches.
2. With the quasi-steady aerodynamics and gravity, from 5 m/s level flight:
   the same stroke now makes lift and thrust; the joint torques and the
   flapping power are outputs.

Run: ``python examples/custom_stroke.py``
"""

import numpy as np

from ornithopter import slow_hawk
from ornithopter.aero import QuasiSteady
from ornithopter.control import JointReference, PartialFeedbackLinearization
from ornithopter.dynamics import Model
from ornithopter.sim import Simulator, level_flight_state

vehicle = slow_hawk()
A, BIAS, F, RAMP = 0.6, 0.3, 4.7, 0.4        # rad, rad, Hz, s
W = 2 * np.pi * F


def spin_up(t):
    """Wing angle above the bias, s(t) A sin(W t), with its first two time derivatives."""
    x = min(t / RAMP, 1.0)
    s, ds, dds = (3 * x**2 - 2 * x**3, 6 * x * (1 - x) / RAMP, (6 - 12 * x) / RAMP**2) if x < 1 else (1.0, 0.0, 0.0)
    sn, cs = np.sin(W * t), np.cos(W * t)
    return (s * A * sn,
            ds * A * sn + s * A * W * cs,
            dds * A * sn + 2 * ds * A * W * cs - s * A * W**2 * sn)


n = vehicle.n_joints
tail = vehicle.joint_index("theta13")
bias = np.zeros(n)
bias[[vehicle.joint_index(j) for j in vehicle.stroke.joints]] = BIAS
bias[tail] = -0.3491
reference = JointReference(amplitude=np.zeros(n), frequency=np.zeros(n), bias=bias, phase=np.zeros(n),
                           functions={vehicle.joint_index(j): spin_up for j in vehicle.stroke.joints},
                           joint_names=vehicle.joint_names)
controller = PartialFeedbackLinearization()   # kp = 100 1/s^2, kd = 20 1/s: exact tracking, drift correction

# 1. no aerodynamics, no gravity: momentum is conserved, the centre of mass must not move
model = Model(vehicle, gravity=0.0)
sim = Simulator(model, reference, controller)
p0, v0 = level_flight_state(model, airspeed=0.0, altitude=50.0, theta=reference(0.0)[0])
res = sim.run(sim.initial_state(p0, v0), (0.0, 1.0), output_dt=0.005, envelope=None)
com = np.array([model.center_of_mass(p) for p in res.p])
print("1. vacuum, no gravity, 1 s:")
print(f"   centre of mass moved at most {np.abs(com - com[0]).max():.1e} m; fuselage moved "
      f"{np.abs(res.position - res.position[0]).max():.3f} m and pitched {np.ptp(res.euler[:, 1]):.3f} rad")
print(f"   wing tracking error {np.abs(res.tracking_error[:, 0]).max():.1e} rad; peak wing torque "
      f"{np.abs(res.joint_torques[:, 0]).max():.3f} N m")

# 2. quasi-steady aerodynamics and gravity, from 5 m/s level flight
model = Model(vehicle)
aero = QuasiSteady(vehicle, n_strips=10)
sim = Simulator(model, reference, controller, forces=aero)
p0, v0 = level_flight_state(model, airspeed=5.0, pitch=0.1, altitude=50.0, theta=reference(0.0)[0])
res = sim.run(sim.initial_state(p0, v0), (0.0, 1.0), output_dt=0.005)
late = res.t >= RAMP
print(f"2. quasi-steady aerodynamics, 1 s ({res.reason}):")
print(f"   altitude {res.altitude[0]:.2f} -> {res.altitude[-1]:.2f} m, u {res.v[0, 0]:.2f} -> {res.v[-1, 0]:.2f} m/s")
print(f"   mean aerodynamic force on the body after spin-up: X {res.Q[late, 0].mean():+.3f} N, "
      f"Z {res.Q[late, 2].mean():+.3f} N (weight {vehicle.total_mass * 9.80665:.3f} N)")
print(f"   mean flapping power per wing {res.joint_power[late, 0].mean():.2f} W, "
      f"peak wing torque {np.abs(res.joint_torques[:, 0]).max():.3f} N m")
energy = res.total_energy - res.total_energy[0]
work = res.work_joint + res.work_external
print(f"   power balance: |dE - joint work - aero work| = {np.abs(energy - work).max():.1e} J "
      f"(of {np.abs(energy).max():.2f} J)")
