"""Symbolic Boltzmann–Hamel engine: physics identities, independent oracles, cache behaviour.

The Slow Hawk engine is compiled with Numba once per module; the general
structure (a random three-body chain with general joint axes and fixed
rotations) runs the same generated source as plain Python to keep the test
time small.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp

from ornithopter.cli import main
from ornithopter.dynamics import codegen
from ornithopter.dynamics.codegen import STATS, SymbolicEngine, cache_key, clear_memory_cache, derive_equations
from ornithopter.dynamics.recursive import RecursiveEngine
from ornithopter.dynamics.symbolic import (
    TreeStructure,
    derive_structure,
    parameter_vector,
    tree_structure,
)
from ornithopter.kinematics import body_jacobians, com_positions
from ornithopter.rotations import quat_rate_matrix, quat_to_matrix
from ornithopter.vehicle import Body, Vehicle, slow_hawk
from ornithopter.vehicle.random import random_inertia, random_vehicle

G = 9.80665


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("ornithopter_cache")


@pytest.fixture(scope="module")
def hawk(cache):
    return SymbolicEngine(slow_hawk(), cache_dir=cache)


@pytest.fixture(scope="module")
def chain_vehicle():
    v = random_vehicle(5, 3)
    assert v.parent_indices == (-1, 0, 1)  # a chain: the grandchild exercises the recursion
    return v


@pytest.fixture(scope="module")
def chain(cache, chain_vehicle):
    return SymbolicEngine(chain_vehicle, cache_dir=cache, jit=False)


@pytest.fixture(params=["hawk", "chain"])
def engine(request):
    return request.getfixturevalue(request.param)


def random_state(n, rng):
    q = rng.normal(size=4)
    p = np.concatenate([rng.normal(size=3), q / np.linalg.norm(q), rng.uniform(-1.0, 1.0, n)])
    v = rng.normal(size=6 + n)
    return p, v


# ---------------------------------------------------------------- independent oracles
def kinetic_energy_kinematics(tree, theta, v):
    """T of eq (7) from kinematics.py body Jacobians (velocity at each body's CoM)."""
    V = body_jacobians(tree, theta) @ v
    T = 0.0
    for b in range(tree.nb):
        vo, w = V[b, :3], V[b, 3:]
        vc = vo + np.cross(w, tree.com[b])
        T += 0.5 * tree.mass[b] * vc @ vc + 0.5 * w @ tree.inertia[b] @ w
    return T


def potential_energy(tree, p, g=G):
    return -g * float(tree.mass @ com_positions(tree, p)[:, 2])


def kinematic_matrix(p, n):
    J = np.zeros((7 + n, 6 + n))
    J[:3, :3] = quat_to_matrix(p[3:7])
    J[3:7, 3:6] = 0.5 * quat_rate_matrix(p[3:7])
    J[7:, 6:] = np.eye(n)
    return J


def mass_matrix_rate(engine, p, v, h=1e-6):
    """Ṁ along the motion by central differences (M depends on θ only)."""
    dp = np.zeros_like(p)
    dp[7:] = v[6:]
    return (engine.mass_matrix(p + h * dp) - engine.mass_matrix(p - h * dp)) / (2 * h)


# ---------------------------------------------------------------- structure and cache key
def test_structure_classification(chain_vehicle):
    s = tree_structure(slow_hawk())
    assert s.parent == (-1, 0, 0, 0, 3)
    assert s.axis == ("x", "x", "y", "x")
    assert s.fixed_rotation == (False,) * 4
    c = tree_structure(chain_vehicle)
    assert c.axis == ("general", "general") and c.fixed_rotation == (True, True)


def test_cache_key_follows_structure_not_numbers():
    hawk = slow_hawk()
    base = cache_key(tree_structure(hawk))
    # other numbers, same structure: heavier fuselage, moved hinge, right wing axis flipped (+x)
    bodies = list(hawk.bodies)
    bodies[0] = dataclasses.replace(bodies[0], mass=0.5)
    rw = bodies[1]
    bodies[1] = dataclasses.replace(rw, joint=dataclasses.replace(rw.joint, origin=(0.05, 0.02, -0.03),
                                                                  axis=(1.0, 0.0, 0.0)))
    same = dataclasses.replace(hawk, bodies=tuple(bodies))
    assert cache_key(tree_structure(same)) == base
    # structural changes: a general axis, a fixed rotation, another parent
    general = list(hawk.bodies)
    general[1] = dataclasses.replace(rw, joint=dataclasses.replace(rw.joint, axis=(-1.0, 0.1, 0.0)))
    tilted = list(hawk.bodies)
    tilted[1] = dataclasses.replace(rw, joint=dataclasses.replace(rw.joint, rpy=(0.1, 0.0, 0.0)))
    reparent = list(hawk.bodies)
    reparent[4] = dataclasses.replace(reparent[4], parent="fuselage")
    keys = {cache_key(tree_structure(dataclasses.replace(hawk, bodies=tuple(b))))
            for b in (general, tilted, reparent)}
    assert base not in keys and len(keys) == 3


# ---------------------------------------------------------------- mass matrix and energy
@pytest.mark.slow
def test_mass_matrix_spd_energy_and_invariance(engine):
    rng = np.random.default_rng(1)
    n = engine.tree.n
    for _ in range(3):
        p, v = random_state(n, rng)
        M = engine.mass_matrix(p)
        assert np.array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0
        T = kinetic_energy_kinematics(engine.tree, p[7:], v)
        assert 0.5 * v @ M @ v == pytest.approx(T, rel=1e-12)
        p2 = p.copy()
        p2[:7] = np.concatenate([rng.normal(size=3), [0.5, -0.5, 0.5, 0.5]])
        np.testing.assert_allclose(engine.mass_matrix(p2), M, rtol=0, atol=1e-15)
    # the vehicle's total mass sits exactly on the translational block
    np.testing.assert_allclose(M[:3, :3], engine.tree.mass.sum() * np.eye(3), rtol=1e-14)


# ---------------------------------------------------------------- Coriolis matrix
def test_mdot_minus_2c_is_skew(engine):
    rng = np.random.default_rng(2)
    for _ in range(2):
        p, v = random_state(engine.tree.n, rng)
        C = engine.coriolis_matrix(p, v)
        S = mass_matrix_rate(engine, p, v) - 2 * C
        scale = np.abs(C).max()
        assert np.abs(S + S.T).max() < 1e-8 * scale
        assert np.abs(S).max() > 1e-3 * scale  # not trivially zero


def test_coriolis_vector_is_boltzmann_hamel(engine):
    """C v equals eq (8): Ṁ v + Σ_k ∂T/∂v_k Γ_k v − Jᵀ ∂T/∂p, with the floating-base Γ_k written out
    (ω × P, ω × H + v × P) and ∂T/∂θ by differences of the kinematics-based energy."""
    rng = np.random.default_rng(3)
    n = engine.tree.n
    p, v = random_state(n, rng)
    M = engine.mass_matrix(p)
    mom = M @ v
    P, H = mom[:3], mom[3:6]
    lin, ang = v[:3], v[3:6]
    expected = mass_matrix_rate(engine, p, v) @ v
    expected[:3] += np.cross(ang, P)
    expected[3:6] += np.cross(ang, H) + np.cross(lin, P)
    h = 1e-6
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        expected[6 + j] -= (kinetic_energy_kinematics(engine.tree, p[7:] + e, v)
                            - kinetic_energy_kinematics(engine.tree, p[7:] - e, v)) / (2 * h)
    Cv = engine.coriolis_vector(p, v)
    np.testing.assert_allclose(Cv, expected, rtol=0, atol=1e-7 * np.abs(expected).max())
    np.testing.assert_allclose(Cv, engine.coriolis_matrix(p, v) @ v, rtol=1e-12, atol=1e-14)


def test_hamel_matrices_match_finite_differences(cache):
    """Γ_k = Jᵀ A_k J of the symbolic derivation against differences of the numeric J⁺(p)."""
    eqs = derive_equations(slow_hawk(), cache_dir=cache)
    n = 4
    rng = np.random.default_rng(4)
    p, _ = random_state(n, rng)

    def jpinv(p):
        Jp = np.zeros((6 + n, 7 + n))
        Jp[:3, :3] = quat_to_matrix(p[3:7]).T
        Jp[3:6, 3:7] = 2 * quat_rate_matrix(p[3:7]).T
        Jp[6:, 7:] = np.eye(n)
        return Jp

    h = 1e-6
    dJp = np.empty((7 + n, 6 + n, 7 + n))  # dJp[j] = ∂J⁺/∂p_j
    for j in range(7 + n):
        e = np.zeros(7 + n)
        e[j] = h
        dJp[j] = (jpinv(p + e) - jpinv(p - e)) / (2 * h)
    J = kinematic_matrix(p, n)
    for k in range(6 + n):
        A = dJp[:, k, :].T - dJp[:, k, :]  # A[i, j] = ∂J⁺_ki/∂p_j − ∂J⁺_kj/∂p_i
        Gamma = np.array(eqs.Gamma[k].tolist(), dtype=float)
        np.testing.assert_allclose(J.T @ A @ J, Gamma, atol=1e-8)


# ---------------------------------------------------------------- single rigid body
def test_single_rigid_body_is_newton_euler():
    eqs = derive_structure(TreeStructure((-1,), (), ()))
    m, hx, hy, hz = eqs.parameters[:4]
    K = sp.Matrix([[eqs.parameters[4], eqs.parameters[7], eqs.parameters[8]],
                   [eqs.parameters[7], eqs.parameters[5], eqs.parameters[9]],
                   [eqs.parameters[8], eqs.parameters[9], eqs.parameters[6]]])
    at_com = {hx: 0, hy: 0, hz: 0}
    vel, w = eqs.v[:3, 0], eqs.v[3:6, 0]
    M = eqs.M.xreplace(at_com)
    assert M == sp.diag(m * sp.eye(3), K)
    # m (v̇ + ω × v) = F and K ω̇ + ω × K ω = moment: the velocity terms of the canonical form
    newton_euler = sp.Matrix.vstack(m * w.cross(vel), w.cross(K * w))
    assert sp.expand(eqs.coriolis_vector.xreplace(at_com) - newton_euler) == sp.zeros(6, 1)
    # gravity: body-frame weight, no moment about the centre of mass; level at rest: [0, 0, -m g, 0, 0, 0]
    eta = eqs.p[3:7, 0]
    E = eqs.E.xreplace(at_com)
    level = {eta[0]: 1, eta[1]: 0, eta[2]: 0, eta[3]: 0}
    assert E.xreplace(level) == sp.Matrix([0, 0, -m * eqs.g, 0, 0, 0])


def test_single_rigid_body_numeric(cache):
    rng = np.random.default_rng(5)
    I = np.array(random_inertia(rng, 0.7))
    body = Body(name="box", mass=0.7, com=(0.0, 0.0, 0.0), inertia=tuple(map(tuple, I)))
    eng = SymbolicEngine(Vehicle(name="box", bodies=(body,)), gravity=0.0, cache_dir=cache, jit=False)
    p, v = random_state(0, rng)
    tau = rng.normal(size=6)
    vd = eng.forward_dynamics(p, v, tau)
    w = v[3:]
    np.testing.assert_allclose(vd[:3], tau[:3] / 0.7 - np.cross(w, v[:3]), rtol=1e-12)
    np.testing.assert_allclose(vd[3:], np.linalg.solve(I, tau[3:] - np.cross(w, I @ w)), rtol=1e-10)


# ---------------------------------------------------------------- gravity
@pytest.mark.slow
def test_gravity_is_potential_gradient(engine):
    rng = np.random.default_rng(6)
    n = engine.tree.n
    p, _ = random_state(n, rng)
    h = 1e-6
    grad = np.empty(7 + n)
    for j in range(7 + n):
        e = np.zeros(7 + n)
        e[j] = h
        grad[j] = (potential_energy(engine.tree, p + e) - potential_energy(engine.tree, p - e)) / (2 * h)
    expected = kinematic_matrix(p, n).T @ grad  # E = Jᵀ (∂V/∂p)ᵀ, on the left-hand side
    E = engine.generalized_gravity(p)
    np.testing.assert_allclose(E, expected, atol=1e-7 * np.abs(expected).max())
    # level at rest: total weight along -z
    p0 = np.zeros(7 + n)
    p0[3] = 1.0
    assert engine.generalized_gravity(p0)[2] == pytest.approx(-engine.tree.mass.sum() * G, rel=1e-13)


# ---------------------------------------------------------------- symbolic vs generated vs numeric
def test_symbolic_matrices_match_generated_code(hawk, cache):
    eqs = derive_equations(slow_hawk(), cache_dir=cache).substitute(slow_hawk(), gravity=G).explicit()
    rng = np.random.default_rng(7)
    p, v = random_state(4, rng)
    state = {s: sp.Float(x) for s, x in zip(list(eqs.p) + list(eqs.v), np.concatenate([p, v]))}

    def num(mat):
        return np.array(mat.xreplace(state).evalf().tolist(), dtype=float)

    np.testing.assert_allclose(num(eqs.M), hawk.mass_matrix(p), rtol=1e-12, atol=1e-15)
    C = hawk.coriolis_matrix(p, v)
    np.testing.assert_allclose(num(eqs.C), C, rtol=1e-10, atol=1e-12 * np.abs(C).max())
    np.testing.assert_allclose(num(eqs.E).ravel(), hawk.generalized_gravity(p), rtol=1e-12, atol=1e-14)
    T = float(eqs.T.xreplace(state))
    assert T == pytest.approx(0.5 * v @ hawk.mass_matrix(p) @ v, rel=1e-12)


def test_agrees_with_numeric_engine(engine):
    num = RecursiveEngine(engine.tree, gravity=G)
    rng = np.random.default_rng(8)
    n = engine.tree.n
    for _ in range(2):
        p, v = random_state(n, rng)
        tau = rng.normal(size=6 + n)
        for name in ("mass_matrix", "generalized_gravity"):
            a, b = getattr(engine, name)(p), getattr(num, name)(p)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.abs(b).max(), err_msg=name)
        for name in ("coriolis_matrix", "coriolis_vector"):
            a, b = getattr(engine, name)(p, v), getattr(num, name)(p, v)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.abs(b).max(), err_msg=name)
        a, b = engine.forward_dynamics(p, v, tau), num.forward_dynamics(p, v, tau)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.abs(b).max())
        np.testing.assert_allclose(engine.inverse_dynamics(p, v, a), tau, atol=1e-10 * np.abs(tau).max())


