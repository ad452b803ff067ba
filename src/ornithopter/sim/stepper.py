"""A compiled flight that advances in pieces: the integrator's state resumes between them.

:class:`Stepper` drives the fused compiled right-hand side of a :class:`~ornithopter.sim.Simulator`
with the compiled DOP853 integrator, from one instant to the next (a control step of a
learning environment, a sample-and-hold autopilot). Between two calls of :meth:`Stepper.advance`
the integrator keeps its step size and its state; the caller may change the packed
parameters the compiled kernels read (the joint reference's, the control law's, a force
model's: :meth:`Stepper.parameters`) and then calls :meth:`Stepper.refresh`, which
re-evaluates the derivative at the current instant, so the next step starts from the new
right-hand side. No Python runs per integrator step.

The pieces of a run equal one run of :meth:`Simulator.run <ornithopter.sim.Simulator.run>`
over the same span only up to the integrator's tolerance: each piece ends exactly at its
end instant, which the one run need not step on.
"""

from __future__ import annotations

import numpy as np

from . import _kernels as _fused
from ._context import FlightContext

__all__ = ["Stepper"]

#: Status names of :attr:`Stepper.status`.
STATUS_NAMES = _fused.STATUS_NAMES


_BOUND = {}


def _bound_integrate(named):
    """The compiled piece of a flight with the context's kernels fixed (compile-time constants), and its data fields.

    Calling :func:`~ornithopter.sim._kernels.integrate` from Python with the context tuple
    costs about a millisecond (typing the tuple and unboxing its function values); the bound
    function takes only the data fields, so a short piece costs a few microseconds over
    its integration. Around the integration it does what a piece needs in the same call:
    clears the piece's counters and output instants, re-evaluates the derivative after a
    parameter change (``refresh``), and, when an envelope event stopped the flight, moves
    the state to the event instant; it returns the status code. One bound function is
    compiled per combination of kernels and kept for the process; it releases the GIL, so
    steppers of several flights advance in parallel threads.
    """
    return _fused.bind_kernels(
        named, _BOUND, "bound_piece",
        "refresh, t_bound, t_grid, Yout, Tout, rtol, atol, max_step, y, f, st, env, max_steps, K, Fd, y_old, "
        "y_new, tmp, ev_prev, ev_now",
        [f"st[{_fused.ST_STATUS}] = {_fused.RUNNING}",
         f"st[{_fused.ST_NEXT}] = 0.0",
         f"st[{_fused.ST_WRITTEN}] = 0.0",
         "for i in range(Tout.size):",
         "    Tout[i] = -inf",
         "if refresh:",
         f"    flight_rhs(st[{_fused.ST_T}], y, f, ctx)",
         f"    st[{_fused.ST_NFEV}] += 1.0",
         "integrate(ctx, t_bound, y, f, st, rtol, atol, max_step, t_grid, Yout, Tout, env, max_steps, K, Fd, "
         "y_old, y_new, tmp, ev_prev, ev_now)",
         f"code = int(st[{_fused.ST_STATUS}])",
         f"k = int(st[{_fused.ST_WRITTEN}])",
         f"if code >= {_fused.GROUND} and k > 0:",
         "    for i in range(y.size):",
         "        y[i] = Yout[k - 1, i]",
         f"    st[{_fused.ST_T}] = Tout[k - 1]",
         "return code"],
        {"integrate": _fused.integrate, "flight_rhs": _fused.flight_rhs, "inf": np.inf}, nogil=True)


