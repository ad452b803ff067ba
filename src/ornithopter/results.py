"""Result folders that are whole: checked before work, staged, moved into place, sealed by a manifest.

Every command that writes a folder (``simulate``, ``trim``, ``linearize``,
``identify``, ``compare``, ``aero``, ``mass-properties``, ...) goes through
:func:`prepare_output` and :func:`result_set`:

1. **Before any work** :func:`prepare_output` checks the folder: a path that is
   a file, passes through a file, cannot be created or is not writable raises
   :class:`~ornithopter.errors.InputError` naming the path (exit 2 on the
   command line). It also removes what killed runs left behind (their staging
   folders).
2. **While the run works**, its files go into a private staging folder inside
   the target (``DIR/.staging-<run id>/``); the target is not touched, so a run
   that fails or is killed leaves the previous results as they were.
3. **At the end** the set is committed in a few milliseconds: ``manifest.json``
   is removed (the folder is now marked incomplete), the previous set's files
   that the new run does not produce are deleted (with the sets derived from
   it, such as a ``compare`` of the previous flight), the staged files are
   renamed into place, and ``manifest.json`` is written last, listing each
   set's files with size and SHA-256, the run id, the command line, the
   package version and the time.

A reader tells a complete set from a partial or mixed one with
:func:`check_results` (``ornithopter verify DIR`` on the command line):
no manifest means the folder was never completed or a commit was cut short;
a listed file missing, resized or with another hash means it was changed
afterwards; files not listed are reported as not part of any set.

Examples
--------
>>> import tempfile, pathlib
>>> folder = pathlib.Path(tempfile.mkdtemp()) / "run"
>>> out = prepare_output(folder)
>>> with result_set(out, "example") as stage:
...     _ = (stage / "a.txt").write_text("hello")
>>> status = check_results(out)
>>> status.complete, sorted(status.sets["example"].files)
(True, ['a.txt'])
>>> (out / "a.txt").write_text("changed") and None
>>> check_results(out).complete
False
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import errno
import hashlib
import json
import math
import os
import re
import shutil
import sys
import uuid
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

from ._files import atomic_write_text
from .errors import DiskFullError, InputError

__all__ = ["check_results"]

#: Name of the manifest written last into every result folder.
MANIFEST = "manifest.json"
_FORMAT = "ornithopter-results"
_STAGING = ".staging-"
_OWNER = ".owner"
#: Temporaries of :func:`ornithopter._files.atomic_path` (``.<stem>.<8 random>.tmp<suffix>``).
_TEMPORARY = re.compile(r"^\..*\.[A-Za-z0-9_]{8}\.tmp(\.[A-Za-z0-9]+)?$")


# ----------------------------------------------------------------------------------------------- strict JSON

def jsonable(x: Any) -> Any:
    """``x`` with NumPy scalars and arrays as Python numbers and lists, non-finite numbers as ``None``.

    Examples
    --------
    >>> jsonable({"a": np.float64("nan"), "b": np.arange(2), "c": (1.5, float("inf"))})
    {'a': None, 'b': [0, 1], 'c': [1.5, None]}
    """
    if isinstance(x, Mapping):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def to_json(x: Any, **kwargs) -> str:
    """Strict JSON text of ``x`` (RFC 8259: non-finite numbers written as ``null``, never ``NaN``/``Infinity``).

    Keyword arguments go to :func:`json.dumps` (e.g. ``indent=2``).

    Examples
    --------
    >>> to_json({"x": float("nan"), "y": [1.0, np.float32(2.5)]})
    '{"x": null, "y": [1.0, 2.5]}'
    """
    return json.dumps(jsonable(x), allow_nan=False, **kwargs)


# ----------------------------------------------------------------------------------------------- checks before work

_CREATED: list[Path] | None = None   # while discarding_empty_outputs() is active: folders made, deepest first


@contextlib.contextmanager
def discarding_empty_outputs() -> Iterator[None]:
    """Remove, when the block ends, the folders :func:`prepare_output` created in it that are still empty.

    The command line runs each command inside it, so a run refused or failed
    after the check leaves no empty folder behind. Outside such a block
    nothing is recorded.
    """
    global _CREATED
    outer, _CREATED = _CREATED, []
    try:
        yield
    finally:
        created, _CREATED = _CREATED, outer
        for folder in created:
            with contextlib.suppress(OSError):
                folder.rmdir()   # only succeeds when empty


def _os_reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def prepare_output(path: str | os.PathLike, option: str = "--output") -> Path:
    """Check (and create) a result folder before any work; remove leftovers of killed runs.

    Parameters
    ----------
    path : path-like
        The folder. Missing parents are created.
    option : str
        How the user named it (the flag), for the message.

    Returns
    -------
    Path
        The folder, existing and writable.

    Raises
    ------
    InputError
        The path is a file, passes through a file, cannot be created or is not writable.
    """
    folder = Path(path)
    for anc in [folder, *folder.parents]:
        if anc.exists() and not anc.is_dir():
            what = "is a file, not a folder" if anc == folder else f"passes through {anc}, which is a file"
            raise InputError(option, str(folder), f"{what}; give a folder path")
    missing = [a for a in [folder, *folder.parents] if not a.exists()]
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(option, str(folder), f"cannot be created ({_os_reason(exc)})") from None
    if _CREATED is not None:
        _CREATED.extend(missing)   # deepest first
    probe = folder / f"{_STAGING}probe-{uuid.uuid4().hex}"
    try:
        probe.mkdir()
        probe.rmdir()
    except OSError as exc:
        raise InputError(option, str(folder), f"is not writable ({_os_reason(exc)})") from None
    _remove_leftovers(folder)
    return folder


def prepare_output_file(path: str | os.PathLike, option: str = "--output") -> Path:
    """Check before any work that a single output file can be written (its folder exists or can be made).

    Raises
    ------
    InputError
        The path is a folder, passes through a file, or its folder cannot be created or written.
    """
    file = Path(path)
    if file.is_dir():
        raise InputError(option, str(file), "is a folder; give a file name")
    for anc in file.parents:
        if anc.exists() and not anc.is_dir():
            raise InputError(option, str(file), f"passes through {anc}, which is a file")
    try:
        prepare_output(file.parent, option=option)
    except InputError as exc:
        raise InputError(option, str(file), f"its folder {exc.rule}") from None
    return file


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


def _remove_leftovers(folder: Path) -> None:
    """Remove staging folders of runs that are no longer alive, and stray temporaries of atomic writes."""
    for entry in folder.iterdir():
        name = entry.name
        if name.startswith(_STAGING) and entry.is_dir():
            try:
                owner = json.loads((entry / _OWNER).read_text())
                alive = owner.get("host") == os.uname().nodename and _pid_alive(int(owner["pid"]))
            except (OSError, ValueError, KeyError, TypeError):
                alive = False
            if not alive:
                shutil.rmtree(entry, ignore_errors=True)
        elif _TEMPORARY.match(name) and entry.is_file():
            with contextlib.suppress(OSError):
                entry.unlink()


# ----------------------------------------------------------------------------------------------- writing a set

def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _read_manifest(folder: Path) -> dict | None:
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT or not isinstance(doc.get("sets"), dict):
        return None
    return doc


@contextlib.contextmanager
def result_set(folder: str | os.PathLike, name: str, *, depends_on: Mapping[str, str] | None = None,
               inputs: Mapping[str, Any] | None = None) -> Iterator[Path]:
    """Stage a result set and commit it into ``folder`` when the block succeeds.

    Parameters
    ----------
    folder : path-like
        The target folder, already checked by :func:`prepare_output`.
    name : str
        The set's name (the command: ``"simulate"``, ``"compare"``, ...). A new
        set replaces the folder's set of the same name.
    depends_on : mapping, optional
        ``{"set": NAME, "run_id": ID}`` of the set this one was computed from
        (e.g. a comparison of a flight); when that set is replaced, this one is
        removed with it.
    inputs : mapping, optional
        Anything worth recording with the set (scenario, files read); stored in the manifest.

    Yields
    ------
    Path
        The staging folder: write the set's files there (subfolders allowed).
        Nothing reaches ``folder`` unless the block ends without an exception.

    Raises
    ------
    DiskFullError
        The disk (or quota) filled up while the set was staged (the folder's
        results as they were) or committed (the folder marked incomplete), in
        place of the ``OSError`` of the write that failed.
    """
    folder = Path(folder)
    run_id = uuid.uuid4().hex
    stage = folder / f"{_STAGING}{run_id}"
    try:
        try:
            stage.mkdir()
            atomic_write_text(stage / _OWNER, json.dumps({"pid": os.getpid(), "host": os.uname().nodename}))
            yield stage
        except Exception as exc:
            full = _disk_full(exc, folder)
            if full is None:
                raise
            raise DiskFullError(full.errno, _final_name(full.filename, stage, folder),
                                f"nothing of this run was kept and the results already in {folder} are as they "
                                "were") from exc
        (stage / _OWNER).unlink()
        try:
            _commit(folder, stage, name, run_id, depends_on, inputs)
        except OSError as exc:
            full = _disk_full(exc, folder)
            if full is None:
                raise
            raise DiskFullError(full.errno, str(folder / MANIFEST),
                                f"{folder} is marked incomplete (no {MANIFEST}); rerun to replace it") from exc
    finally:
        shutil.rmtree(stage, ignore_errors=True)


#: Free bytes below which a failed write is put down to a full disk, whatever the writer raised (netCDF's
#: HDF5 reports ENOSPC as "NetCDF: HDF error", without the error number).
NEARLY_FULL_BYTES = 1 << 20


def _disk_full(exc: BaseException, folder: Path) -> OSError | None:
    """The ``OSError`` of a full disk behind ``exc``, or one made up when the folder's disk is (nearly) full."""
    full = DiskFullError.cause(exc)
    if full is not None or isinstance(exc, (KeyboardInterrupt, MemoryError)):
        return full
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return None
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), None) if free < NEARLY_FULL_BYTES else None