def test_parameters_are_substituted_at_run_time(hawk, cache):
    """A vehicle with other numbers but the same structure reuses the compiled kernels."""
    derivations = STATS["derivations"] + STATS["generations"]
    heavy = slow_hawk()
    bodies = list(heavy.bodies)
    bodies[1] = dataclasses.replace(bodies[1], mass=0.2, com=(-0.05, 0.25, 0.01))
    heavy = dataclasses.replace(heavy, bodies=tuple(bodies))
    eng = SymbolicEngine(heavy, cache_dir=cache)
    assert STATS["derivations"] + STATS["generations"] == derivations
    assert eng.generated is hawk.generated
    p = np.zeros(11)
    p[3] = 1.0
    p[7] = 0.3
    num = RecursiveEngine(heavy)
    np.testing.assert_allclose(eng.mass_matrix(p), num.mass_matrix(p), atol=1e-12)
    assert not np.allclose(eng.mass_matrix(p), hawk.mass_matrix(p))


# ---------------------------------------------------------------- cache
def test_cache_hit_on_second_construction(hawk, cache):
    start = dict(STATS)
    again = SymbolicEngine(slow_hawk(), cache_dir=cache)  # same process: reused
    assert STATS["memory_hits"] == start["memory_hits"] + 1
    clear_memory_cache()
    fresh = SymbolicEngine(slow_hawk(), cache_dir=cache)  # as a new process would: from disk
    assert STATS["disk_hits"] == start["disk_hits"] + 1
    eqs = derive_equations(slow_hawk(), cache_dir=cache)  # the pickled symbolic equations
    assert STATS["disk_hits"] == start["disk_hits"] + 2
    assert STATS["derivations"] == start["derivations"] and STATS["generations"] == start["generations"]
    assert eqs.structure == tree_structure(slow_hawk())
    p = np.zeros(11)
    p[3] = 1.0
    np.testing.assert_array_equal(fresh.mass_matrix(p), again.mass_matrix(p))
    files = sorted(x.name for x in (cache / "symbolic").iterdir() if x.is_file())
    key = cache_key(tree_structure(slow_hawk()))
    assert {f"eom_{key}.py", f"eom_{key}.pkl", f"eom_{key}.json"} <= set(files)
    assert not [f for f in files if ".tmp" in f]  # atomic writes leave no temporaries