class Stepper:
    """A resumable compiled integration of one simulator (module documentation).

    Built by :meth:`Simulator.stepper <ornithopter.sim.Simulator.stepper>`.

    Parameters
    ----------
    simulator : Simulator
        With :attr:`~ornithopter.sim.Simulator.compiled` true.
    context : tuple
        Its compiled context (a fresh workspace of its own), as the compiled functions take it.
    y0 : (n_states,) array_like
        Initial integrated state.
    t0 : float [s]
    rtol, atol : float
        Integrator tolerances.
    max_step : float [s]
    envelope : Envelope or None
        Stop conditions (None: only a non-finite state stops).

    Attributes
    ----------
    status : str
        ``"running"`` while the flight may go on, else the reason it stopped
        (``"ground_contact"``, ``"left_envelope_speed"``, ``"left_envelope_pitch"``,
        ``"left_envelope_roll"``, ``"non_finite"``, ``"failed"``).
    """

    def __init__(self, simulator, context, y0, t0: float, *, rtol: float, atol: float, max_step: float,
                 envelope=None):
        self.simulator = simulator
        self._tuple = tuple(context)
        self._ctx = FlightContext(*self._tuple)
        self._integrate, self._data = _bound_integrate(self._ctx)
        self._refresh = False
        self.rtol, self.atol, self.max_step = float(rtol), float(atol), float(max_step)
        self._env = _fused.envelope_array(envelope)
        ny = simulator.n_states
        self._f = np.empty(ny)
        self._scratch = (np.zeros((16, ny)), np.zeros((7, ny)), np.zeros(ny), np.zeros(ny), np.zeros(ny),
                         np.zeros(4), np.zeros(4))
        self._grid = np.full(1, np.inf)
        self._Yout = np.empty((2, ny))
        self._Tout = np.empty(2)
        self.reset(y0, t0)

    def reset(self, y0, t0: float = 0.0) -> None:
        """Start again from ``y0`` at ``t0`` (the integrator chooses its first step afresh)."""
        y = np.array(y0, dtype=float)
        if y.shape != (self.simulator.n_states,):
            raise ValueError(f"y0 must have {self.simulator.n_states} entries, got shape {y.shape}")
        st = np.zeros(8)
        st[_fused.ST_T] = float(t0)
        st[_fused.ST_STATUS] = _fused.RUNNING
        self._y, self._st = y, st
        self._refresh = False
        self._n_samples = 0
        # the compiled call's trailing arguments, fixed until the next reset
        self._fixed = (y, self._f, st, self._env, 1 << 62, *self._scratch, *self._data)

    @property
    def t(self) -> float:
        """float [s]: the current instant."""
        return float(self._st[_fused.ST_T])

    @property
    def y(self) -> np.ndarray:
        """(n_states,) ndarray: the current integrated state (a read-only view)."""
        v = self._y.view()
        v.flags.writeable = False
        return v

    @property
    def status(self) -> str:
        code = int(self._st[_fused.ST_STATUS])
        return "running" if code in (_fused.RUNNING, _fused.COMPLETED) else STATUS_NAMES[code]

    @property
    def nfev(self) -> int:
        """int: right-hand side evaluations so far (since the last :meth:`reset`)."""
        return int(self._st[_fused.ST_NFEV])

    def parameters(self, part: str, index: int = 0) -> np.ndarray:
        """The packed parameters a compiled kernel reads, writable in place between steps.

        Parameters
        ----------
        part : {"reference", "law", "force"}
            The joint reference's, the control law's or a force model's parameters
            (their ``compiled_kernel().params`` as packed when the simulator was built).
        index : int
            Which force model (in the simulator's order), for ``part="force"``.

        Returns
        -------
        (k,) ndarray
            The context's own array: writing to it changes the right-hand side
            from the next :meth:`advance` on (call :meth:`refresh` after writing).
        """
        if part == "reference":
            return self._ctx.ref_params
        if part == "law":
            return self._ctx.law_params
        if part == "force":
            if not 0 <= index < len(self.simulator.force_models):
                raise ValueError(f"force model index {index} out of range 0..{len(self.simulator.force_models) - 1}")
            return getattr(self._ctx, f"force_params_{index}")
        raise ValueError(f"part must be 'reference', 'law' or 'force', got {part!r}")

    def refresh(self) -> None:
        """Re-evaluate the derivative at the current instant (after a change of :meth:`parameters`).

        The evaluation happens at the start of the next :meth:`advance`.
        """
        # done by the next advance, in compiled code, before its first step
        self._refresh = self._st[_fused.ST_STARTED] != 0.0

    def advance(self, t_end: float, samples=None) -> str:
        """Integrate to ``t_end`` (or until the flight stops) and return :attr:`status`.

        Parameters
        ----------
        t_end : float [s]
            Later than :attr:`t`.
        samples : (m,) array_like [s], optional
            Increasing instants in (t, t_end] at which to sample the dense output
            (:attr:`samples` holds them afterwards).
        """
        code = self.advance_code(t_end, samples)
        return "running" if code <= _fused.COMPLETED else STATUS_NAMES[code]

    def advance_code(self, t_end: float, samples=None) -> int:
        """:meth:`advance`, returning the status as its code: 0 or 1 while running, else an index of :data:`STATUS_NAMES`.

        The same integration; the code spares the caller of many short pieces (a control loop)
        the status's name.
        """
        st = self._st
        code = int(st[_fused.ST_STATUS])
        if code > _fused.COMPLETED:
            return code
        t_end = float(t_end)
        if not t_end > st[_fused.ST_T]:
            raise ValueError(f"t_end = {t_end} must be later than the current instant {st[_fused.ST_T]}")
        if samples is None:
            # a grid of one instant never reached: no samples, no dense output (an empty grid would make the
            # integrator write a sample at every step's end)
            grid = self._grid
        else:
            grid = np.ascontiguousarray(samples, dtype=float)
            if grid.size + 2 > self._Tout.size:
                self._Tout = np.empty(grid.size + 2)
                self._Yout = np.empty((grid.size + 2, self._y.size))
        refresh, self._refresh = self._refresh, False
        code = self._integrate(refresh, t_end, grid, self._Yout, self._Tout, self.rtol, self.atol, self.max_step,
                               *self._fixed)
        self._n_samples = int(st[_fused.ST_WRITTEN]) if samples is not None or code >= _fused.GROUND else 0
        return code

    @property
    def samples(self) -> tuple:
        """(T (m,), Y (m, n_states)): the samples of the last :meth:`advance` (copies), the stop instant included."""
        k = self._n_samples
        return self._Tout[:k].copy(), self._Yout[:k].copy()