def _final_name(filename, stage: Path, folder: Path) -> str:
    """The name a staged file (or an atomic write's temporary of it) will have in ``folder``."""
    if not filename:
        return str(folder)
    path = Path(os.fsdecode(filename))
    try:
        rel = path.relative_to(stage)
    except ValueError:
        return str(path)
    if _TEMPORARY.match(rel.name):   # .<stem>.<8 random>.tmp<suffix> -> <stem><suffix>
        stem, _, tail = rel.name[1:].rpartition(".tmp")
        rel = rel.with_name(stem.rsplit(".", 1)[0] + tail)
    return str(folder / rel) if rel.parts else str(folder)


def _commit(folder: Path, stage: Path, name: str, run_id: str, depends_on, inputs) -> None:
    import fcntl

    fd = os.open(folder, os.O_RDONLY)   # runs committing into one folder at once take turns (a lock on the folder)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        _commit_locked(folder, stage, name, run_id, depends_on, inputs)
    finally:
        os.close(fd)


def _commit_locked(folder: Path, stage: Path, name: str, run_id: str, depends_on, inputs) -> None:
    from ._version import __version__

    files = {}
    for p in sorted(stage.rglob("*")):
        if p.is_file():
            rel = p.relative_to(stage).as_posix()
            files[rel] = {"size": p.stat().st_size, "sha256": _sha256(p)}
    old = _read_manifest(folder)
    sets = dict(old["sets"]) if old else {}
    # 1. mark the folder incomplete
    with contextlib.suppress(FileNotFoundError):
        (folder / MANIFEST).unlink()
    # 2. the previous set of this name, and the sets derived from it, leave
    replaced = sets.pop(name, None)
    doomed = set(replaced.get("files", {})) if isinstance(replaced, dict) else set()
    if isinstance(replaced, dict):
        for other, entry in list(sets.items()):
            dep = entry.get("depends_on") if isinstance(entry, dict) else None
            if isinstance(dep, dict) and dep.get("set") == name and dep.get("run_id") == replaced.get("run_id"):
                doomed |= set(entry.get("files", {}))
                del sets[other]
    keep = set(files)
    for s in sets.values():
        keep |= set(s.get("files", {}))
    for rel in sorted(doomed - keep):
        with contextlib.suppress(FileNotFoundError, IsADirectoryError):
            (folder / rel).unlink()
    # 3. the staged files move into place; other sets that listed one of them lose it
    for rel in files:
        dst = folder / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        os.replace(stage / rel, dst)
    for entry in sets.values():
        if isinstance(entry, dict) and isinstance(entry.get("files"), dict):
            for rel in files:
                entry["files"].pop(rel, None)
    # 4. the manifest, last
    sets[name] = {
        "run_id": run_id,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]) if sys.argv and sys.argv[0] else None,
        "version": __version__,
        "depends_on": dict(depends_on) if depends_on else None,
        "inputs": jsonable(dict(inputs)) if inputs else None,
        "files": files,
    }
    atomic_write_text(folder / MANIFEST, to_json({"format": _FORMAT, "version": 1, "sets": sets}, indent=2) + "\n")


