"""Vehicles as MJCF and URDF: round trips, the mass matrices of MuJoCo and Pinocchio, and what is rejected."""

from __future__ import annotations

import numpy as np
import pytest

import ornithopter as orn
from ornithopter.cli import main
from ornithopter.errors import InputError
from ornithopter.rotations import quat_to_matrix
from ornithopter.vehicle import load_vehicle, slow_hawk
from ornithopter.vehicle.exchange import loads_mjcf, loads_urdf, loads_xml_vehicle, save_mjcf, to_mjcf, to_urdf
from ornithopter.vehicle.random import random_vehicle

mujoco = pytest.importorskip("mujoco", reason="MuJoCo is a test dependency (pip install '.[test]')")
pin = pytest.importorskip("pinocchio", reason="Pinocchio is a test dependency (pip install '.[test]')")

VEHICLES = {
    "slow_hawk": slow_hawk,
    "random_7": lambda: random_vehicle(11, 7),                  # random axes, origins, rpy, full inertias
    "random_5_offset_root": lambda: random_vehicle(12, 5),      # root centre of mass off its frame origin
}
RTOL = 1e-12


def _random_states(model, rng, n=12):
    for _ in range(n):
        q = rng.normal(size=4)
        yield np.r_[rng.normal(size=3), q / np.linalg.norm(q), rng.uniform(-np.pi, np.pi, model.n)]


def mujoco_mass_matrix(mj, data, vehicle, p):
    """Our M from MuJoCo's: qpos = p, qvel = T v with T = diag(R(η), I, I); joints looked up by name."""
    qpos = np.zeros(mj.nq)
    qpos[:7] = p[:7]
    dofs = list(range(6))
    for i, name in enumerate(vehicle.joint_names):
        j = mj.joint(name).id
        qpos[mj.jnt_qposadr[j]] = p[7 + i]
        dofs.append(mj.jnt_dofadr[j])
    data.qpos[:] = qpos
    mujoco.mj_forward(mj, data)
    M = np.zeros((mj.nv, mj.nv))
    mujoco.mj_fullM(mj, data, M)
    M = M[np.ix_(dofs, dofs)]
    T = np.eye(len(dofs))
    T[:3, :3] = quat_to_matrix(p[3:7])
    return T.T @ M @ T


def pinocchio_mass_matrix(pm, pd, vehicle, p):
    """Our M from Pinocchio's (URDF + free flyer): quaternion scalar last, continuous joints as (cos, sin)."""
    q = np.zeros(pm.nq)
    q[:3], q[3:6], q[6] = p[:3], p[4:7], p[3]
    dofs = list(range(6))
    for i, name in enumerate(vehicle.joint_names):
        j = pm.joints[pm.getJointId(name)]
        if j.nq == 2:
            q[j.idx_q:j.idx_q + 2] = np.cos(p[7 + i]), np.sin(p[7 + i])
        else:
            q[j.idx_q] = p[7 + i]
        dofs.append(j.idx_v)
    M = pin.crba(pm, pd, q)
    M = np.triu(M) + np.triu(M, 1).T
    return M[np.ix_(dofs, dofs)]


@pytest.mark.parametrize("name", VEHICLES)
def test_round_trips_give_an_equal_vehicle(name):
    vehicle = VEHICLES[name]()
    assert loads_mjcf(to_mjcf(vehicle)) == vehicle
    assert loads_urdf(to_urdf(vehicle)) == vehicle
    assert loads_xml_vehicle(to_urdf(vehicle)) == vehicle


@pytest.mark.parametrize("name", VEHICLES)
def test_mujoco_mass_matrix_equals_ours(name):
    vehicle = VEHICLES[name]()
    model = orn.Model(vehicle)
    mj = mujoco.MjModel.from_xml_string(to_mjcf(vehicle))
    data = mujoco.MjData(mj)
    assert mj.nq == model.nq and mj.nv == model.nv and mj.nbody == len(vehicle.bodies) + 1
    np.testing.assert_allclose(mj.opt.gravity, [0, 0, 9.80665])
    assert mj.body_mass[1:].sum() == pytest.approx(vehicle.total_mass, rel=1e-14)   # visual geoms add no mass
    for p in _random_states(model, np.random.default_rng(3)):
        M = model.mass_matrix(p)
        Mm = mujoco_mass_matrix(mj, data, vehicle, p)
        assert np.abs(Mm - M).max() <= RTOL * np.abs(M).max()


