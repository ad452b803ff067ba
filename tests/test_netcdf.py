"""Results as xarray and netCDF, and the run folder's trajectory.nc / flight.html from the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

import ornithopter as orn
from ornithopter.cli import main
from ornithopter.rotations import quat_from_euler, quat_to_matrix
from ornithopter.vehicle import loads_vehicle, slow_hawk

WIND = (-1.0, 0.5, 0.2)


@pytest.fixture(scope="module")
def flight():
    """0.2 s of prescribed flapping with quasi-steady aerodynamics in a wind."""
    from ornithopter.aero import Environment, QuasiSteady
    from ornithopter.control import flapping_reference, make_controller

    vehicle = slow_hawk()
    aero = QuasiSteady(vehicle, environment=Environment(wind_i=WIND))
    ref = flapping_reference(vehicle, frequency=4.7, amplitude=0.6, bias=0.3, hold={"theta13": -0.35, "theta23": 0.0})
    sim = orn.Simulator(orn.Model(vehicle), ref, make_controller("prescribed"), forces=aero)
    p0 = np.r_[0, 0, -20.0, quat_from_euler(0.1, 0.1, 0.05), ref(0.0)[0]]
    v0 = np.r_[5.0, 0.1, 0.3, 0, 0.1, 0, ref(0.0)[1]]
    res = sim.run(sim.initial_state(p0, v0, 0.0), (0.0, 0.2), output_dt=0.004)
    return res, vehicle, aero


def test_dataset_holds_the_result_with_units_and_long_names(flight):
    res, vehicle, aero = flight
    ds = res.to_xarray(vehicle=vehicle, forces=aero, scenario={"name": "gusty", "airspeed": 5.0})
    assert ds.sizes["time"] == res.t.size and list(ds["joint"].values) == list(vehicle.joint_names)
    for name, da in list(ds.data_vars.items()) + [("time", ds["time"])]:
        assert da.attrs.get("units") and da.attrs.get("long_name"), name
    np.testing.assert_array_equal(ds["time"], res.t)
    np.testing.assert_array_equal(ds["position"], res.p[:, :3])
    np.testing.assert_array_equal(ds["attitude_quaternion"], res.p[:, 3:7])
    np.testing.assert_array_equal(ds["joint_angle"].sel(joint="theta12"), res.theta[:, 1])
    np.testing.assert_array_equal(ds["joint_torque"], res.joint_torques)
    np.testing.assert_array_equal(ds["pitch"], res.euler[:, 1])
    np.testing.assert_array_equal(ds["external_force_body"], res.Q[:, :3])
    assert ds["velocity_body"].attrs["units"] == "m s-1" and ds["joint_torque"].attrs["units"] == "N m"
    assert ds.attrs["Conventions"] == "CF-1.10" and ds.attrs["status"] == res.status
    assert loads_vehicle(ds.attrs["vehicle_toml"]) == vehicle
    assert json.loads(ds.attrs["scenario_json"]) == {"name": "gusty", "airspeed": 5.0}
    # airspeed: relative to the environment's wind, which the aerodynamics saw
    k = 7
    v_air = res.v[k, :3] - quat_to_matrix(res.p[k, 3:7]).T @ np.array(WIND)
    assert float(ds["airspeed"][k]) == pytest.approx(np.linalg.norm(v_air), rel=1e-12)
    assert abs(float(ds["airspeed"][k]) - np.linalg.norm(res.v[k, :3])) > 0.1          # the wind matters


def test_surface_loads_add_up_to_the_aerodynamic_resultant(flight):
    res, vehicle, aero = flight
    ds = res.to_xarray(vehicle=vehicle, forces=aero)
    assert list(ds["surface"].values) == ["right_wing", "left_wing", "tail"]
    F = ds["surface_force"].sum("surface").values
    M = ds["surface_moment"].sum("surface").values
    scale = np.abs(res.Q[:, :6]).max()
    np.testing.assert_allclose(F, res.Q[:, :3], atol=1e-10 * scale)       # Q[:3]: force in K_0
    np.testing.assert_allclose(M, res.Q[:, 3:6], atol=1e-10 * scale)     # Q[3:6]: moment about the K_0 origin
    # the drawing point of each wing force lies on its own side of the vehicle
    y = ds["surface_force_point"].sel(axis="y")
    assert np.all(y.sel(surface="right_wing") > 0.05) and np.all(y.sel(surface="left_wing") < -0.05)


def test_netcdf_round_trip(flight, tmp_path):
    from ornithopter.sim.dataset import read_netcdf

    res, vehicle, aero = flight
    path = res.to_netcdf(tmp_path / "trajectory.nc", vehicle=vehicle, forces=aero)
    assert path.read_bytes()[:4] == b"\x89HDF"                      # netCDF-4 (HDF5 container)
    back = read_netcdf(path)
    ref = res.to_xarray(vehicle=vehicle, forces=aero)
    assert f"ornithopter {orn.__version__}" in back.attrs.pop("history")     # the file's audit trail
    xr.testing.assert_identical(back, ref)
    assert [p.name for p in tmp_path.iterdir()] == ["trajectory.nc"]       # atomic: no temporary left
    # plain xarray reads it too: every variable under its name, the labels as <dimension>_label
    with xr.open_dataset(path) as plain:
        assert set(ref.data_vars) <= set(plain.data_vars)
        assert list(plain["joint_label"].values) == list(vehicle.joint_names)
        assert list(plain["surface_label"].values) == ["right_wing", "left_wing", "tail"]
        np.testing.assert_array_equal(plain["joint_angle"].values, res.theta)
        # the CF time decodes to datetimes whose offset from the reference instant is the simulation time
        seconds = (plain["time"].values - np.datetime64("1970-01-01T00:00:00")) / np.timedelta64(1, "s")
        np.testing.assert_allclose(seconds, res.t, rtol=0, atol=1e-6)


def _cf_failures(path):
    """``(high, medium, exceptions)`` of the IOOS compliance checker's CF-1.10 suite on ``path``."""
    from compliance_checker.runner import CheckSuite

    suite = CheckSuite()
    suite.load_all_available_checkers()
    ds = suite.load_dataset(str(path))
    groups, exceptions = suite.run_all(ds, ["cf:1.10"], skip_checks=[])["cf:1.10"]
    report = suite.build_structure("cf:1.10", groups, str(path))
    messages = lambda results: [m for r in results if r.value[0] < r.value[1] for m in r.msgs]   # noqa: E731
    return messages(report["high_priorities"]), messages(report["medium_priorities"]), exceptions


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:The ioos_sos checker is deprecated:DeprecationWarning")
def test_trajectory_netcdf_passes_the_cf_compliance_checker(flight, tmp_path):
    res, vehicle, aero = flight
    path = res.to_netcdf(tmp_path / "trajectory.nc", vehicle=vehicle, forces=aero, scenario={"name": "gusty"})
    high, medium, exceptions = _cf_failures(path)
    assert high == [] and exceptions == {}, (high, exceptions)
    # what is left are the recommendations on the dimension order (time first is what every reader indexes)
    assert all("recommended order" in m for m in medium), medium
    # and the checker does see the defects this layout avoids: a float coordinate with a _FillValue,
    # a time coordinate without standard_name, string labels as a coordinate variable (the checker fails on it)
    import netCDF4

    bad = tmp_path / "bad.nc"
    with netCDF4.Dataset(path) as src, netCDF4.Dataset(bad, "w") as dst:
        dst.setncatts({k: src.getncattr(k) for k in src.ncattrs()})
        dst.createDimension("time", len(src.dimensions["time"]))
        dst.createDimension("joint", len(src.dimensions["joint"]))
        t = dst.createVariable("time", "f8", ("time",), fill_value=np.nan)
        t[:], t.units, t.long_name = src["time"][:], "s", "time"
        j = dst.createVariable("joint", str, ("joint",))
        j[:] = np.asarray(vehicle.joint_names, dtype=object)
        v = dst.createVariable("joint_angle", "f8", ("time", "joint"))
        v[:], v.units, v.long_name = src["joint_angle"][:], "rad", "joint angle"
    high_bad, _, exceptions_bad = _cf_failures(bad)
    assert any("_FillValue" in m for m in high_bad) and any("standard_name='time'" in m for m in high_bad)
    assert "check_coordinate_variables_strict_monotonicity" in exceptions_bad    # a string coordinate variable