def record_file(folder: str | os.PathLike, rel: str, set_name: str) -> None:
    """Record (or re-record) one file already written atomically into a complete folder's set.

    For commands that add or rewrite a single file of an existing result folder
    (``ornithopter animate`` rewriting ``flight.html``): the manifest entry is
    updated so the folder stays verifiable. A folder without a manifest is left as it is.
    """
    folder = Path(folder)
    doc = _read_manifest(folder)
    if doc is None or set_name not in doc["sets"]:
        return
    p = folder / rel
    doc["sets"][set_name].setdefault("files", {})[rel] = {"size": p.stat().st_size, "sha256": _sha256(p)}
    atomic_write_text(folder / MANIFEST, to_json(doc, indent=2) + "\n")


# ----------------------------------------------------------------------------------------------- reading

@dataclasses.dataclass(frozen=True)
class SetStatus:
    """One result set of a folder as found on disk.

    Attributes
    ----------
    name, run_id, created, command : str
        From the manifest.
    files : dict
        ``{relative path: {"size": int, "sha256": str}}`` as recorded.
    problems : list of str
        Files missing, resized or with another hash (empty when the set is whole).
    """

    name: str
    run_id: str
    created: str | None
    command: str | None
    files: dict
    problems: list

    @property
    def complete(self) -> bool:
        """True when every recorded file is there, unchanged."""
        return not self.problems


