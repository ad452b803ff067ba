"""The self-contained 3-D flight page: three.js, the data and the app in one HTML file.

The page needs no network: three.js (bundled inside this package, MIT licence
in ``static/three.LICENSE.txt``) and the flight data are inlined, and a
Content-Security-Policy forbids every fetch, so it works offline and from an
e-mail attachment. It needs a browser with WebGL.
"""

from __future__ import annotations

import html as _html
import json
from functools import lru_cache
from importlib import resources
from pathlib import Path

from .._files import atomic_write_text

__all__: list[str] = []


@lru_cache(maxsize=1)
def three_js_source() -> str:
    """str: the bundled three.js (one IIFE defining the global ``THREE``)."""
    return (resources.files("ornithopter.viewer") / "static" / "three.bundle.min.js").read_text(encoding="utf-8")


@lru_cache(maxsize=1)
def _template() -> str:
    return (resources.files("ornithopter.viewer") / "template.html").read_text(encoding="utf-8")


def _three_version() -> str:
    head = three_js_source()[:200]
    marker = "three.js "
    i = head.find(marker)
    return head[i + len(marker):].split(" ", 1)[0] if i >= 0 else "unknown"


#: str: version of the bundled three.js.
THREE_VERSION = _three_version()


def render_page(scene: dict) -> str:
    """The HTML page drawing ``scene`` (a :func:`~ornithopter.viewer.scene.scene_data` dict)."""
    from .._version import __version__

    data = json.dumps(scene, separators=(",", ":"), allow_nan=False)
    data = data.replace("<", "\\u003c")  # nothing in the data can close the <script> element
    head, rest = _template().split("__THREE__", 1)
    mid, tail = rest.split("__DATA__", 1)
    parts = {
        "__TITLE__": _html.escape(scene.get("title", "ornithopter flight")),
        "__GENERATOR__": _html.escape(f"ornithopter {__version__}, three.js {THREE_VERSION}"),
    }
    for k, val in parts.items():  # the placeholders sit in the head, never inside the inlined blocks
        head = head.replace(k, val)
    return head + three_js_source() + mid + data + tail


def write_page(path, scene: dict) -> Path:
    """Write the page of ``scene`` to ``path`` (atomically); returns the path."""
    path = Path(path)
    atomic_write_text(path, render_page(scene))
    return path
