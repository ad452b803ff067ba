"""The documentation: the MkDocs site builds with --strict, the tutorial notebook runs, docstring examples pass."""

from __future__ import annotations

import doctest
import importlib
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import ornithopter

pytestmark = pytest.mark.docs

ROOT = Path(__file__).resolve().parents[1]


def test_site_builds_strict_with_the_api_reference(tmp_path):
    pytest.importorskip("mkdocs", reason="the site needs the 'docs' extra (also in 'test')")
    pytest.importorskip("mkdocstrings", reason="the site needs the 'docs' extra (also in 'test')")
    site = tmp_path / "site"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file",
                           str(ROOT / "mkdocs.yml"), "--site-dir", str(site)],
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for page in ("index.html", "conventions.html", "viewer.html", "exchange.html", "api/viewer.html",
                 "images/flight-view.png", "tutorial.ipynb"):
        assert (site / page).is_file(), page
    api = (site / "api" / "dynamics.html").read_text(encoding="utf-8")
    assert "mass_matrix" in api and "Boltzmann" in api          # generated from the docstrings
    viewer_api = (site / "api" / "viewer.html").read_text(encoding="utf-8")
    assert 'id="ornithopter.viewer.frames.ned_to_scene"' in viewer_api and "scalar last" in viewer_api


def test_tutorial_notebook_runs(tmp_path):
    nbformat = pytest.importorskip("nbformat", reason="the notebook test needs nbformat (in 'test')")
    nbclient = pytest.importorskip("nbclient", reason="the notebook test needs nbclient (in 'test')")
    nb = nbformat.read(ROOT / "docs" / "tutorial.ipynb", as_version=4)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code")   # committed without outputs
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "trim residual" in text and "mean_airspeed_m_s" in text and "flight.html" in text
    assert sum("image/png" in o.get("data", {}) for o in outputs) >= 2       # the two figures


def _modules():
    names = []
    for info in pkgutil.walk_packages(ornithopter.__path__, "ornithopter."):
        if info.name.endswith("__main__"):
            continue
        names.append(info.name)
    return ["ornithopter"] + sorted(names)


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples(name):
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in finder.find(module, name, globs={"__name__": name}):
        if test.examples:
            test.globs.update(vars(module))
            runner.run(test, clear_globs=True)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} docstring example(s) failed in {name}"


def test_docstring_examples_exist():
    finder = doctest.DocTestFinder(exclude_empty=True)
    n = sum(len(t.examples) for name in _modules() for t in finder.find(importlib.import_module(name)))
    assert n >= 5, n