@dataclasses.dataclass(frozen=True)
class ResultStatus:
    """What :func:`check_results` found in a folder.

    Attributes
    ----------
    folder : Path
    manifest : bool
        Whether a readable ``manifest.json`` is there (none: never completed, or a commit was cut short).
    sets : dict of str to SetStatus
    extra : list of str
        Files present but in no set (left by something else, or by an older run).
    """

    folder: Path
    manifest: bool
    sets: dict
    extra: list

    @property
    def complete(self) -> bool:
        """True when there is a manifest and every set in it is whole."""
        return self.manifest and all(s.complete for s in self.sets.values())

    def describe(self) -> str:
        """A short report, one line per set and one for the rest."""
        if not self.manifest:
            return (f"{self.folder}: incomplete — no {MANIFEST} (the run that wrote it did not finish, "
                    "or this is not a result folder)")
        lines = [f"{self.folder}: {'complete' if self.complete else 'NOT complete'}"]
        for s in self.sets.values():
            state = "complete" if s.complete else "; ".join(s.problems)
            lines.append(f"  {s.name}: {len(s.files)} files, run {s.run_id[:12]} of {s.created}: {state}")
        if self.extra:
            shown = ", ".join(self.extra[:8]) + (" ..." if len(self.extra) > 8 else "")
            lines.append(f"  not part of any set: {shown}")
        return "\n".join(lines)


