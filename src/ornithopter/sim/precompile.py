"""Compile the integrator in a second process while a first run compiles its force kernels.

On a fresh install (an empty Numba disk cache) the main job spends most of
its time compiling, and Numba's compiler holds the interpreter lock: the
kernels of one process compile one after another, on one core. The
integrator (:func:`~ornithopter.sim._kernels.integrate`, with the fused
right-hand side and the dynamics kernels it calls) and the recorder
(:func:`~ornithopter.sim._kernels.record_outputs`) do not depend on the
scenario: their signatures are fixed by the context's type. So when they are
not in the disk cache yet, :func:`start` launches a child interpreter that
compiles them (``cache=True``: it writes the disk cache) while this process
compiles the scenario's own kernels (the control law's at import, the force
models' when the simulator is built); this process then waits for the child
and loads the integrator and the recorder from the cache instead of
compiling them.

The child compiles exactly what this process would, with the same Numba and
the same sources, so the machine code, and every output, is the same; only
the time differs. Numba writes each cache file to a temporary name and
renames it into place, and this process reads a function's cache index anew
each time it looks a function up, so it finds what the child wrote. Two
processes writing *different* signatures of one function at once could mix
up the function's numbered data files; the child therefore waits for
:meth:`ParallelCompile.release` (called once the control law's kernels,
which call the same small dynamics kernels, are compiled) before it compiles
the integrator, and before that compiles the recorder only, which shares no
callee with a control law or a force model except under the same signature.
If the child fails, is killed or takes too long, this process compiles what
is missing itself: never a different result, only the first run's time.

Off (no child, the run as without this module) when:

* the environment variable ``ORNITHOPTER_PARALLEL_COMPILE`` is ``0``
  (``false``, ``no``, ``off``);
* the integrator and the recorder are both in the disk cache already
  (a second run), or compiled in this process;
* the disk cache cannot be written (a read-only cache folder) or Numba's JIT
  is disabled (``NUMBA_DISABLE_JIT``);
* fewer than two CPU cores are available to this process.

.. code-block:: python

    from ornithopter.sim.precompile import start

    with start() as warm:            # a child only on a cold cache
        ...                          # compile this process's own kernels
        warm.release()               # the child may compile the integrator now
        ...
        warm.join()                  # before the first flight
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading

__all__ = ["ENV_VAR", "JOIN_TIMEOUT", "ParallelCompile", "cold_kernels", "enabled", "start"]

#: Environment variable that switches the parallel compile off (``0``, ``false``, ``no``, ``off``).
ENV_VAR = "ORNITHOPTER_PARALLEL_COMPILE"
#: Longest wait for the child [s]; then it is killed and this process compiles what is missing.
JOIN_TIMEOUT = 600.0

_OFF = ("0", "false", "no", "off")

#: The child's program: compile the recorder, wait for the parent's word (a line on stdin), compile the
#: integrator. A second read of stdin ends at the parent's exit or when it closes the pipe: the child
#: then stops at once (no compiler left running after its parent).
CHILD_CODE = """
import os, sys, threading
sys.path.insert(0, {root!r})
go = threading.Event()
def watch():
    if sys.stdin.readline():
        go.set()
        sys.stdin.readline()
    os._exit(3)
threading.Thread(target=watch, daemon=True).start()
from ornithopter.sim import _kernels as K
K.ready(K.record_outputs)
go.wait()
K.ready(K.integrate)
"""


def enabled() -> bool:
    """bool: the parallel compile is allowed here (environment variable, JIT on, two cores or more)."""
    if os.environ.get(ENV_VAR, "").strip().lower() in _OFF:
        return False
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    if cores < 2:
        return False
    from numba.core import config

    return not config.DISABLE_JIT


def _cold(dispatcher) -> bool | None:
    """True if ``dispatcher`` has no overload in memory nor in its (writable) disk cache; None if unknown."""
    try:
        cache = dispatcher._cache
        index = cache._cache_file
        locator = cache._impl.locator
    except AttributeError:   # no dispatcher (JIT disabled) or no disk cache (cache=False): nothing to share
        return None
    try:
        locator.ensure_cache_path()   # creates the folder, writes and removes a temporary file
        if dispatcher.overloads:
            return False
        return not index._load_index()   # {} when absent, stale (source changed) or of another Numba
    except Exception:   # unwritable or unreadable cache: leave the run as it is
        return None


def cold_kernels() -> list | None:
    """The dispatchers the child would compile that are not cached yet; None if the cache cannot be shared.

    Reads each function's cache index (a small file), compiles nothing.
    """
    from . import _kernels

    out = []
    for dispatcher in (_kernels.record_outputs, _kernels.integrate):
        cold = _cold(dispatcher)
        if cold is None:
            return None
        if cold:
            out.append(dispatcher)
    return out


class ParallelCompile:
    """The child that compiles the integrator and the recorder into the disk cache (or none).

    A context manager: on leaving it the child is joined if it was released and
    finished, else stopped (killed and waited for), so no process outlives the
    ``with`` block, on an error or an interrupt too.

    Attributes
    ----------
    process : subprocess.Popen or None
        The child; None when the parallel compile is off or not needed.
    returncode : int or None
        The child's exit status once joined (0: it compiled both), None before or without a child.
    """

    def __init__(self, process=None):
        self.process = process
        self.returncode = None
        self._released = False

    @property
    def started(self) -> bool:
        """bool: a child was started."""
        return self.process is not None

    def release(self) -> None:
        """Let the child go on to the integrator (this process's control-law kernels are compiled)."""
        if self.process is None or self._released:
            return
        self._released = True
        try:
            self.process.stdin.write(b"go\n")
            self.process.stdin.flush()
        except OSError:   # the child is gone already: join() finds its status
            pass

    def join(self, timeout: float = JOIN_TIMEOUT) -> bool:
        """Wait for the child (at most ``timeout`` [s], then stop it); True if it compiled everything."""
        if self.process is None:
            return False
        self.release()
        try:
            self.returncode = self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.stop()
        self._close_pipe()
        return self.returncode == 0

    def stop(self) -> None:
        """Kill the child if it still runs and wait for it (its unfinished work is lost, the cache intact)."""
        if self.process is None:
            return
        if self.process.poll() is None:
            self.process.kill()
        self.returncode = self.process.wait()
        self._close_pipe()

    def _close_pipe(self) -> None:
        if self.process.stdin is not None and not self.process.stdin.closed:
            try:
                self.process.stdin.close()
            except OSError:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.process is not None:
            if exc[0] is None and self._released and self.returncode is None:
                self.join()
            else:
                self.stop()
        return False


_LOCK = threading.Lock()


def start() -> ParallelCompile:
    """Start the child if the integrator or the recorder is not cached and the parallel compile is on.

    Returns
    -------
    ParallelCompile
        Use it as a context manager; call :meth:`~ParallelCompile.release` once this process's
        control-law kernels are compiled and :meth:`~ParallelCompile.join` before the first flight.
        Without a child (off, or everything cached) its methods do nothing.
    """
    with _LOCK:
        if not enabled():
            return ParallelCompile()
        cold = cold_kernels()
        if not cold:
            return ParallelCompile()
        # the folder holding this package (ornithopter/sim/precompile.py): the child imports the same sources
        root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        try:
            process = subprocess.Popen([sys.executable, "-c", CHILD_CODE.format(root=root)],
                                       stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                       stderr=subprocess.DEVNULL, close_fds=True)
        except OSError:
            return ParallelCompile()
        return ParallelCompile(process)