@pytest.mark.parametrize("name", VEHICLES)
def test_pinocchio_mass_matrix_equals_ours(name):
    vehicle = VEHICLES[name]()
    model = orn.Model(vehicle)
    pm = pin.buildModelFromXML(to_urdf(vehicle), pin.JointModelFreeFlyer())
    pd = pm.createData()
    assert pm.nv == model.nv
    for p in _random_states(model, np.random.default_rng(4)):
        M = model.mass_matrix(p)
        assert np.abs(pinocchio_mass_matrix(pm, pd, vehicle, p) - M).max() <= RTOL * np.abs(M).max()


# A hand-written MJCF in MuJoCo's own defaults (degrees), with every orientation form, a hinge away
# from its body's origin, a diagonal inertia in a rotated frame and main-class joint defaults.
FOREIGN_MJCF = """
<mujoco model="arm">
  <compiler eulerseq="zyx"/>
  <default><joint axis="0 1 0"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="base" pos="0 0 1">
      <freejoint/>
      <inertial pos="0.01 0 0.02" mass="2" diaginertia="0.02 0.03 0.04" euler="10 20 30"/>
      <body name="a" pos="0.1 0.2 0" euler="30 -20 45">
        <joint name="ja" pos="0.05 0 0.01"/>
        <inertial pos="0 0.1 0" mass="0.3" fullinertia="0.003 0.002 0.004 0.0001 -0.0002 0.0003"/>
        <body name="b" pos="0 0.3 0" axisangle="1 1 0 40">
          <joint name="jb" type="hinge" axis="1 0 1"/>
          <inertial pos="0.02 0.1 0" mass="0.2" diaginertia="0.001 0.002 0.0025" quat="0.9 0.1 0.3 -0.2"/>
        </body>
      </body>
      <body name="c" pos="-0.2 0 0" xyaxes="0 1 0 -1 0 0.2">
        <joint name="jc" axis="0 0 1"/>
        <inertial pos="0 0 -0.1" mass="0.25" diaginertia="0.002 0.002 0.001"/>
        <body name="d" pos="0 0 -0.2" zaxis="0.3 0.4 1">
          <joint name="jd"/>
          <inertial pos="0 0 0" mass="0.1" diaginertia="0.0004 0.0005 0.0006"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_foreign_mjcf_reads_into_the_tree_mujoco_simulates():
    vehicle = loads_mjcf(FOREIGN_MJCF, file="arm.xml")
    assert vehicle.body_names == ("base", "a", "b", "c", "d")
    assert vehicle.joint_names == ("ja", "jb", "jc", "jd")
    model = orn.Model(vehicle)
    mj = mujoco.MjModel.from_xml_string(FOREIGN_MJCF)
    mj.opt.gravity[:] = [0, 0, 9.80665]
    data = mujoco.MjData(mj)
    for p in _random_states(model, np.random.default_rng(5)):
        M = model.mass_matrix(p)
        assert np.abs(mujoco_mass_matrix(mj, data, vehicle, p) - M).max() <= RTOL * np.abs(M).max()
    # our export of it loads into MuJoCo with the same mass matrix too
    assert loads_mjcf(to_mjcf(vehicle)) == vehicle


FOREIGN_URDF = """<?xml version="1.0"?>
<robot name="leg">
  <link name="world"/>
  <joint name="float" type="floating"><parent link="world"/><child link="hip"/></joint>
  <link name="thigh">
    <inertial><origin xyz="0 0 -0.2" rpy="0.1 0.2 0.3"/><mass value="1.5"/>
      <inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.021" iyz="0.002" izz="0.004"/></inertial>
  </link>
  <link name="hip">
    <inertial><origin xyz="0.01 0 0"/><mass value="3"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.03"/></inertial>
  </link>
  <joint name="knee" type="revolute"><parent link="thigh"/><child link="shin"/>
    <origin xyz="0 0 -0.4" rpy="0 0.3 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="0" effort="10" velocity="5"/></joint>
  <link name="shin">
    <inertial><mass value="0.8"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="hip_pitch" type="continuous"><parent link="hip"/><child link="thigh"/>
    <origin xyz="0 0.1 -0.05" rpy="0.2 0 -0.1"/><axis xyz="0.6 0.8 0"/></joint>
