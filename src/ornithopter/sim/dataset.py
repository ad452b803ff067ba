"""A simulation result as a labelled :class:`xarray.Dataset` with CF-style metadata, and as netCDF.

The dataset is what ``SimResult.to_xarray`` returns and what ``trajectory.nc``
holds: one variable per physical quantity, each with ``units`` and
``long_name`` attributes, the frame in the long name, and dimensions named after
what they index:

============================  =====================================================
dimension                     coordinate values
============================  =====================================================
``time``                      output instants [s] of the simulation clock (CF time)
``axis``                      ``x``, ``y``, ``z`` (the frame is in the variable)
``quaternion_component``      ``eta0`` (scalar), ``eta1``, ``eta2``, ``eta3``
``joint``                     the joint-angle names, in state order
``surface``                   the lifting-surface names (with a force model)
``force_state``               0 … nf − 1, the force model's own states
============================  =====================================================

Global attributes carry the run's status, the package version, the frame
conventions, the vehicle as TOML text (``vehicle_toml``, when the vehicle is
given) and the scenario as JSON (``scenario_json``, when given), so a run
folder's ``trajectory.nc`` alone is enough to redraw the flight
(``ornithopter animate``).

The file is CF-1.10 (it passes the IOOS ``compliance-checker``): ``time`` is a
CF time coordinate in :data:`TIME_UNITS` (a simulated flight has no calendar
date: the nominal reference instant 1970-01-01 00:00:00 stands for the zero of
the simulation clock, so a value is the simulation time in seconds), has
``standard_name = "time"`` and no ``_FillValue``; the angles, altitude and
airspeed carry their CF standard names; and the string labels of the
dimensions ``axis``, ``quaternion_component``, ``joint`` and ``surface``, which
CF does not allow as coordinate variables (those must be numeric and
monotonic), are written as label variables ``<dimension>_label`` (auxiliary
coordinates). :func:`read_netcdf` reads such a file back into the labelled
layout of :func:`result_to_dataset`; plain ``xarray.open_dataset`` also reads
it (every variable under its own name and dimensions, the labels under
``<dimension>_label``, time decoded as datetimes from the nominal reference
unless ``decode_times=False``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._files import atomic_path
from ..layout import THETA_DOT, V_B, W_B
from ..results import to_json
from ..rotations import quat_to_matrix

__all__ = ["TrajectoryData", "TrajectoryVariable", "trajectory_data", "result_to_dataset", "write_netcdf", "read_netcdf"]

#: Units of the ``time`` coordinate: CF time, seconds from a nominal reference instant standing for t = 0.
TIME_UNITS = "seconds since 1970-01-01 00:00:00"

#: The dimensions labelled by strings: in a file, their labels are the variables ``<dimension>_label``.
_LABELLED_DIMS = ("axis", "quaternion_component", "joint", "surface")

#: The frame conventions written into every dataset (attribute ``frames``).
CONVENTIONS_NOTE = (
    "Inertial frame K_I: flat Earth, North-East-Down (x north, y east, z down), gravity along +z. "
    "Fuselage frame K_0: origin at the fuselage reference point (the state's velocity point), "
    "x forward, y right (starboard), z down. Attitude quaternion [eta0, eta1, eta2, eta3], scalar first, "
    "rotating K_0 vectors into K_I. Euler angles 3-2-1 (yaw, pitch, roll). See docs/conventions.md."
)


def surface_load_history(result, forces) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]:
    """Aerodynamic force and moment of every lifting surface at every output sample.

    Parameters
    ----------
    result : SimResult
    forces : aerodynamic model
        Anything with ``evaluate(t, p, v, x)`` returning an
        :class:`~ornithopter.aero.AeroResult` (the models of :mod:`ornithopter.aero`).

    Returns
    -------
    names : tuple of str
        Surface names.
    force_0 : (N, S, 3) ndarray [N]
        Resultant force of each surface, in the fuselage frame K_0.
    moment_0 : (N, S, 3) ndarray [N m]
        Resultant moment about the K_0 origin, in K_0.
    point_0 : (N, S, 3) ndarray [m]
        Where to draw the force: the mean of the surface's strip quarter-chord
        points weighted by the strip force magnitudes (the plain mean when
        the surface carries no force), in K_0.
    """
    N = result.t.size
    names: tuple[str, ...] | None = None
    slices = ()
    f0 = m0 = x0 = None
    for k in range(N):
        xk = result.xf[k] if result.xf.shape[1] else None
        out = forces.evaluate(float(result.t[k]), result.p[k], result.v[k], xk)
        if names is None:
            strips = out.strips
            names, slices = tuple(strips.surface_names), tuple(strips.slices)
            f0, m0, x0 = (np.empty((N,) + np.shape(a)) for a in (out.force_0, out.moment_0, out.position_0))
        f0[k], m0[k], x0[k] = out.force_0, out.moment_0, out.position_0
    if names is None:
        return (), np.zeros((N, 0, 3)), np.zeros((N, 0, 3)), np.zeros((N, 0, 3))
    S = len(names)
    F, M, P = np.zeros((N, S, 3)), np.zeros((N, S, 3)), np.zeros((N, S, 3))
    mag = np.linalg.norm(f0, axis=2)
    for s, sl in enumerate(slices):
        F[:, s] = f0[:, sl].sum(axis=1)
        M[:, s] = m0[:, sl].sum(axis=1)
        w = mag[:, sl]
        pts = x0[:, sl]
        wsum = w.sum(axis=1)
        loaded = wsum > 0
        P[:, s] = pts.mean(axis=1)
        P[loaded, s] = (w[loaded, None, :] @ pts[loaded])[:, 0] / wsum[loaded, None]   # force-weighted mean
    return names, F, M, P


def _version() -> str:
    from .._version import __version__

    return __version__


class TrajectoryVariable:
    """One variable of a :class:`TrajectoryData`: its dimensions, values and attributes.

    Parameters
    ----------
    dims : tuple of str
        Dimension names, one per axis of ``values``.
    values : ndarray
        The values (float [units of ``attrs["units"]``], integer or string labels).
    attrs : dict
        ``units``, ``long_name`` and the other attributes, in the order they are written.
    """

    __slots__ = ("dims", "values", "attrs")

    def __init__(self, dims, values, attrs):
        self.dims = tuple(dims)
        self.values = values
        self.attrs = attrs


class TrajectoryData:
    """The variables of a trajectory dataset without :mod:`xarray`: what :func:`write_netcdf` and the 3-D view read.

    The same variables, dimensions and attributes as the :class:`xarray.Dataset`
    of :func:`result_to_dataset` (the module docstring gives the layout), held as
    plain arrays: ``data["position"].values`` is the (N, 3) array [m],
    ``data.attrs`` the global attributes, ``data.sizes["time"]`` the number of
    samples, ``"surface_force" in data`` whether the loads are there.
    :meth:`to_xarray` gives the labelled dataset.

    Parameters
    ----------
    data_vars : dict of str to TrajectoryVariable
        The data variables, in order.
    coords : dict of str to TrajectoryVariable
        The coordinates (one per dimension), in order.
    attrs : dict
        Global attributes, in order.
    """

    def __init__(self, data_vars: dict, coords: dict, attrs: dict):
        self.data_vars = dict(data_vars)
        self.coords = dict(coords)
        self.attrs = dict(attrs)

    @property
    def variables(self) -> dict:
        """Every variable by name: the data variables, then the coordinates."""
        return {**self.data_vars, **self.coords}

    @property
    def sizes(self) -> dict[str, int]:
        """Length of each dimension, by name, in the order the variables first use them."""
        out: dict[str, int] = {}
        for var in self.variables.values():
            for dim, n in zip(var.dims, np.shape(var.values)):
                out.setdefault(dim, int(n))
        return out

    def __contains__(self, name) -> bool:
        return name in self.data_vars or name in self.coords

    def __getitem__(self, name: str) -> TrajectoryVariable:
        if name in self.data_vars:
            return self.data_vars[name]
        if name in self.coords:
            return self.coords[name]
        raise KeyError(name)

    def __iter__(self):
        return iter(self.data_vars)

    def to_xarray(self):
        """The labelled :class:`xarray.Dataset` of these variables (what :func:`result_to_dataset` returns)."""
        import xarray as xr

        def tup(var):
            return (var.dims, var.values, dict(var.attrs))

        return xr.Dataset(data_vars={k: tup(v) for k, v in self.data_vars.items()},
                          coords={k: tup(v) for k, v in self.coords.items()}, attrs=dict(self.attrs))


def result_to_dataset(result, *, vehicle=None, forces=None, scenario=None, wind_i=None, title: str | None = None):
    """Build the :class:`xarray.Dataset` of a simulation result (see the module docstring for the layout).

    The same as ``trajectory_data(...).to_xarray()`` (:func:`trajectory_data`).

    Parameters
    ----------
    result : SimResult
    vehicle, forces, scenario, wind_i, title
        As :func:`trajectory_data`.

    Returns
    -------
    xarray.Dataset
    """
    return trajectory_data(result, vehicle=vehicle, forces=forces, scenario=scenario, wind_i=wind_i,
                           title=title).to_xarray()


def trajectory_data(result, *, vehicle=None, forces=None, scenario=None, wind_i=None,
                    title: str | None = None) -> TrajectoryData:
    """The variables of a simulation result's trajectory dataset, without :mod:`xarray` (:class:`TrajectoryData`).

    Parameters
    ----------
    result : SimResult
    vehicle : Vehicle, optional
        Stored as TOML text in the ``vehicle_toml`` attribute (what
        ``ornithopter animate`` draws).
    forces : aerodynamic model, optional
        The force model of the run: adds the per-surface loads
        (``surface_force``, ``surface_moment``, ``surface_force_point``) and
        the airspeed seen by the model's environment (wind and gusts).
    scenario : Scenario or dict, optional
        Stored as JSON in the ``scenario_json`` attribute (a Scenario is
        stored through its ``to_dict()``).
    wind_i : (3,) array_like [m/s], optional
        Constant wind in K_I for the ``airspeed`` variable when no force model
        is given (default: still air).
    title : str, optional
        The ``title`` attribute (default: built from the vehicle and scenario names).

    Returns
    -------
    TrajectoryData
        :meth:`TrajectoryData.to_xarray` gives the :class:`xarray.Dataset`.
    """
    t = np.asarray(result.t, dtype=float)
    N = t.size
    joints = list(result.joint_names)
    R = quat_to_matrix(result.quaternion) if N else np.zeros((0, 3, 3))
    v_b = result.velocity_body
    r_i = result.position
    # airspeed: velocity of the fuselage origin relative to the air, in K_0
    if forces is not None and getattr(forces, "environment", None) is not None:
        env = forces.environment
        if not N:
            wind = np.zeros((0, 3))
        elif getattr(env, "has_gust", True):   # a gust or wind field: sample by sample, at each time and point
            wind = np.array([env.wind_at(float(t[k]), r_i[k:k + 1])[0] for k in range(N)])
        else:   # the constant wind: what wind_at gives at every sample
            wind = np.broadcast_to(env.wind_at(float(t[0]), r_i[:1])[0], (N, 3))
    else:
        w = np.zeros(3) if wind_i is None else np.asarray(wind_i, dtype=float)
        if w.shape != (3,) or not np.all(np.isfinite(w)):
            raise ValueError(f"wind_i must be 3 finite numbers [m/s], got {wind_i!r}")
        wind = np.broadcast_to(w, (N, 3))
    v_air_b = v_b - np.einsum("nji,nj->ni", R, wind)
    airspeed = np.linalg.norm(v_air_b, axis=1)
    eul = result.euler

    def var(dims, data, units, long_name, **extra):
        attrs = {"units": units, "long_name": long_name}
        attrs.update(extra)
        return TrajectoryVariable(dims, np.asarray(data, dtype=float), attrs)

    def coord(dim, values, attrs):
        return TrajectoryVariable((dim,), values, attrs)

    data_vars = {
        "position": var(("time", "axis"), r_i, "m", "position of the fuselage origin in the inertial frame K_I (NED)"),
        "altitude": var(("time",), result.altitude, "m", "altitude of the fuselage origin (h = -z)",
                        standard_name="altitude", positive="up"),
        "attitude_quaternion": var(("time", "quaternion_component"), result.quaternion, "1",
                                   "unit attitude quaternion rotating K_0 vectors into K_I (scalar first)"),
        "yaw": var(("time",), eul[:, 0], "rad", "yaw angle psi (3-2-1 Euler sequence, nose right positive)",
                   standard_name="platform_yaw_fore_starboard"),
        "pitch": var(("time",), eul[:, 1], "rad", "pitch angle Theta (3-2-1 Euler sequence, nose up positive)",
                     standard_name="platform_pitch_fore_up"),
        "roll": var(("time",), eul[:, 2], "rad", "roll angle Phi (3-2-1 Euler sequence, right wing down positive)",
                    standard_name="platform_roll_starboard_down"),
        "velocity_body": var(("time", "axis"), v_b, "m s-1",
                             "inertial velocity of the fuselage origin, in the fuselage frame K_0 (u, v, w)"),
        "velocity_inertial": var(("time", "axis"), np.einsum("nij,nj->ni", R, v_b), "m s-1",
                                 "inertial velocity of the fuselage origin, in K_I (north, east, down)"),
        "angular_velocity_body": var(("time", "axis"), result.rates_body, "rad s-1",
                                     "angular velocity of the fuselage, in K_0 (p, q, r)"),
        "acceleration_body": var(("time", "axis"), result.acceleration_body, "m s-2",
                                 "inertial acceleration of the fuselage origin, in K_0"),
        "airspeed": var(("time",), airspeed, "m s-1",
                        "speed of the fuselage origin relative to the air (wind of the run's environment)",
                        standard_name="platform_speed_wrt_air"),
        "joint_angle": var(("time", "joint"), result.theta, "rad", "joint angle"),
        "joint_rate": var(("time", "joint"), result.theta_dot, "rad s-1", "joint angular rate"),
        "joint_acceleration": var(("time", "joint"), result.vdot[:, THETA_DOT], "rad s-2", "joint angular acceleration"),
        "joint_angle_reference": var(("time", "joint"), result.theta_ref, "rad", "commanded joint angle"),
        "joint_rate_reference": var(("time", "joint"), result.theta_dot_ref, "rad s-1", "commanded joint rate"),
        "joint_torque": var(("time", "joint"), result.joint_torques, "N m", "applied joint torque"),
        "joint_power": var(("time", "joint"), result.joint_power, "W",
                           "mechanical power delivered by the joint actuator (torque times rate)"),
        "external_force_body": var(("time", "axis"), result.Q[:, V_B], "N",
                                   "resultant external (aerodynamic) force, in K_0"),
        "external_moment_body": var(("time", "axis"), result.Q[:, W_B], "N m",
                                    "resultant external (aerodynamic) moment about the K_0 origin, in K_0"),
        "external_joint_torque": var(("time", "joint"), result.Q[:, THETA_DOT], "N m",
                                     "generalized external (aerodynamic) force on each joint"),
        "kinetic_energy": var(("time",), result.kinetic_energy, "J", "kinetic energy of the vehicle"),
        "potential_energy": var(("time",), result.potential_energy, "J", "gravitational potential energy"),
        "work_joint": var(("time",), result.work_joint, "J", "work done by the joint torques since the start"),
        "work_external": var(("time",), result.work_external, "J",
                             "work done by the external (aerodynamic) forces since the start"),
        "force_model_state": var(("time", "force_state"), result.xf, "1",
                                 "states of the force model (e.g. Wagner lag states)"),
    }
    coords = {
        # CF time: the nominal reference instant of TIME_UNITS is the zero of the simulation clock
        "time": coord("time", t, {"units": TIME_UNITS, "standard_name": "time", "axis": "T", "calendar": "standard",
                                  "long_name": "simulation time (seconds from the zero of the simulation clock)"}),
        "axis": coord("axis", np.array(["x", "y", "z"]), {"long_name": "vector component (frame named by the variable)"}),
        "quaternion_component": coord("quaternion_component", np.array(["eta0", "eta1", "eta2", "eta3"]),
                                      {"long_name": "quaternion component, eta0 the scalar part"}),
        "joint": coord("joint", np.array(joints, dtype=str), {"long_name": "joint-angle name, in state order"}),
        "force_state": coord("force_state", np.arange(result.xf.shape[1]), {"long_name": "force-model state index"}),
    }
    if forces is not None and hasattr(forces, "evaluate"):
        names, F, M, P = surface_load_history(result, forces)
        coords["surface"] = coord("surface", np.array(names, dtype=str), {"long_name": "lifting-surface name"})
        data_vars["surface_force"] = var(("time", "surface", "axis"), F, "N",
                                         "aerodynamic force of each lifting surface, in K_0")
        data_vars["surface_moment"] = var(("time", "surface", "axis"), M, "N m",
                                          "aerodynamic moment of each lifting surface about the K_0 origin, in K_0")
        data_vars["surface_force_point"] = var(
            ("time", "surface", "axis"), P, "m",
            "point where the surface force is drawn (strip quarter-chord points weighted by strip force), in K_0")
    sc_dict = None
    if scenario is not None:
        sc_dict = scenario.to_dict() if hasattr(scenario, "to_dict") else dict(scenario)
    vname = getattr(vehicle, "name", None)
    sname = sc_dict.get("name") if sc_dict else None
    attrs = {
        "Conventions": "CF-1.10",
        "title": title or " - ".join(x for x in ("ornithopter flight", vname, sname) if x),
        "source": f"ornithopter {_version()}",
        "frames": CONVENTIONS_NOTE,
        "status": str(result.status),
        "reason": str(result.reason),
        "wall_time_s": float(result.wall_time),
        "rhs_evaluations": int(result.nfev),
        "joint_names": " ".join(joints),
    }
    if vehicle is not None:
        from ..vehicle.io import dumps_vehicle

        attrs["vehicle_name"] = vehicle.name
        attrs["vehicle_toml"] = dumps_vehicle(vehicle)
    if sc_dict is not None:
        attrs["scenario_json"] = to_json(sc_dict, sort_keys=True, default=str)
    if forces is not None:
        attrs["force_model"] = type(forces).__name__
    return TrajectoryData(data_vars, coords, attrs)


def _to_cf(dataset, history: str):
    """``dataset`` in the layout of the file: string dimension coordinates as label variables, ``history`` added."""
    ds = dataset.copy()
    for dim in _LABELLED_DIMS:
        if dim in ds.coords and ds[dim].dims == (dim,):
            labels = ds[dim]
            ds = ds.drop_vars(dim).assign_coords(
                {f"{dim}_label": ((dim,), np.asarray(labels.values, dtype=str), dict(labels.attrs))})
    previous = ds.attrs.get("history")
    ds.attrs["history"] = f"{previous}\n{history}" if previous else history
    return ds


def write_netcdf(dataset, path) -> Path:
    """Write ``dataset`` as a CF-1.10 netCDF-4 file at ``path`` (atomically, compressed); returns the path.

    The string labels of the dimensions become label variables
    ``<dimension>_label``, coordinates get no ``_FillValue``, and a line
    (UTC time, package version) is appended to the ``history`` attribute; see
    the module docstring and :func:`read_netcdf`. A :class:`TrajectoryData` is
    written with :mod:`netCDF4` directly (no :mod:`xarray` import), into the
    same file as its :meth:`~TrajectoryData.to_xarray` dataset would give:
    the same variables, dimensions, attributes, compression and chunks.

    Parameters
    ----------
    dataset : xarray.Dataset or TrajectoryData
        In the layout of :func:`result_to_dataset`.
    path : str or PathLike
    """
    from datetime import datetime, timezone

    path = Path(path)
    now = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    history = f"{now} ornithopter {_version()}: trajectory written (ornithopter.sim.dataset.write_netcdf)"
    with atomic_path(path) as tmp:
        if isinstance(dataset, TrajectoryData):
            _write_netcdf4(dataset, tmp, history)
        else:
            ds = _to_cf(dataset, history)
            encoding = {name: {"zlib": True, "complevel": 4} for name, da in ds.data_vars.items() if da.dtype.kind == "f"}
            for name in ds.coords:
                encoding[name] = {"_FillValue": None}
            ds.to_netcdf(tmp, format="NETCDF4", engine="netcdf4", encoding=encoding)
    return path


def _write_netcdf4(data: TrajectoryData, path, history: str) -> None:
    """Write ``data`` at ``path`` with :mod:`netCDF4`, as :func:`write_netcdf` writes its xarray dataset.

    The steps of xarray's netCDF4 writer in its order: global attributes, then
    the dimensions in the order the variables first use them (a dimension of
    length 0 is unlimited), then each variable (data variables, coordinates,
    label variables) created and filled in turn; floating-point data variables
    zlib level 4 with shuffle and a NaN ``_FillValue``, coordinates and labels
    uncompressed without one; each variable's ``coordinates`` attribute names
    the label variables whose dimensions it has.
    """
    import netCDF4

    data_vars = {k: (v.dims, np.asarray(v.values), v.attrs) for k, v in data.data_vars.items()}
    coords = {k: (v.dims, np.asarray(v.values), v.attrs) for k, v in data.coords.items()}
    labels = {}
    for dim in _LABELLED_DIMS:   # as _to_cf: the string coordinates of these dimensions become label variables
        if dim in coords and coords[dim][0] == (dim,):
            dims, values, attrs = coords.pop(dim)
            labels[f"{dim}_label"] = ((dim,), np.asarray(values, dtype=str), dict(attrs))
    coords.update(labels)
    attrs = dict(data.attrs)
    previous = attrs.get("history")
    attrs["history"] = f"{previous}\n{history}" if previous else history
    variables = {**data_vars, **coords}
    var_coordinates: dict[str, list[str]] = {name: [] for name in variables}
    used = set()
    for label, (ldims, _, _) in labels.items():
        for name, (dims, _, _) in variables.items():
            if name not in labels and name not in dims and set(ldims) <= set(dims):
                var_coordinates[name].append(label)
                used.add(label)
    unused = sorted(set(labels) - used)
    if unused:
        attrs["coordinates"] = " ".join(unused)
    sizes: dict[str, int] = {}
    for dims, values, _ in variables.values():
        for dim, n in zip(dims, values.shape):
            sizes.setdefault(dim, int(n))
    with netCDF4.Dataset(path, mode="w", clobber=True, format="NETCDF4") as nc:
        for key, value in attrs.items():
            nc.setncattr(key, value)
        for dim, n in sizes.items():
            nc.createDimension(dim, n)
        for name, (dims, values, vattrs) in variables.items():
            floating = name in data_vars and values.dtype.kind == "f"
            datatype = str if values.dtype.kind in "US" else values.dtype
            var = nc.createVariable(name, datatype, dims, zlib=floating, complevel=4, shuffle=True, fletcher32=False,
                                    contiguous=False, chunksizes=None, endian="native", least_significant_digit=None,
                                    fill_value=np.nan if floating else None)
            vattrs = dict(vattrs)
            if var_coordinates[name]:
                vattrs["coordinates"] = " ".join(sorted(var_coordinates[name]))
            var.setncatts(vattrs)
            var.set_auto_maskandscale(False)
            var[...] = values.astype(object) if datatype is str else values


def read_netcdf(path):
    """Read a ``trajectory.nc`` written by :func:`write_netcdf` back into the layout of :func:`result_to_dataset`.

    ``time`` stays in seconds of the simulation clock (not decoded as dates)
    and the label variables ``<dimension>_label`` become the string
    coordinates of their dimensions again (``.sel(joint="theta11")`` works).

    Parameters
    ----------
    path : str or PathLike

    Returns
    -------
    xarray.Dataset
        Loaded into memory (the file is closed).
    """
    import xarray as xr

    with xr.open_dataset(path, engine="netcdf4", decode_times=False) as opened:
        ds = opened.load()
    for dim in _LABELLED_DIMS:
        name = f"{dim}_label"
        if name in ds.variables and ds[name].dims == (dim,):
            labels = ds[name]
            ds = ds.drop_vars(name).assign_coords({dim: (dim, np.asarray(labels.values, dtype=str),
                                                         dict(labels.attrs))})
    for da in ds.variables.values():
        da.encoding.pop("coordinates", None)
    return ds