def check_results(folder: str | os.PathLike, *, hashes: bool = True) -> ResultStatus:
    """Tell a complete result folder from a partial or mixed one.

    Parameters
    ----------
    folder : path-like
    hashes : bool
        Also compare each file's SHA-256 (default); ``False`` checks presence and sizes only.
    """
    folder = Path(folder)
    doc = _read_manifest(folder)
    present = set()
    if folder.is_dir():
        for p in folder.rglob("*"):
            rel = p.relative_to(folder).as_posix()
            if p.is_file() and rel != MANIFEST and not rel.startswith(_STAGING):
                present.add(rel)
    if doc is None:
        return ResultStatus(folder, False, {}, sorted(present))
    sets = {name: _set_status(folder, name, entry, hashes) for name, entry in doc["sets"].items()}
    listed = set().union(*(s.files for s in sets.values()))
    return ResultStatus(folder, True, sets, sorted(present - listed))


def _file_problem(folder: Path, rel: str, meta: Mapping, hashes: bool) -> str | None:
    """What is wrong with one recorded file (missing, resized, changed), or None."""
    p = folder / rel
    if not p.is_file():
        return f"{rel} missing"
    if p.stat().st_size != meta.get("size"):
        return f"{rel} changed size"
    if hashes and _sha256(p) != meta.get("sha256"):
        return f"{rel} changed"
    return None


def _set_status(folder: Path, name: str, entry, hashes: bool) -> SetStatus:
    files = entry.get("files", {}) if isinstance(entry, dict) else {}
    problems = [q for rel, meta in files.items() if (q := _file_problem(folder, rel, meta, hashes)) is not None]
    return SetStatus(name, str(entry.get("run_id", "")), entry.get("created"), entry.get("command"), dict(files),
                     problems)


def check_inputs(folder: str | os.PathLike, files, option: str = "RUN_DIR") -> SetStatus | None:
    """Check before reading that result files of a folder are the ones its run wrote.

    Parameters
    ----------
    folder : path-like
        A result folder.
    files : iterable of str
        The files (relative paths) the reader needs.
    option : str
        How the user named the folder, for the message.

    Returns
    -------
    SetStatus or None
        The set holding the (first) file, or None when the folder has no
        manifest (written by the Python API's lower-level writers, or a commit
        cut short: the caller may say so).

    Raises
    ------
    InputError
        A file is missing, or the folder has a manifest and a file is in none of
        its sets or was changed since it was written.
    """
    folder = Path(folder)
    files = list(files)
    for rel in files:
        if not (folder / rel).is_file():
            raise InputError(option, str(folder), f"has no {rel}")
    doc = _read_manifest(folder)
    if doc is None:
        return None
    holder = None
    for rel in files:   # only the files read are hashed
        owner = next((n for n, e in doc["sets"].items() if isinstance(e, dict) and rel in e.get("files", {})), None)
        if owner is None:
            raise InputError(option, str(folder), f"{rel} is not part of the results recorded in {MANIFEST} "
                             "(left by another run or copied in); rerun the command that writes it")
        entry = doc["sets"][owner]
        problem = _file_problem(folder, rel, entry["files"][rel], hashes=True)
        if problem is not None:
            raise InputError(option, str(folder), f"{problem} since `{owner}` wrote it "
                             f"(run {str(entry.get('run_id', ''))[:12]}); rerun it")
        holder = holder or _set_status(folder, owner, entry, hashes=False)
    return holder