@pytest.mark.slow
def test_simulate_writes_netcdf_and_view_and_animate_redraws_them(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--duration", "0.5", "--no-floquet", "--output", str(out), "--quiet"]) == 0
    assert {"trajectory.nc", "flight.html", "trajectory.csv", "trajectory.npz"} <= {p.name for p in out.iterdir()}
    with xr.open_dataset(out / "trajectory.nc") as ds:
        csv = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
        np.testing.assert_allclose(ds["altitude"].values, csv["altitude_m"], rtol=1e-9)
        assert json.loads(ds.attrs["scenario_json"])["frequency"] == pytest.approx(4.7)
        assert ds.sizes["surface"] == 3
        vehicle = loads_vehicle(ds.attrs["vehicle_toml"])
    assert vehicle.joint_names == slow_hawk().joint_names
    html = (out / "flight.html").read_text()
    (out / "flight.html").unlink()
    assert main(["animate", str(out), "--video", str(tmp_path / "a.gif"), "--duration", "0.04", "--fps", "10"]) == 0
    assert (out / "flight.html").read_text() == html                       # the same page from the run folder
    assert (tmp_path / "a.gif").stat().st_size > 1000
    assert main(["animate", str(out), "--output", str(tmp_path / "b.html"), "--no-forces", "--max-frames", "50"]) == 0
    small = (tmp_path / "b.html").read_text()
    assert len(small) < len(html) and '"forces":null' in small
    capsys.readouterr()


@pytest.mark.parametrize("args, message", [
    (["{d}/nowhere"], "does not exist"),
    (["{d}"], "no trajectory.nc"),
    (["{d}", "--video", "{d}/a.avi"], "must end in .gif or .mp4"),
    (["{d}", "--no-html"], "nothing to write"),
    (["{d}/t.nc"], "not an ornithopter trajectory"),
])
def test_animate_bad_input_exits_2_before_writing(tmp_path, capsys, args, message):
    if "t.nc" in args[0]:
        xr.Dataset({"x": ("time", np.zeros(3))}).to_netcdf(tmp_path / "t.nc")
    before = sorted(p.name for p in tmp_path.iterdir())
    rc = main(["animate"] + [a.format(d=tmp_path) for a in args])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and "Traceback" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_animate_rejects_a_vehicle_with_other_joints(flight, tmp_path, capsys):
    from ornithopter.vehicle.random import random_vehicle

    res, vehicle, aero = flight
    res.to_netcdf(tmp_path / "trajectory.nc", vehicle=vehicle, forces=aero)
    other = tmp_path / "other.toml"
    orn.save_vehicle(random_vehicle(0, 3), other)
    assert main(["animate", str(tmp_path), "--vehicle", str(other)]) == 2
    assert "joints differ" in capsys.readouterr().err
    assert not (tmp_path / "flight.html").exists()


def _unstamped(ds):
    """``ds`` with the time stamp cut from each line of its ``history`` (two writes may fall in different seconds)."""
    out = ds.copy()
    out.attrs["history"] = "\n".join(line.split(" ", 1)[1] for line in ds.attrs["history"].splitlines())
    return out


def _nc_contents(path):
    """Everything a netCDF-4 file holds, in its order: format, dimensions (length, unlimited), global attributes
    (``history`` without its time stamp), and per variable its type, dimensions, attributes, filters, chunks,
    byte order and values."""
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        out = [nc.data_model, [(n, len(d), d.isunlimited()) for n, d in nc.dimensions.items()]]
        out.append([(k, str(nc.getncattr(k)).split(" ", 1)[1] if k == "history" else nc.getncattr(k))
                    for k in nc.ncattrs()])
        for name, var in nc.variables.items():
            var.set_auto_maskandscale(False)
            values = var[...]
            out.append((name, str(var.dtype), var.dimensions,
                        [(k, repr(var.getncattr(k))) for k in var.ncattrs()], var.filters(), var.chunking(),
                        var.endian(), list(values) if var.dtype is str else (values.dtype.str, values.tobytes())))
    return out


@pytest.mark.parametrize("what", ["everything", "bare", "vehicle"])
def test_trajectory_data_is_written_as_xarray_writes_its_dataset(flight, tmp_path, what):
    """The netCDF4 writer of TrajectoryData and xarray's writer of the same dataset give the same file."""
    from ornithopter.sim.dataset import TrajectoryData, result_to_dataset, trajectory_data, write_netcdf

    res, vehicle, aero = flight
    kw = {"everything": dict(vehicle=vehicle, forces=aero, scenario={"name": "gusty", "airspeed": 5.0}),
          "bare": {}, "vehicle": dict(vehicle=vehicle, title="a title")}[what]
    data = trajectory_data(res, **kw)
    assert isinstance(data, TrajectoryData)
    ds = data.to_xarray()
    xr.testing.assert_identical(ds, result_to_dataset(res, **kw))
    a = write_netcdf(ds, tmp_path / "xarray.nc")
    b = write_netcdf(data, tmp_path / "direct.nc")
    assert _nc_contents(a) == _nc_contents(b)
    with xr.open_dataset(a) as da, xr.open_dataset(b) as db:
        xr.testing.assert_identical(_unstamped(da), _unstamped(db))
    xr.testing.assert_identical(_unstamped(orn.sim.dataset.read_netcdf(a)),
                                _unstamped(orn.sim.dataset.read_netcdf(b)))
    xr.testing.assert_identical(orn.sim.dataset.read_netcdf(b).drop_attrs(deep=False),
                                ds.drop_attrs(deep=False))
    with xr.open_dataset(a) as da, xr.open_dataset(b) as db:
        if da.attrs["history"] == db.attrs["history"]:   # written within the same second: byte for byte
            assert a.read_bytes() == b.read_bytes()


def test_trajectory_data_reads_as_its_dataset(flight):
    from ornithopter.sim.dataset import trajectory_data

    res, vehicle, aero = flight
    data = trajectory_data(res, vehicle=vehicle, forces=aero)
    ds = data.to_xarray()
    assert data.sizes == dict(ds.sizes) and list(data) == list(ds.data_vars)
    assert data.attrs == ds.attrs and set(data.variables) == set(ds.variables)
    for name in ds.variables:
        assert name in data and data[name].dims == ds[name].dims and data[name].attrs == ds[name].attrs
        np.testing.assert_array_equal(data[name].values, ds[name].values)
    assert "surface_force" in data and "no_such_variable" not in data
    with pytest.raises(KeyError):
        data["no_such_variable"]


def test_airspeed_in_a_constant_wind_and_in_a_gust_is_the_wind_of_each_sample(flight):
    """The constant wind taken once and a gust sampled at each instant give the airspeed of wind_at sample by sample."""
    from ornithopter.aero import Environment, QuasiSteady
    from ornithopter.sim.dataset import trajectory_data

    res, vehicle, _ = flight
    gust = lambda t, r: np.array([0.0, 0.0, 0.5 * np.sin(20.0 * t)])   # noqa: E731
    for env in (Environment(wind_i=WIND), Environment(wind_i=WIND, gust=gust)):
        data = trajectory_data(res, forces=QuasiSteady(vehicle, environment=env))
        wind = np.array([env.wind_at(float(t), res.p[k:k + 1, :3])[0] for k, t in enumerate(res.t)])
        v_air = res.v[:, :3] - np.einsum("nji,nj->ni", quat_to_matrix(res.p[:, 3:7]), wind)
        np.testing.assert_array_equal(data["airspeed"].values, np.linalg.norm(v_air, axis=1))