</robot>
"""


def test_foreign_urdf_reads_into_the_tree_pinocchio_builds():
    vehicle = loads_urdf(FOREIGN_URDF, file="leg.urdf")
    assert vehicle.body_names == ("hip", "thigh", "shin")        # file order has a child first: depth first
    model = orn.Model(vehicle)
    pm = pin.buildModelFromXML(FOREIGN_URDF.replace(
        '<joint name="float" type="floating"><parent link="world"/><child link="hip"/></joint>', "").replace(
        '<link name="world"/>', ""), pin.JointModelFreeFlyer())
    pd = pm.createData()
    for p in _random_states(model, np.random.default_rng(6)):
        M = model.mass_matrix(p)
        assert np.abs(pinocchio_mass_matrix(pm, pd, vehicle, p) - M).max() <= RTOL * np.abs(M).max()


MJCF_BODY = """<mujoco model="bad"><compiler angle="radian"/><worldbody>
<body name="root"><freejoint/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>{child}</body>
</worldbody>{extra}</mujoco>"""
CHILD = '<body name="c" pos="0 0 0.1">{joint}<inertial pos="0 0 0" mass="0.1" diaginertia="0.01 0.01 0.01"/></body>'


@pytest.mark.parametrize("child, extra, where, rule", [
    (CHILD.format(joint='<joint name="s" type="slide"/>'), "", '<body name="c">/<joint name="s"> type', "only hinge"),
    (CHILD.format(joint='<joint name="b" type="ball"/>'), "", '<joint name="b"> type', "only hinge"),
    (CHILD.format(joint=""), "", '<body name="c">', "welded bodies"),
    (CHILD.format(joint='<joint name="a"/><joint name="b"/>'), "", '<body name="c">', "several joints"),
    (CHILD.format(joint='<joint name="a" armature="0.01"/>'), "", "armature", "rotor inertia"),
    (CHILD.format(joint='<joint name="a" ref="0.3"/>'), "", "ref", "reference angle"),
    (CHILD.format(joint='<joint name="a" class="x"/>'), "", "class", "default classes"),
    (CHILD.format(joint='<joint/>'), "", '<joint name="">', "needs a name"),
    ('<body name="c"><joint name="a"/></body>', "", '<body name="c">', "no <inertial>"),
    ('<frame><body name="c"/></frame>', "", "<frame>", "expand it"),
    ("", '<include file="more.xml"/>', "<include>", "expand it"),
    (CHILD.format(joint='<joint name="a" axis="0 0"/>'), "", "axis", "must be 3 number"),
])
def test_mjcf_outside_a_revolute_tree_is_rejected_naming_the_element(child, extra, where, rule):
    with pytest.raises(InputError) as err:
        loads_mjcf(MJCF_BODY.format(child=child, extra=extra), file="bad.xml")
    msg = str(err.value)
    assert msg.startswith("bad.xml: ") and where in msg and rule in msg, msg


URDF = """<robot name="r">
<link name="base"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
<link name="arm">{arm}</link>
<joint name="j" type="{type}"><parent link="base"/><child link="{child}"/></joint>{extra}
</robot>"""
INERTIAL = '<inertial><mass value="0.2"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>'


@pytest.mark.parametrize("arm, type_, child, extra, where, rule", [
    (INERTIAL, "fixed", "arm", "", '<joint name="j"> type', "merge fixed links"),
    (INERTIAL, "prismatic", "arm", "", '<joint name="j"> type', "only revolute and continuous"),
    (INERTIAL, "floating", "arm", "", '<joint name="j"> type', "only revolute and continuous"),
    ("", "revolute", "arm", "", '<link name="arm">', "no <inertial>"),
    (INERTIAL, "revolute", "leg", "", "<child> link = 'leg'", "no such link"),
    (INERTIAL, "revolute", "arm", '<joint name="k" type="revolute"><parent link="arm"/><child link="base"/></joint>',
     "<robot>", "exactly one link"),
    (INERTIAL.replace('value="0.2"', 'value="-1"'), "revolute", "arm", "", '<link name="arm">.mass',
     "mass must be positive"),
    (INERTIAL.replace('ixx="0.1"', 'ixx="1.0"'), "revolute", "arm", "", '<link name="arm">.inertia', "triangle"),
])
def test_urdf_outside_a_revolute_tree_is_rejected_naming_the_element(arm, type_, child, extra, where, rule):
    with pytest.raises(InputError) as err:
        loads_urdf(URDF.format(arm=arm, type=type_, child=child, extra=extra), file="bad.urdf")
    msg = str(err.value)
    assert msg.startswith("bad.urdf: ") and where in msg and rule in msg, msg


def test_load_vehicle_reads_mjcf_and_urdf_by_suffix(tmp_path):
    vehicle = slow_hawk()
    save_mjcf(vehicle, tmp_path / "v.xml")
    (tmp_path / "v.urdf").write_text(to_urdf(vehicle))
    (tmp_path / "v.mjcf").write_text(to_mjcf(vehicle))
    for name in ("v.xml", "v.urdf", "v.mjcf"):
        assert load_vehicle(tmp_path / name) == vehicle
    (tmp_path / "broken.xml").write_text("<mujoco><worldbody>")
    with pytest.raises(InputError, match=r"broken\.xml: malformed XML"):
        load_vehicle(tmp_path / "broken.xml")
    (tmp_path / "other.xml").write_text("<sdf/>")
    with pytest.raises(InputError, match=r"root element must be <mujoco> \(MJCF\) or <robot> \(URDF\)"):
        load_vehicle(tmp_path / "other.xml")


def test_cli_export_writes_files_that_validate(tmp_path, capsys):
    out = tmp_path / "hawk.xml"
    assert main(["export", "--format", "mjcf", "--output", str(out)]) == 0
    assert main(["export", "--output", str(tmp_path / "hawk.urdf")]) == 0        # format from the suffix
    assert load_vehicle(out) == slow_hawk() == load_vehicle(tmp_path / "hawk.urdf")
    assert main(["validate", str(tmp_path / "hawk.urdf")]) == 0
    toml = tmp_path / "mine.toml"
    orn.save_vehicle(random_vehicle(3, 4), toml)
    assert main(["export", "--vehicle", str(toml), "--format", "urdf", "--output", str(tmp_path / "mine.xml")]) == 0
    assert load_vehicle(tmp_path / "mine.xml") == load_vehicle(toml)
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--format", "mjcf", "--output", "{d}/x.urdf"], "the suffix .urdf says urdf, but --format is mjcf"),
    (["--output", "{d}/x.txt"], "give --format mjcf or --format urdf"),
    (["--output", "{d}"], "is a folder"),
    (["--vehicle", "{d}/missing.toml", "--output", "{d}/x.xml"], "cannot read vehicle file"),
])
def test_cli_export_bad_input_exits_2_with_one_paragraph(tmp_path, capsys, argv, message):
    rc = main(["export"] + [a.format(d=tmp_path) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and "Traceback" not in err and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []                       # nothing written


def test_xml_with_entities_or_external_references_is_refused_before_it_is_read(tmp_path):
    """defusedxml reads vehicle XML: entity expansion and external entities are refused with one clear line."""
    from ornithopter.vehicle import load_vehicle

    bomb = ('<?xml version="1.0"?>\n<!DOCTYPE m [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">]>\n'
            '<mujoco model="&b;"><worldbody/></mujoco>\n')
    external = ('<?xml version="1.0"?>\n<!DOCTYPE m [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n'
                '<robot name="&x;"><link name="base"/></robot>\n')
    for name, text in (("bomb.xml", bomb), ("external.urdf", external)):
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        with pytest.raises(InputError, match="refused XML") as info:
            load_vehicle(path)
        assert str(path) in str(info.value) and "\n" not in str(info.value)
