"""``ornithopter eom``: JSON output consistent with the Python API, readable tables, input errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ornithopter.cli import main
from ornithopter.dynamics import Model
from ornithopter.vehicle import save_vehicle, slow_hawk
from ornithopter.vehicle.random import random_vehicle


def run_json(capsys, *args):
    assert main(["eom", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_default_state_json(capsys):
    out = run_json(capsys)
    veh = slow_hawk()
    M = np.array(out["M"])
    assert M.shape == (10, 10)
    assert M[0, 0] == pytest.approx(veh.total_mass, rel=1e-12)
    assert out["state"]["p"] == [0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0]
    assert out["kinetic_energy"] == 0.0
    assert np.abs(np.array(out["C"])).max() == 0.0  # at rest
    # at rest, level, zero torque: M vdot + E = 0
    np.testing.assert_allclose(M @ np.array(out["vdot"]) + np.array(out["E"]), 0.0, atol=1e-12)
    assert out["joint_names"] == list(veh.joint_names)
    assert out["engine"] == "numeric"
    for key in ("M", "C", "E", "vdot", "kinetic_energy", "potential_energy"):
        assert key in out


def test_state_and_tau_files_match_api(capsys, tmp_path):
    rng = np.random.default_rng(0)
    veh = random_vehicle(3, 4)
    vfile = tmp_path / "veh.toml"
    save_vehicle(veh, vfile)
    eta = rng.normal(size=4)
    eta /= np.linalg.norm(eta)
    p = np.concatenate([rng.normal(size=3), eta, rng.normal(size=3)])
    v, tau = rng.normal(size=9), rng.normal(size=9)
    (tmp_path / "s.json").write_text(json.dumps({"p": p.tolist(), "v": v.tolist()}))
    (tmp_path / "t.json").write_text(json.dumps({"tau": tau.tolist()}))
    out = run_json(capsys, "--vehicle", str(vfile), "--state", str(tmp_path / "s.json"),
                   "--tau", str(tmp_path / "t.json"))
    model = Model(veh)
    np.testing.assert_allclose(out["M"], model.mass_matrix(p), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(out["C"], model.coriolis_matrix(p, v), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(out["E"], model.generalized_gravity(p), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(out["vdot"], model.forward_dynamics(p, v, tau), rtol=1e-13, atol=1e-13)
    assert out["kinetic_energy"] == pytest.approx(model.kinetic_energy(p, v), rel=1e-14)
    assert out["potential_energy"] == pytest.approx(model.potential_energy(p), rel=1e-14)


def test_tables(capsys):
    assert main(["eom"]) == 0
    text = capsys.readouterr().out
    for word in ("M [kg", "E (gravity)", "vdot", "kinetic energy", "theta11_dot"):
        assert word in text


@pytest.mark.parametrize(
    "content, key, rule",
    [
        ('{"p": [0, 0, 0, 1, 0, 0, 0, 0, 0, 0], "v": [0,0,0,0,0,0,0,0,0,0]}', "p", "11 numbers"),
        ('{"p": [0, 0, 0, 1, 0, 0, 0, 0, 0, 0, "x"], "v": [0,0,0,0,0,0,0,0,0,0]}', "p[10]", "must be a number"),
        ('{"p": [0, 0, 0, 1, 0, 0, 0, 0, 0, 0, NaN], "v": [0,0,0,0,0,0,0,0,0,0]}', "p[10]", "finite"),
        ('{"p": [0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0]}', "v", "missing key"),
        ('{"p": [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0], "v": [0,0,0,0,0,0,0,0,0,0]}', "p[3:7]", "non-zero length"),
        ('{"p": [0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0], "v": 3}', "v", "list of 10"),
        ('{"p": [0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0], ', "", "not valid JSON"),
        ('[1, 2]', "", "JSON object"),
    ],
)
def test_bad_state_file(capsys, tmp_path, content, key, rule):
    f = tmp_path / "state.json"
    f.write_text(content)
    assert main(["eom", "--state", str(f)]) == 2
    err = capsys.readouterr().err
    assert str(f) in err and rule in err
    if key:
        assert f": {key}" in err
    assert "Traceback" not in err


def test_bad_tau_and_missing_file(capsys, tmp_path):
    f = tmp_path / "tau.json"
    f.write_text('{"tau": [1, 2, 3]}')
    assert main(["eom", "--tau", str(f)]) == 2
    err = capsys.readouterr().err
    assert "tau" in err and "10 numbers" in err and "got 3" in err
    f.write_text('{"torque": []}')
    assert main(["eom", "--tau", str(f)]) == 2
    assert "missing key 'tau'" in capsys.readouterr().err
    assert main(["eom", "--state", str(tmp_path / "nope.json")]) == 2
    assert "cannot read" in capsys.readouterr().err
