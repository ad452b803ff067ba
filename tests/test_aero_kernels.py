"""The strip loop compiled per section model: each model's kernels give exactly the results of the kernels that
take the model from the packed data, and a quasi-steady run compiles none of the other models' loops."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ornithopter.aero import DeLaurier, Environment, QuasiSteady, Wagner
from ornithopter.aero._kernel import (KIND_ANY, KIND_DELAURIER, KIND_QUASI_STEADY, KIND_WAGNER, N_DETAIL,
                                      aero_force, aero_force_field, aero_kernel, kernels, strip_loads)
from ornithopter.dynamics.recursive import NWORK, forward_kinematics
from ornithopter.layout import P_THETA
from ornithopter.vehicle import slow_hawk

SRC = Path(__file__).resolve().parents[1] / "src"


def _states(model, n, rng):
    """Random flight states (p, v) of the model's tree, lag states in equilibrium."""
    nq, nv = model.tree.nq, model.tree.nv
    for _ in range(n):
        q = rng.normal(size=4)
        p = np.concatenate([rng.normal(size=3), q / np.linalg.norm(q), rng.uniform(-0.6, 0.6, nq - 7)])
        v = np.concatenate([[rng.uniform(3.0, 9.0)], rng.normal(scale=1.0, size=5), rng.normal(scale=8.0, size=nv - 6)])
        yield p, v


@pytest.mark.parametrize("cls, kind", [(QuasiSteady, KIND_QUASI_STEADY), (Wagner, KIND_WAGNER),
                                       (DeLaurier, KIND_DELAURIER)])
@pytest.mark.parametrize("wind", [(0.0, 0.0, 0.0), (1.5, -0.5, 0.8)])
def test_each_models_kernels_equal_the_kernels_of_any_model(cls, kind, wind):
    """Force kernel, inspection path (per-strip rows) and Python path of the model's own kind, bit for bit."""
    model = cls(slow_hawk(), environment=Environment(wind_i=wind), n_strips=7)
    assert model._kind == kind
    force, _, inspect = kernels(kind)
    assert force is not aero_force and inspect is not aero_kernel
    data = model._data
    w = np.ascontiguousarray(np.reshape(wind, (1, 3)), dtype=float)
    ns = model.strips.n
    nb = int(model._parent.shape[0])
    rng = np.random.default_rng(3 + kind)
    for p, v in _states(model, 8, rng):
        x = model.initial_state(0.0, p, v)
        x = x + rng.normal(scale=0.1, size=x.shape)  # off equilibrium: the lag-state rates are not zero
        d_any, d_own, d_py = (np.zeros((ns, N_DETAIL)) for _ in range(3))
        ref = aero_kernel(data, p, v, x, w, True, d_any)
        np.testing.assert_array_equal(inspect(data, p, v, x, w, True, d_own), ref)
        np.testing.assert_array_equal(strip_loads(kind, data, p, v, x, w, True, d_py), ref)
        np.testing.assert_array_equal(d_own, d_any)
        np.testing.assert_array_equal(d_py, d_any)
        fast = aero_kernel(data, p, v, x, w, False, d_any)  # the force path (vectorised loop where it applies)
        np.testing.assert_array_equal(strip_loads(kind, data, p, v, x, w, False, d_py), fast)
        W = np.empty((nb, NWORK))
        forward_kinematics(np.ascontiguousarray(model._parent, dtype=np.int64), np.ascontiguousarray(model._tree_f),
                           p[P_THETA:], v, W)
        nv = v.size
        Q_any, Q_own = np.zeros(nv), np.zeros(nv)
        xd_any, xd_own = np.zeros(x.size), np.zeros(x.size)
        aero_force(0.0, p, v, x, data, W, Q_any, xd_any)
        force(0.0, p, v, x, data, W, Q_own, xd_own)
        np.testing.assert_array_equal(Q_own, Q_any)
        np.testing.assert_array_equal(xd_own, xd_any)
        np.testing.assert_allclose(Q_own, fast[:nv], rtol=0, atol=1e-12 * np.max(np.abs(fast)))


@pytest.mark.parametrize("cls, kind", [(QuasiSteady, KIND_QUASI_STEADY), (Wagner, KIND_WAGNER)])
def test_wind_field_kernel_of_each_kind_equals_that_of_any_kind(cls, kind):
    """In a frozen gust field (a wind per strip: the scalar loop), the model's own kernel, bit for bit."""
    from ornithopter.aero.gusts import WindField, one_minus_cosine

    g = one_minus_cosine(start_time=0.0, duration=0.5, velocity=(0.5, 0.0, -1.5), airspeed=5.0)
    field = WindField(gusts=(g,), origin=(-1.0, 0.0, 0.0))
    model = cls(slow_hawk(), n_strips=5)
    _, own, _ = kernels(kind)
    assert own is not aero_force_field
    data = np.concatenate([model._data, field.packed])
    nb = int(model._parent.shape[0])
    rng = np.random.default_rng(11)
    for p, v in _states(model, 5, rng):
        p[:3] = (0.2, 0.1, 0.0)  # inside the gust
        x = model.initial_state(0.0, p, v)
        W = np.empty((nb, NWORK))
        forward_kinematics(np.ascontiguousarray(model._parent, dtype=np.int64), np.ascontiguousarray(model._tree_f),
                           p[P_THETA:], v, W)
        Q_any, Q_own, Q_calm = np.zeros(v.size), np.zeros(v.size), np.zeros(v.size)
        xd_any, xd_own = np.zeros(x.size), np.zeros(x.size)
        aero_force_field(0.0, p, v, x, data, W, Q_any, xd_any)
        own(0.0, p, v, x, data, W, Q_own, xd_own)
        np.testing.assert_array_equal(Q_own, Q_any)
        np.testing.assert_array_equal(xd_own, xd_any)
        kernels(kind)[0](0.0, p, v, x, model._data, W, Q_calm, np.zeros(x.size))
        assert not np.array_equal(Q_calm, Q_own)  # the gust reaches the strips


def test_unknown_kind_takes_the_kernels_of_any_model():
    assert kernels(KIND_ANY) == kernels(99) == (aero_force, aero_force_field, aero_kernel)


_SCRIPT = """
import json, numpy as np
from ornithopter.aero import QuasiSteady
from ornithopter.aero import _kernel as K
from ornithopter.vehicle import slow_hawk
m = QuasiSteady(slow_hawk(), n_strips=5)
m.compiled_kernel()
p = np.concatenate([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], np.zeros(m.tree.nq - 7)])
v = np.zeros(m.tree.nv)
v[0] = 5.0
m.generalized_force(0.0, p, v)
m.evaluate(0.0, p, v)
print(json.dumps({"cores": {str(k): len(c.signatures) for k, c in K._CORES.items()},
                  "any": [len(f.signatures) for f in K.kernels(K.KIND_ANY)],
                  "qs": [len(f.signatures) for f in K.kernels(K.KIND_QUASI_STEADY)]}))
"""


def test_a_quasi_steady_model_compiles_only_its_own_strip_loop(tmp_path):
    """On an empty cache: the quasi-steady loop once (force and inspection paths), no other model's loop."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(SRC))
    out = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["cores"] == {str(KIND_QUASI_STEADY): 1, str(KIND_WAGNER): 0, str(KIND_DELAURIER): 0,
                            str(KIND_ANY): 0}
    assert got["any"] == [0, 0, 0]
    assert got["qs"] == [1, 0, 0]  # the force kernel; the Python paths need no compiled function of their own
