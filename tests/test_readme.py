"""The Python examples in the README run as written."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.docs

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def test_readme_has_the_two_commands_first():
    text = README.read_text(encoding="utf-8")
    first = re.search(r"```bash\n(.*?)```", text, flags=re.S).group(1).strip().splitlines()
    assert len(first) == 2
    assert first[0].endswith("ornithopter simulate --output out")
    assert "pytest" in first[1]
    ci = (README.parent / ".ci" / "run").read_text(encoding="utf-8")
    assert first[1] in ci  # CI runs exactly the README's test command


def test_readme_python_examples_run(tmp_path, monkeypatch):
    blocks = _python_blocks()
    assert len(blocks) >= 2
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    for code in blocks:
        exec(compile(code, str(README), "exec"), ns)
    M, C, E, model = ns["M"], ns["C"], ns["E"], ns["model"]
    assert M.shape == C.shape == (model.nv, model.nv) and E.shape == (model.nv,)
    np.testing.assert_allclose(M, M.T, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    # level at rest: gravity is the weight along +z on the left-hand side
    assert E[2] == pytest.approx(-0.446 * 9.80665, rel=1e-12)
    np.testing.assert_allclose(E[[0, 1, 3, 5]], 0.0, atol=1e-12)
    run = ns["run"]
    assert abs(run.summary()["mean_airspeed_m_s"] - 5.0) < 1e-3
    assert (tmp_path / "states.png").stat().st_size > 10_000