def test_default_cache_dir_honours_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("ORNITHOPTER_CACHE_DIR", str(tmp_path / "c"))
    assert codegen.default_cache_dir() == tmp_path / "c"
    monkeypatch.delenv("ORNITHOPTER_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert codegen.default_cache_dir() == tmp_path / "x" / "ornithopter"


# ---------------------------------------------------------------- user-facing API
def test_latex_and_parameter_values(cache):
    eqs = derive_equations(slow_hawk(), cache_dir=cache)
    tex = eqs.latex(which="E")
    assert tex.startswith("\\begin{align*}") and "\\eta_{0}" in tex and "\\theta_{3}" in tex
    vals = eqs.parameter_values(slow_hawk(), gravity=G)
    assert vals[eqs.parameters[0]] == pytest.approx(slow_hawk().bodies[0].mass)
    assert vals[eqs.g] == pytest.approx(G)
    assert len(parameter_vector(slow_hawk())) == len(eqs.parameters)


def test_bad_state_shape_is_rejected(hawk):
    with pytest.raises(ValueError, match="shape"):
        hawk.mass_matrix(np.zeros(10))


def test_cli_derive_reports_and_writes_latex(hawk, cache, tmp_path, capsys):
    out = tmp_path / "eom.tex"
    assert main(["derive", "--cache-dir", str(cache), "--latex", "--matrices", "ME", "--output", str(out)]) == 0
    text = capsys.readouterr().out
    assert "loaded from the cache" in text and "ops after CSE" in text
    assert out.read_text().startswith("\\begin{align*}")


def test_cli_derive_rejects_bad_matrix_letters(hawk, cache, capsys):
    assert main(["derive", "--cache-dir", str(cache), "--latex", "--matrices", "MX"]) == 2
    assert "--matrices" in capsys.readouterr().err


@pytest.mark.slow
def test_processes_racing_on_one_cache_both_succeed(tmp_path):
    """Two processes deriving the same new structure into one empty cache at once."""
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "from ornithopter.dynamics.codegen import SymbolicEngine\n"
        "from ornithopter.vehicle.random import random_vehicle\n"
        f"e = SymbolicEngine(random_vehicle(3, 2), cache_dir={str(tmp_path)!r}, jit=False)\n"
        "p = np.zeros(8); p[3] = 1.0\n"
        "print(repr(e.mass_matrix(p)[6, 6]))\n"
    )
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert outs[0][0] == outs[1][0]
    files = sorted(x.name for x in (tmp_path / "symbolic").iterdir() if x.is_file())
    assert len(files) == 3 and not [f for f in files if ".tmp" in f]
    # and a third construction loads what they left
    start = STATS["derivations"]
    SymbolicEngine(random_vehicle(3, 2), cache_dir=tmp_path, jit=False)
    assert STATS["derivations"] == start
