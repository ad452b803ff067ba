"""Griffe extension: a module-level ``#:`` comment above an assignment is that name's docstring.

The package documents its constants the Sphinx way::

    #: ``void(t, p, v, x, params, W, Q, xdot)`` of a force kernel.
    FORCE_SIGNATURE = types.void(...)

Griffe reads only a string literal after the assignment as a docstring, so the
API pages would leave such constants out. This extension (listed under the
mkdocstrings ``extensions`` option in ``mkdocs.yml``) turns the run of ``#:``
lines right above an assignment that has no docstring into its docstring.
"""

from __future__ import annotations

import ast
from typing import Any

import griffe


class CommentDocstrings(griffe.Extension):
    """Take the ``#:`` comment lines above an attribute without a docstring as its docstring."""

    def on_attribute_instance(self, *, node: Any, attr: griffe.Attribute, agent: Any, **kwargs: Any) -> None:
        if attr.docstring is not None or not isinstance(node, ast.AST) or attr.lineno is None:
            return
        code = getattr(agent, "code", None)  # the visited module's source (static analysis only)
        if not code:
            return
        lines = code.splitlines()
        comment = []
        k = attr.lineno - 2  # the line above the assignment (lines are 0-based, lineno 1-based)
        while k >= 0 and lines[k].lstrip().startswith("#:"):
            comment.insert(0, lines[k].lstrip()[2:].strip())
            k -= 1
        if comment:
            attr.docstring = griffe.Docstring("\n".join(comment), lineno=k + 2, endlineno=attr.lineno - 1,
                                              parent=attr)
