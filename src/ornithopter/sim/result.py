"""The result of a simulation: arrays, derived quantities, tables and files."""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._files import atomic_path, atomic_write_text
from ..layout import ETA, P_ETA, P_Z, POSITION, THETA, THETA_DOT, V_B, V_P, V_THETA, W_B
from ..rotations import euler_from_quat

__all__ = ["SimResult"]


@dataclass(frozen=True, eq=False)
class SimResult:
    """Time histories of a simulation on a uniform output grid (plus a final stop instant).

    Attributes
    ----------
    t : (N,) ndarray [s]
    p : (N, nq) ndarray
        Positions [r (m, K_I), η (unit), θ (rad)].
    v : (N, nv) ndarray
        Velocities [v (m/s, K_0), ω (rad/s, K_0), θ̇ (rad/s)].
    xf : (N, nf) ndarray
        Force-model (aerodynamic) states.
    xc : (N, n_law) ndarray
        The control law's own states (the adaptive law's estimates; none for most laws).
    work_joint : (N,) ndarray [J]
        Work done by the joint torques since the start.
    work_external : (N,) ndarray [J]
        Work done by the external (aerodynamic) forces since the start.
    vdot : (N, nv) ndarray
        Accelerations v̇ (NaN where not recorded).
    tau : (N, nv) ndarray
        Applied generalized forces (base rows zero; joint torques [N m] after).
    Q : (N, nv) ndarray
        External generalized force (right-hand side; aerodynamics).
    theta_ref, theta_dot_ref : (N, n) ndarray
        Joint reference.
    joint_names : tuple of str
    status : str
        ``completed``, ``ground_contact``, ``left_envelope_*``, ``stop_condition``,
        ``non_finite`` or ``failed``.
    reason : str
        Why the run ended, in words.
    wall_time : float [s]
        Integration wall time.
    nfev : int
        Right-hand-side evaluations.
    kinetic_energy, potential_energy : (N,) ndarray [J]
    """

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    xf: np.ndarray
    xc: np.ndarray
    work_joint: np.ndarray
    work_external: np.ndarray
    vdot: np.ndarray
    tau: np.ndarray
    Q: np.ndarray
    theta_ref: np.ndarray
    theta_dot_ref: np.ndarray
    joint_names: tuple[str, ...]
    status: str
    reason: str
    wall_time: float
    nfev: int
    kinetic_energy: np.ndarray
    potential_energy: np.ndarray
    meta: dict = field(default_factory=dict)

    @classmethod
    def from_states(cls, sim, t, Y, *, status, reason, wall_time, record=True, nfev=0) -> "SimResult":
        """Build a result from integrated states ``Y`` (N, n_states) of simulator ``sim``."""
        lay = sim.layout
        rec = sim.record(t, Y, full=record)
        XF = Y[:, lay.force].copy()
        P, V, vdot, tau, Q = rec["p"], rec["v"], rec["vdot"], rec["tau"], rec["Q"]
        th_ref, thd_ref = rec["ref"][:, 0].copy(), rec["ref"][:, 1].copy()
        T, Vp = rec["kinetic_energy"], rec["potential_energy"]
        model = sim.model
        return cls(t=t, p=P, v=V, xf=XF, xc=Y[:, lay.law].copy(), work_joint=Y[:, lay.work_joint].copy(), work_external=Y[:, lay.work_external].copy(),
                   vdot=vdot, tau=tau, Q=Q, theta_ref=th_ref, theta_dot_ref=thd_ref,
                   joint_names=tuple(model.vehicle.joint_names), status=status, reason=reason,
                   wall_time=float(wall_time), nfev=int(nfev), kinetic_energy=T, potential_energy=Vp)

    # ---------------------------------------------------------------- derived
    @property
    def completed(self) -> bool:
        """bool: the run reached its final time."""
        return self.status == "completed"

    @property
    def position(self) -> np.ndarray:
        """(N, 3) ndarray [m]: fuselage origin in K_I (north, east, down)."""
        return self.p[:, POSITION]

    @property
    def altitude(self) -> np.ndarray:
        """(N,) ndarray [m]: h = −z."""
        return -self.p[:, P_Z]

    @property
    def quaternion(self) -> np.ndarray:
        """(N, 4) ndarray: unit attitude quaternion (scalar first)."""
        return self.p[:, ETA]

    @property
    def euler(self) -> np.ndarray:
        """(N, 3) ndarray [rad]: 3-2-1 Euler angles [ψ, Θ, Φ]."""
        return euler_from_quat(self.quaternion)

    @property
    def theta(self) -> np.ndarray:
        """(N, n) ndarray [rad]: joint angles."""
        return self.p[:, THETA]

    @property
    def theta_dot(self) -> np.ndarray:
        """(N, n) ndarray [rad/s]: joint rates."""
        return self.v[:, THETA_DOT]

    @property
    def velocity_body(self) -> np.ndarray:
        """(N, 3) ndarray [m/s]: [u, v, w] of the fuselage origin in K_0."""
        return self.v[:, V_B]

    @property
    def rates_body(self) -> np.ndarray:
        """(N, 3) ndarray [rad/s]: [p, q, r]."""
        return self.v[:, W_B]

    @property
    def velocity_inertial(self) -> np.ndarray:
        """(N, 3) ndarray [m/s]: fuselage origin velocity in K_I."""
        from ..rotations import quat_to_matrix

        return np.einsum("nij,nj->ni", quat_to_matrix(self.quaternion), self.velocity_body)

    @property
    def acceleration_body(self) -> np.ndarray:
        """(N, 3) ndarray [m/s²]: inertial acceleration of the fuselage origin, in K_0 (v̇ + ω × v)."""
        return self.vdot[:, V_B] + np.cross(self.rates_body, self.velocity_body)

    @property
    def joint_torques(self) -> np.ndarray:
        """(N, n) ndarray [N m]: joint torques."""
        return self.tau[:, THETA_DOT]

    @property
    def joint_power(self) -> np.ndarray:
        """(N, n) ndarray [W]: mechanical power delivered by each joint (torque × rate)."""
        return self.joint_torques * self.theta_dot

    @property
    def total_energy(self) -> np.ndarray:
        """(N,) ndarray [J]: kinetic plus potential energy."""
        return self.kinetic_energy + self.potential_energy

    @property
    def tracking_error(self) -> np.ndarray:
        """(N, n) ndarray [rad]: θ − θ_d."""
        return self.theta - self.theta_ref

    @property
    def rate_tracking_error(self) -> np.ndarray:
        """(N, n) ndarray [rad/s]: θ̇ − θ̇_d."""
        return self.theta_dot - self.theta_dot_ref

    # ---------------------------------------------------------------- export
    def columns(self) -> dict[str, np.ndarray]:
        """Named 1-D columns of the trajectory (the CSV and DataFrame layout)."""
        eul = self.euler
        acc = self.acceleration_body
        cols: dict[str, np.ndarray] = {"t_s": self.t}
        for i, k in enumerate(("x_m", "y_m", "z_m")):
            cols[k] = self.position[:, i]
        cols["altitude_m"] = self.altitude
        for i in range(4):
            cols[f"eta{i}"] = self.p[:, P_ETA + i]
        cols["yaw_rad"], cols["pitch_rad"], cols["roll_rad"] = eul[:, 0], eul[:, 1], eul[:, 2]
        for i, k in enumerate(("u_m_s", "v_m_s", "w_m_s")):
            cols[k] = self.velocity_body[:, i]
        for i, k in enumerate(("p_rad_s", "q_rad_s", "r_rad_s")):
            cols[k] = self.v[:, V_P + i]
        for i, k in enumerate(("ax_b_m_s2", "ay_b_m_s2", "az_b_m_s2")):
            cols[k] = acc[:, i]
        for j, name in enumerate(self.joint_names):
            cols[f"{name}_rad"] = self.theta[:, j]
            cols[f"{name}_rate_rad_s"] = self.theta_dot[:, j]
            cols[f"{name}_ref_rad"] = self.theta_ref[:, j]
            cols[f"{name}_torque_Nm"] = self.joint_torques[:, j]
            cols[f"{name}_power_W"] = self.joint_power[:, j]
        labels = ("X", "Y", "Z", "L", "M", "N")
        for i, lab in enumerate(labels):
            cols[f"Q_{lab}"] = self.Q[:, i]
        for j, name in enumerate(self.joint_names):
            cols[f"Q_{name}"] = self.Q[:, V_THETA + j]
        cols["kinetic_energy_J"] = self.kinetic_energy
        cols["potential_energy_J"] = self.potential_energy
        cols["work_joint_J"] = self.work_joint
        cols["work_external_J"] = self.work_external
        for i in range(self.xf.shape[1]):
            cols[f"force_state_{i}"] = self.xf[:, i]
        return cols

    def to_pandas(self):
        """pandas.DataFrame of :meth:`columns`, indexed by time."""
        import pandas as pd

        df = pd.DataFrame(self.columns())
        return df.set_index("t_s")

    def to_xarray(self, *, vehicle=None, forces=None, scenario=None, wind_i=None, title=None):
        """The trajectory as a labelled :class:`xarray.Dataset` with CF-style attributes.

        One variable per quantity (units, long names, frames in the names),
        dimensions ``time``, ``axis``, ``quaternion_component``, ``joint``
        (and ``surface`` with a force model); ``time`` is a CF time coordinate
        (seconds from a nominal reference instant standing for t = 0); see
        :mod:`ornithopter.sim.dataset`. :meth:`to_netcdf` writes it as a CF-1.10
        file, which :func:`ornithopter.sim.dataset.read_netcdf` reads back.

        Parameters
        ----------
        vehicle : Vehicle, optional
            Stored as TOML text in the ``vehicle_toml`` attribute.
        forces : aerodynamic model, optional
            Adds the per-surface loads and the airspeed in the model's wind.
        scenario : Scenario or dict, optional
            Stored as JSON in the ``scenario_json`` attribute.
        wind_i : (3,) array_like [m/s], optional
            Constant wind in K_I for ``airspeed`` when no force model is given.
        title : str, optional
        """
        from .dataset import result_to_dataset

        return result_to_dataset(self, vehicle=vehicle, forces=forces, scenario=scenario, wind_i=wind_i,
                                 title=title)

    def to_netcdf(self, path, **metadata) -> Path:
        """Write :meth:`to_xarray` (same keyword arguments) as a netCDF-4 file at ``path``; returns the path.

        Written from :func:`~ornithopter.sim.dataset.trajectory_data` with netCDF4 directly: the file
        :func:`~ornithopter.sim.dataset.write_netcdf` writes from the xarray dataset, without importing xarray.
        """
        from .dataset import trajectory_data, write_netcdf

        return write_netcdf(trajectory_data(self, **metadata), path)

    def save(self, folder, *, stem: str = "trajectory") -> dict[str, Path]:
        """Write ``<stem>.csv`` and ``<stem>.npz`` into ``folder`` (atomically).

        Returns
        -------
        dict mapping "csv" and "npz" to the written paths.
        """
        folder = Path(folder)
        cols = self.columns()
        names = list(cols)
        data = np.column_stack([cols[k] for k in names])
        buf = io.StringIO()
        np.savetxt(buf, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
        csv_path = folder / f"{stem}.csv"
        atomic_write_text(csv_path, buf.getvalue())
        npz_path = folder / f"{stem}.npz"
        with atomic_path(npz_path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, t=self.t, p=self.p, v=self.v, xf=self.xf, vdot=self.vdot, tau=self.tau,
                                    Q=self.Q, theta_ref=self.theta_ref, theta_dot_ref=self.theta_dot_ref,
                                    work_joint=self.work_joint, work_external=self.work_external,
                                    kinetic_energy=self.kinetic_energy, potential_energy=self.potential_energy,
                                    joint_names=np.array(self.joint_names), status=np.array(self.status),
                                    reason=np.array(self.reason))
        return {"csv": csv_path, "npz": npz_path}

    def cycle_window(self, period: float, cycles: int = 2) -> np.ndarray:
        """Boolean mask of the samples in the last ``cycles`` complete periods of the run.

        Periods are counted from the first sample, so the window is
        ``[(k − cycles) T, k T]`` with k the number of complete periods; when the
        output spacing divides the period, both ends are output samples. A run
        shorter than ``cycles`` periods gives its complete periods (or all
        samples when it has none).
        """
        t0 = self.t[0]
        k = int(np.floor((self.t[-1] - t0) / period + 1e-9))
        if k == 0:
            return np.ones(self.t.size, dtype=bool)
        start = t0 + max(k - cycles, 0) * period
        end = t0 + k * period
        tol = 1e-9 * max(1.0, period)
        return (self.t >= start - tol) & (self.t <= end + tol)
