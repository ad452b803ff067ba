"""MkDocs hook: publish the repository files that the docs link to outside docs/.

The Markdown pages are written to read well on a repository browser, where a
link such as ``../examples/own_kernels.py`` reaches the example. On the site
those files are not documentation pages, so this hook copies every linked
repository file that exists (examples, benchmark notes, ...) into the site
under ``repo/`` and points the links there. A link to a file that does not
exist is left alone, so ``mkdocs build --strict`` still reports it.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File

_LINK = re.compile(r"(\]\()(\.\./[^)\s#]+)(#[^)\s]*)?(\))")
_PREFIX = "repo"


def _targets(page_uri: str, text: str, docs: Path, root: Path):
    page_dir = posixpath.dirname(page_uri)
    for m in _LINK.finditer(text):
        target = (docs / page_dir / m.group(2)).resolve()
        try:
            rel = target.relative_to(root)
        except ValueError:
            continue
        if target.is_file() and not target.is_relative_to(docs.resolve()):
            yield m, rel.as_posix()


def on_files(files, config):
    docs = Path(config["docs_dir"])
    root = docs.resolve().parent
    seen = set()
    for f in list(files):
        if not f.src_uri.endswith(".md"):
            continue
        text = Path(f.abs_src_path).read_text(encoding="utf-8")
        for _, rel in _targets(f.src_uri, text, docs, root):
            if rel in seen:
                continue
            seen.add(rel)
            files.append(File.generated(config, f"{_PREFIX}/{rel}", abs_src_path=str(root / rel)))
    return files


def on_page_markdown(markdown, page, config, files):
    docs = Path(config["docs_dir"])
    root = docs.resolve().parent
    page_dir = posixpath.dirname(page.file.src_uri)
    out, last = [], 0
    for m, rel in _targets(page.file.src_uri, markdown, docs, root):
        new = posixpath.relpath(f"{_PREFIX}/{rel}", page_dir or ".")
        out.append(markdown[last:m.start()])
        out.append(f"{m.group(1)}{new}{m.group(3) or ''}{m.group(4)}")
        last = m.end()
    out.append(markdown[last:])
    return "".join(out)
