"""The fused compiled right-hand side of a flight and the compiled DOP853 integrator that drives it.

:func:`flight_rhs` evaluates ẏ for y = [p, v, x_f, W_joint, W_ext] from the flight's
context (:class:`~ornithopter.sim._context.FlightContext`, built by
:func:`~ornithopter.sim._context.flight_context` and read here by field name)
holding the packed tree, the preallocated workspace, and the kernels and
packed parameters of the joint reference, the control law and up to
:data:`FORCE_SLOTS` force models, passed as first-class function values of the
signatures in :mod:`ornithopter.protocols` (so one compiled, cached right-hand
side serves any combination of kernels). One kinematics pass per
evaluation fills the workspace that CRBA, RNEA and the force kernels read.

:func:`integrate` is the Dormand–Prince 8(5,3) method (coefficients in
:mod:`ornithopter.sim._dop853`) with SciPy's step-size control, error norm,
initial step and 7th-order dense output, the envelope events located on the
dense output, and the uniform output grid; it runs a given number of steps and
returns, so a caller can resume it (a progress bar) without changing the step
sequence. No Python runs per step or per evaluation.

The functions that take the context keep one explicit signature each but
are compiled, or loaded from Numba's disk cache, at first use
(:func:`ready`, called by :func:`entry_point` and :func:`bind_kernels`), not
at import: a process compiles only what it runs (the main job never calls
:func:`flight_rhs` or :func:`repeat_rhs`). No helper of :func:`integrate`
calls the right-hand side: Numba compiles a copy of a called function into
each caller.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from ..dynamics.kinematic_equation import position_derivative_into
from ..dynamics.recursive import (crba_ws, forward_kinematics, quat_rotation, rnea_ws, tree_factor,
                                  tree_substitute)
from ..layout import P_ETA, P_THETA, P_Z, V_THETA, V_U, V_V, V_W
from ..protocols import FORCE_SIGNATURE
from . import _dop853 as _dop
from ._context import CONTEXT, FIELDS, FORCE_SLOTS, KERNEL_FIELDS, FlightContext

__all__ = ["flight_rhs", "integrate", "record_outputs", "record", "RHS_FUNCTION", "NAMED_CONTEXT", "repeat_rhs", "ready", "bind_rhs", "bind_kernels", "entry_point",
           "envelope_array", "no_force", "CONTEXT",
           "FORCE_SLOTS", "STATUS_NAMES",
           "ST_T", "ST_NEXT", "ST_NFEV", "ST_WRITTEN", "ST_STATUS", "ENV_ON", "ENV_MIN_ALTITUDE", "ENV_MAX_SPEED", "ENV_MAX_PITCH",
           "ENV_MAX_ROLL"]

_A1 = types.float64[::1]
_A2 = types.float64[:, ::1]

_LAZY = {}
_LAZY_LOCK = threading.Lock()


def _lazy(signature, **options):
    """``njit(signature, cache=True, **options)``, compiled (or loaded from the cache) at first use, not at import.

    The function keeps exactly one signature, as with an eager signature, but a
    process that never calls it never compiles or loads it (:func:`ready`).
    """
    def decorate(func):
        dispatcher = njit(cache=True, **options)(func)
        _LAZY[dispatcher] = signature
        return dispatcher

    return decorate


def ready(dispatcher):
    """``dispatcher`` with its one signature compiled (or loaded from the cache), and no other to come.

    Call it before a function of this module is called from Python or typed
    into another compiled function; :func:`entry_point` and
    :func:`bind_kernels` do.
    """
    if any(lazy is dispatcher for lazy in list(_LAZY)):
        with _LAZY_LOCK:
            signature = _LAZY.get(dispatcher)
            if signature is not None:
                dispatcher.compile(signature)
                dispatcher.disable_compile()
                del _LAZY[dispatcher]
    return dispatcher

#: Slots of the integrator state ``st`` (8,) of :func:`integrate`: time [s], step size [s], evaluations,
#: next output sample, samples written, status code, accepted steps, started (0 before the first call).
ST_T, ST_H, ST_NFEV, ST_NEXT, ST_WRITTEN, ST_STATUS, ST_STEPS, ST_STARTED = range(8)
#: Slots of the envelope ``env`` (5,) of :func:`integrate`: enabled (1.0) or not (0.0), min altitude [m],
#: max speed [m/s], max |pitch| [rad], max |roll| [rad].
ENV_ON, ENV_MIN_ALTITUDE, ENV_MAX_SPEED, ENV_MAX_PITCH, ENV_MAX_ROLL = range(5)


def envelope_array(envelope) -> np.ndarray:
    """The envelope ``env`` (5,) of :func:`integrate` for an :class:`~ornithopter.sim.Envelope` (off for None)."""
    env = np.zeros(5)
    if envelope is not None:
        env[ENV_ON] = 1.0
        env[ENV_MIN_ALTITUDE] = envelope.min_altitude
        env[ENV_MAX_SPEED] = envelope.max_speed
        env[ENV_MAX_PITCH] = envelope.max_pitch
        env[ENV_MAX_ROLL] = envelope.max_roll
    return env

#: Status codes of :func:`integrate`.
RUNNING, COMPLETED, NON_FINITE, FAILED, GROUND, SPEED, PITCH, ROLL = range(8)
STATUS_NAMES = ("running", "completed", "non_finite", "failed", "ground_contact", "left_envelope_speed",
                "left_envelope_pitch", "left_envelope_roll")


@intrinsic
def _borrowed(typingctx, ctx):
    """The context tuple with each array a borrowed view: the same data, shape and strides, no reference count.

    Reading an array from the context, slicing it or passing it to a kernel
    increments and decrements its reference count, an atomic instruction (a
    full memory barrier on x86) each: about a hundred per evaluation of the
    right-hand side, a sixth of its time. The views carry no meminfo (as from
    ``numba.carray``), so those updates test a null pointer and return. Valid
    while ``ctx`` is, so only for use inside the compiled function that
    received ``ctx``, during that call.
    """
    def codegen(context, builder, sig, args):
        out = args[0]
        for i, typ in enumerate(sig.args[0].types):
            if isinstance(typ, types.Array):
                ary = context.make_array(typ)(context, builder, value=builder.extract_value(out, i))
                ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
                ary.parent = cgutils.get_null_value(ary.parent.type)
                out = builder.insert_value(out, ary._getvalue(), i)
        return out

    return ctx(ctx), codegen


@njit(FORCE_SIGNATURE, cache=True)
def no_force(t, p, v, x, params, W, Q, xdot):
    """Force kernel of an empty slot: adds nothing."""
    return


@njit(cache=True, _nrt=False)
def _rhs(t, y, dy, c):
    """:func:`flight_rhs` on the named context ``c`` (a :class:`FlightContext`), built once per call from Python.

    Compiled without reference counting (Numba's ``_nrt=False``, inherited by the functions it calls):
    neither it nor its callees allocate, and every array it touches belongs to the caller for the whole
    call. The kernels it calls through the context are compiled on their own; their callers pass the
    context through :func:`_borrowed`, so those kernels' reference counts are no-ops too.
    """
    # Every field is read once into a local here, in the first block, and ``c`` is not used after it.
    nq = c.nq
    nv = c.nv
    nf = c.nf
    prescribed = c.prescribed
    gravity = c.gravity
    quaternion_gain = c.quaternion_gain
    parent = c.parent
    geom = c.geom
    inertia = c.inertia
    ref_kernel = c.ref_kernel
    ref_params = c.ref_params
    law_kernel = c.law_kernel
    law_params = c.law_params
    force_kernel_0 = c.force_kernel_0
    force_params_0 = c.force_params_0
    force_kernel_1 = c.force_kernel_1
    force_params_1 = c.force_params_1
    force_kernel_2 = c.force_kernel_2
    force_params_2 = c.force_params_2
    force_offset_0 = c.force_offset_0
    force_size_0 = c.force_size_0
    force_offset_1 = c.force_offset_1
    force_size_1 = c.force_size_1
    force_offset_2 = c.force_offset_2
    force_size_2 = c.force_size_2
    W = c.W
    Ic = c.Ic
    M = c.M
    Ms = c.Ms
    Acc = c.Acc
    F = c.F
    h = c.h
    tau = c.tau
    Q = c.Q
    ref = c.ref
    pn = c.p
    vn = c.v
    zero = c.zero
    b = c.b
    n = nq - P_THETA
    for k in range(nq):
        pn[k] = y[k]
    for k in range(nv):
        vn[k] = y[nq + k]
    position_derivative_into(pn, vn, quaternion_gain, dy[:nq])
    nrm = math.sqrt(pn[P_ETA] * pn[P_ETA] + pn[P_ETA + 1] * pn[P_ETA + 1] + pn[P_ETA + 2] * pn[P_ETA + 2]
                    + pn[P_ETA + 3] * pn[P_ETA + 3])
    for k in range(P_ETA, P_ETA + 4):
        pn[k] /= nrm
    ref_kernel(t, ref_params, ref)
    if prescribed:  # prescribed motion: joints on the reference
        for k in range(n):
            pn[P_THETA + k] = ref[0, k]
            vn[V_THETA + k] = ref[1, k]
            dy[P_THETA + k] = ref[1, k]
    forward_kinematics(parent, geom, pn[P_THETA:], vn, W)
    crba_ws(parent, geom, inertia, W, M, Ic)
    rnea_ws(parent, geom, inertia, W, pn, vn, zero, gravity, h, Acc, F)
    for i in range(nv):
        for j in range(i + 1):  # the lower triangle, what the solve reads
            Ms[i, j] = M[i, j]
    # factored now, not after the law: its chain of divisions overlaps the force kernels' work
    tree_factor(parent, Ms, nv)
    for i in range(nv):
        Q[i] = 0.0
    x0 = nq + nv
    if force_offset_0 >= 0:  # an empty slot (offset -1) is not called
        o = x0 + force_offset_0
        e = o + force_size_0
        force_kernel_0(t, pn, vn, y[o:e], force_params_0, W, Q, dy[o:e])
    if force_offset_1 >= 0:
        o = x0 + force_offset_1
        e = o + force_size_1
        force_kernel_1(t, pn, vn, y[o:e], force_params_1, W, Q, dy[o:e])
    if force_offset_2 >= 0:
        o = x0 + force_offset_2
        e = o + force_size_2
        force_kernel_2(t, pn, vn, y[o:e], force_params_2, W, Q, dy[o:e])
    for i in range(nv):
        h[i] -= Q[i]
    law_kernel(t, pn, vn, ref, law_params, M, h, tau)
    for i in range(nv):
        b[i] = tau[i] - h[i]
    tree_substitute(parent, Ms, b, nv)
    wj = 0.0
    we = 0.0
    for i in range(nv):
        dy[nq + i] = b[i]
        we += Q[i] * vn[i]
    for k in range(n):
        wj += tau[V_THETA + k] * vn[V_THETA + k]
    dy[nq + nv + nf] = wj
    dy[nq + nv + nf + 1] = we


@_lazy(types.void(types.float64, _A1, _A1, CONTEXT))
def flight_rhs(t, y, dy, ctx):
    """ẏ of y = [p, v, x_f, W_joint, W_ext] into ``dy``; ``ctx`` the tuple of a :class:`FlightContext`."""
    _rhs(t, y, dy, FlightContext(*_borrowed(ctx)))


# ---------------------------------------------------------------------------
# DOP853 (Hairer, Nørsett & Wanner; coefficients in _dop853, step control as in SciPy)

_NS = _dop.N_STAGES
_A = np.ascontiguousarray(_dop.A[:_NS, :_NS])
_B = np.ascontiguousarray(_dop.B)
_C = np.ascontiguousarray(_dop.C[:_NS])
_E3 = np.ascontiguousarray(_dop.E3)
_E5 = np.ascontiguousarray(_dop.E5)
_D = np.ascontiguousarray(_dop.D)
_A_EXTRA = np.ascontiguousarray(_dop.A[_NS + 1:])
_C_EXTRA = np.ascontiguousarray(_dop.C[_NS + 1:])
_NSX = _dop.N_STAGES_EXTENDED
_NPOW = _dop.INTERPOLATOR_POWER
_SAFETY = 0.9
_MIN_FACTOR = 0.2
_MAX_FACTOR = 10.0
_EXPONENT = -1.0 / 8.0  # error estimator order 7


@njit(cache=True)
def _rms(x, scale):
    s = 0.0
    for i in range(x.size):
        r = x[i] / scale[i]
        s += r * r
    return math.sqrt(s / x.size)


@njit(cache=True)
def _finite(x):
    s = 0.0
    for i in range(x.size):
        s += x[i]
    return math.isfinite(s)


@njit(cache=True)
def _event_values(env, y, nq, out):
    """Envelope functions (positive inside): altitude, speed, pitch, roll."""
    out[0] = -y[P_Z] - env[ENV_MIN_ALTITUDE]
    out[1] = env[ENV_MAX_SPEED] - math.sqrt(y[nq + V_U] ** 2 + y[nq + V_V] ** 2 + y[nq + V_W] ** 2)
    w, x, yy, z = y[P_ETA], y[P_ETA + 1], y[P_ETA + 2], y[P_ETA + 3]
    s = 2.0 * (x * z - w * yy) / (w * w + x * x + yy * yy + z * z)
    out[2] = env[ENV_MAX_PITCH] - abs(math.asin(min(1.0, max(-1.0, s))))
    out[3] = env[ENV_MAX_ROLL] - abs(math.atan2(2.0 * (yy * z + w * x), w * w - x * x - yy * yy + z * z))


@njit(cache=True)
def _dense_eval(Fd, y_old, t_old, h, t, out):
    x = (t - t_old) / h
    ny = y_old.size
    for i in range(ny):
        out[i] = 0.0
    for j in range(_NPOW):
        r = Fd[_NPOW - 1 - j]
        if j % 2 == 0:
            for i in range(ny):
                out[i] = (out[i] + r[i]) * x
        else:
            for i in range(ny):
                out[i] = (out[i] + r[i]) * (1.0 - x)
    for i in range(ny):
        out[i] += y_old[i]


@njit(cache=True)
def _column_sum(K, a, m, out):
    """``out = Σ_{j < m} a[j] K[j]``: the stages' combination with the coefficients ``a``.

    The sum runs by columns, vectorised across the state; each element's sum takes the same terms in the
    same order (j = 0, 1, ...) as a sum along its row would.
    """
    for i in range(out.size):
        out[i] = 0.0
    for j in range(m):
        aj = a[j]
        for i in range(out.size):
            out[i] += K[j, i] * aj


@njit(cache=True)
def _stage_point(K, y, h, a, m, out):
    """``out = y + h Σ_{j < m} a[j] K[j]``: a stage's state, or the step's result with the weights."""
    _column_sum(K, a, m, out)
    for i in range(y.size):
        out[i] = y[i] + out[i] * h


@njit(cache=True)
def _dense_stage(K, y_old, h, s, tmp):
    """The state ``tmp`` at which extra stage ``s`` (0, 1, 2) of the dense output evaluates the right-hand side."""
    _stage_point(K, y_old, h, _A_EXTRA[s], _NS + 1 + s, tmp)


@njit(cache=True)
def _dense_coefficients(K, Fd, y_old, y, f, h):
    """The 7th-order interpolant coefficients ``Fd`` of the last step, its extra stages in ``K``."""
    ny = y.size
    for i in range(ny):
        dy = y[i] - y_old[i]
        Fd[0, i] = dy
        Fd[1, i] = h * K[0, i] - dy
        Fd[2, i] = 2.0 * dy - h * (f[i] + K[0, i])
    for r in range(_D.shape[0]):
        row = Fd[3 + r]
        _column_sum(K, _D[r], _NSX, row)
        for i in range(ny):
            row[i] = h * row[i]


@_lazy(types.void(CONTEXT, types.float64, _A1, _A1, _A1, types.float64, types.float64, types.float64, _A1, _A2,
                  _A1, _A1, types.int64, _A2, _A2, _A1, _A1, _A1, _A1, _A1),
       nogil=True)
def integrate(ctx, t_bound, y, f, st, rtol, atol, max_step, t_grid, Yout, Tout, env, max_steps, K, Fd, y_old,
              y_new, tmp, ev_prev, ev_now):
    """Advance the flight by up to ``max_steps`` accepted DOP853 steps (resumable).

    Parameters
    ----------
    ctx : CONTEXT
    t_bound : float [s]
    y, f : (ny,) ndarray, in/out
        Current state and its derivative (``f`` is computed on the first call).
    st : (8,) ndarray, in/out
        ``[t, h_abs, nfev, k_next, n_written, status, steps, started]``.
    rtol, atol, max_step : float
    t_grid : (N,) ndarray
        Output instants; samples go to ``Tout``/``Yout`` rows ``n_written...``. Empty: a sample at the
        end of every accepted step instead (no dense output but for events), so ``Yout`` needs
        ``max_steps + 2`` rows beyond those written.
    Yout : (N + 2, ny) ndarray, Tout : (N + 2,) ndarray, out
    env : (5,) ndarray
        ``[enabled, min_altitude, max_speed, max_pitch, max_roll]``.
    max_steps : int
    K, Fd, y_old, y_new, tmp, ev_prev, ev_now : scratch
        (16, ny), (7, ny), (ny,) ×3, (4,) ×2.
    """
    ny = y.size
    c = FlightContext(*_borrowed(ctx))
    nq = c.nq
    t = st[ST_T]
    h_abs = st[ST_H]
    nfev = int(st[ST_NFEV])
    k_next = int(st[ST_NEXT])
    n_out = int(st[ST_WRITTEN])
    status = int(st[ST_STATUS])
    n_grid = t_grid.size
    use_env = env[ENV_ON] != 0.0
    if st[ST_STARTED] == 0.0:  # first call: derivative, initial step, first sample and events at the start
        _rhs(t, y, f, c)
        nfev += 1
        st[ST_STARTED] = 1.0
        if not _finite(f):
            status = NON_FINITE
        else:
            interval = abs(t_bound - t)
            for i in range(ny):
                tmp[i] = atol + abs(y[i]) * rtol
            d0 = _rms(y, tmp)
            d1 = _rms(f, tmp)
            h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
            h0 = min(h0, interval)
            for i in range(ny):
                y_new[i] = y[i] + h0 * f[i]
            _rhs(t + h0, y_new, K[1], c)
            nfev += 1
            for i in range(ny):
                K[2, i] = K[1, i] - f[i]
            d2 = _rms(K[2], tmp) / h0
            if d1 <= 1e-15 and d2 <= 1e-15:
                h1 = max(1e-6, h0 * 1e-3)
            else:
                h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
            h_abs = min(100 * h0, h1, interval, max_step)
        if use_env:
            _event_values(env, y, nq, ev_prev)
    steps = 0
    while status == RUNNING and steps < max_steps:
        if t == t_bound:
            status = COMPLETED
            break
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h_abs > max_step:
            h_abs = max_step
        elif h_abs < min_step:
            h_abs = min_step
        accepted = False
        rejected = False
        h = 0.0
        t_new = t
        while not accepted:
            if h_abs < min_step:
                status = FAILED
                break
            t_new = t + h_abs
            if t_new - t_bound > 0:
                t_new = t_bound
            h = t_new - t
            h_abs = abs(h)
            for i in range(ny):
                K[0, i] = f[i]
            for s in range(1, _NS):
                _stage_point(K, y, h, _A[s], s, tmp)
                _rhs(t + _C[s] * h, tmp, K[s], c)
                nfev += 1
            _stage_point(K, y, h, _B, _NS, y_new)
            _rhs(t + h, y_new, K[_NS], c)
            nfev += 1
            if not _finite(K[_NS]) or not _finite(y_new):
                status = NON_FINITE
                break
            # the two error estimates by columns into the dense output's rows of K (free until its stages)
            a5 = K[_NS + 1]
            a3 = K[_NS + 2]
            for i in range(ny):
                a5[i] = 0.0
                a3[i] = 0.0
            for j in range(_NS + 1):  # both estimates in one pass over the stages (each as _column_sum forms it)
                c5 = _E5[j]
                c3 = _E3[j]
                for i in range(ny):
                    a5[i] += K[j, i] * c5
                    a3[i] += K[j, i] * c3
            e5 = 0.0
            e3 = 0.0
            for i in range(ny):
                sc = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                e5 += (a5[i] / sc) ** 2
                e3 += (a3[i] / sc) ** 2
            if e5 == 0.0 and e3 == 0.0:
                err = 0.0
            else:
                err = h_abs * e5 / math.sqrt((e5 + 0.01 * e3) * ny)
            if err < 1.0:
                if err == 0.0:
                    factor = _MAX_FACTOR
                else:
                    factor = min(_MAX_FACTOR, _SAFETY * err ** _EXPONENT)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                accepted = True
            else:
                h_abs *= max(_MIN_FACTOR, _SAFETY * err ** _EXPONENT)
                rejected = True
        if not accepted:
            if status == RUNNING:
                status = FAILED
            break
        steps += 1
        t_old = t
        for i in range(ny):
            y_old[i] = y[i]
            y[i] = y_new[i]
            f[i] = K[_NS, i]
        t = t_new
        # events, located on the dense output
        dense = False
        t_end = t
        hit = -1
        if use_env:
            _event_values(env, y, nq, ev_now)
            for e in range(4):
                a = ev_prev[e]
                bb = ev_now[e]
                if (bb < 0.0 and a >= 0.0) or (bb == 0.0 and a > 0.0):
                    if not dense:  # the dense output's three extra stages (the right-hand side called
                        # here, not in a helper: a helper calling it would hold a copy of its compiled code)
                        for s in range(_NSX - _NS - 1):
                            _dense_stage(K, y_old, h, s, tmp)
                            _rhs(t_old + _C_EXTRA[s] * h, tmp, K[_NS + 1 + s], c)
                        _dense_coefficients(K, Fd, y_old, y, f, h)
                        nfev += 3
                        dense = True
                    if bb == 0.0:
                        tc = t
                    elif a == 0.0:
                        tc = t_old
                    else:
                        lo = t_old
                        hi = t
                        while hi - lo > 1e-12:
                            mid = 0.5 * (lo + hi)
                            _dense_eval(Fd, y_old, t_old, h, mid, tmp)
                            _event_values(env, tmp, nq, ev_now)
                            if ev_now[e] > 0.0:
                                lo = mid
                            else:
                                hi = mid
                        tc = hi
                        _event_values(env, y, nq, ev_now)
                    if hit < 0 or tc < t_end:
                        t_end = tc
                        hit = e
            for e in range(4):
                ev_prev[e] = ev_now[e]
        if n_grid == 0 and hit < 0:  # no output grid: a sample at every step's end, no dense output
            Tout[n_out] = t
            for i in range(ny):
                Yout[n_out, i] = y[i]
            n_out += 1
        if k_next < n_grid and t_grid[k_next] <= t_end:
            if not dense:
                for s in range(_NSX - _NS - 1):
                    _dense_stage(K, y_old, h, s, tmp)
                    _rhs(t_old + _C_EXTRA[s] * h, tmp, K[_NS + 1 + s], c)
                _dense_coefficients(K, Fd, y_old, y, f, h)
                nfev += 3
                dense = True
            while k_next < n_grid and t_grid[k_next] <= t_end:
                Tout[n_out] = t_grid[k_next]
                _dense_eval(Fd, y_old, t_old, h, t_grid[k_next], Yout[n_out])
                n_out += 1
                k_next += 1
        if hit >= 0:
            status = GROUND + hit
            if Tout[n_out - 1] < t_end:
                Tout[n_out] = t_end
                if t_end < t:
                    _dense_eval(Fd, y_old, t_old, h, t_end, Yout[n_out])
                else:
                    for i in range(ny):
                        Yout[n_out, i] = y[i]
                n_out += 1
            break
        if t == t_bound:
            status = COMPLETED
    st[ST_T] = t
    st[ST_H] = h_abs
    st[ST_NFEV] = nfev
    st[ST_NEXT] = k_next
    st[ST_WRITTEN] = n_out
    st[ST_STATUS] = status
    st[ST_STEPS] += steps


@_lazy(types.void(types.float64, _A1, _A1, CONTEXT, types.int64))
def repeat_rhs(t, y, dy, ctx, number):
    """Evaluate :func:`flight_rhs` ``number`` times (timing without call overhead)."""
    c = FlightContext(*_borrowed(ctx))
    for _ in range(number):
        _rhs(t, y, dy, c)


_BOUND = {}
_ENTRY = {}


def entry_point(dispatcher):
    """The compiled function of a dispatcher with one explicit signature, callable without Numba's dispatch.

    Numba's dispatcher types every argument on each call to choose an overload;
    typing the context tuple (about 45 fields, function values among them)
    costs 0.5–1.7 ms a call, as much as a short flight's integration. The
    functions of this module that take the context have exactly one explicit
    signature, so the overload is known: its entry point unboxes the arguments
    by that signature directly. The caller passes exactly the declared types
    (C-contiguous float64 arrays, the context tuple of
    :func:`~ornithopter.sim._context.flight_context`).

    Parameters
    ----------
    dispatcher : numba dispatcher
        :func:`integrate` or :func:`record_outputs`.
    """
    ep = _ENTRY.get(dispatcher)
    if ep is None:
        sigs = ready(dispatcher).signatures
        ep = dispatcher if len(sigs) != 1 else dispatcher.overloads[sigs[0]].entry_point
        _ENTRY[dispatcher] = ep
    return ep


def bind_rhs(ctx):
    """A compiled ``rhs(t, y, dy, *data)`` with the context's kernels fixed, and the data fields to pass it.

    Calling :func:`flight_rhs` from Python with the context tuple costs hundreds
    of microseconds (typing the tuple and unboxing its function values); the
    bound function takes only the context's data fields (its arrays and
    numbers), so a call from Python costs about a microsecond over the
    evaluation. One bound function is compiled per combination of kernels and
    kept for the process.

    Parameters
    ----------
    ctx : tuple
        A :class:`FlightContext` as a plain tuple (``tuple(flight_context(...))``).
    """
    return bind_kernels(FlightContext(*ctx), _BOUND, "bound_rhs", "t, y, dy", ["flight_rhs(t, y, dy, ctx)"],
                        {"flight_rhs": flight_rhs})


def bind_kernels(named, cache, name, params, body, namespace, **options):
    """A compiled ``name(params..., *data)`` whose ``body`` sees ``ctx``, the context with its kernels fixed.

    The context's kernel fields become compile-time constants of the generated
    function and its data fields (arrays and numbers) its trailing arguments,
    so a call from Python types a few arrays instead of the whole context tuple.
    One function is compiled per combination of kernels and kept in ``cache``.

    Parameters
    ----------
    named : FlightContext
        The context.
    cache : dict
        Compiled functions by their kernels (one per kind of bound function).
    name : str
        Name of the generated function.
    params : str
        Its leading parameters, as written in a ``def``.
    body : sequence of str
        Its statements, one a line, after ``ctx = (...)``.
    namespace : dict
        The globals the body calls (compiled functions).
    **options
        Passed to :func:`numba.njit` (e.g. ``nogil=True``).

    Returns
    -------
    (function, tuple)
        The compiled function and the context's data fields to pass it.
    """
    key = tuple(getattr(named, field) for field in KERNEL_FIELDS)
    data = tuple(getattr(named, field) for field, _ in FIELDS if field not in KERNEL_FIELDS)
    bound = cache.get(key)
    if bound is None:
        for value in namespace.values():  # typed with their one signature, not specialised to the call
            ready(value)
        args = ", ".join(field for field, _ in FIELDS if field not in KERNEL_FIELDS)
        members = ", ".join(f"k_{field}" if field in KERNEL_FIELDS else field for field, _ in FIELDS)
        src = (f"def {name}({params}, {args}):\n    ctx = ({members},)\n"
               + "".join(f"    {line}\n" for line in body))
        scope = {**namespace, **{f"k_{field}": getattr(named, field) for field in KERNEL_FIELDS}}
        exec(src, scope)  # the kernels become compile-time constants of the bound function
        bound = cache[key] = njit(**options)(scope[name])
    return bound, data


#: Numba type of the named context that :func:`_rhs` takes (a :class:`FlightContext` of the context's fields).
NAMED_CONTEXT = types.NamedTuple(CONTEXT.types, FlightContext)
#: First-class function type of the compiled right-hand side on the named context, ``(t, y, dy, c)``: how
#: :func:`record_outputs` calls it, by the address of the one compiled copy (:func:`record`).
RHS_FUNCTION = types.FunctionType(types.void(types.float64, _A1, _A1, NAMED_CONTEXT))


@_lazy(types.void(_A1, _A2, CONTEXT, RHS_FUNCTION, types.boolean, _A2, _A2, _A2, _A2, _A2, types.float64[:, :, ::1],
                  _A1, _A1),
       nogil=True)
def record_outputs(T, Y, ctx, rhs, full, VDOT, TAU, Q, P, V, REF, KE, PE):
    """Outputs at each sample: the state as used, the reference, the energies and, if ``full``, v̇, τ and Q.

    With ``full`` the right-hand side ``rhs`` (the compiled one on the named context,
    :data:`RHS_FUNCTION`) is evaluated at each sample, called through its address so that its code is not
    compiled a second time into this function (:func:`record` passes it). With ``full`` False only the
    kinematics and the mass matrix are evaluated (``VDOT``, ``TAU``, ``Q`` are left alone). ``KE`` =
    ½ vᵀ M v and ``PE`` = −m g z_com [J].
    """
    c = FlightContext(*_borrowed(ctx))
    nq = c.nq
    nv = c.nv
    n = nq - P_THETA
    g = c.gravity
    pn = c.p
    vn = c.v
    ref = c.ref
    M = c.M
    tau = c.tau
    Qc = c.Q
    dy = np.empty(Y.shape[1])
    for k in range(T.size):
        if full:
            rhs(T[k], Y[k], dy, c)
            for i in range(nv):
                VDOT[k, i] = dy[nq + i]
                TAU[k, i] = tau[i]
                Q[k, i] = Qc[i]
        else:
            for i in range(nq):
                pn[i] = Y[k, i]
            for i in range(nv):
                vn[i] = Y[k, nq + i]
            nrm = math.sqrt(pn[P_ETA] * pn[P_ETA] + pn[P_ETA + 1] * pn[P_ETA + 1] + pn[P_ETA + 2] * pn[P_ETA + 2]
                            + pn[P_ETA + 3] * pn[P_ETA + 3])
            for i in range(P_ETA, P_ETA + 4):
                pn[i] /= nrm
            c.ref_kernel(T[k], c.ref_params, ref)
            if c.prescribed:
                for j in range(n):
                    pn[P_THETA + j] = ref[0, j]
                    vn[V_THETA + j] = ref[1, j]
            forward_kinematics(c.parent, c.geom, pn[P_THETA:], vn, c.W)
            crba_ws(c.parent, c.geom, c.inertia, c.W, M, c.Ic)
        for i in range(nv):
            V[k, i] = vn[i]
        for i in range(nq):
            P[k, i] = pn[i]
        for r in range(3):
            for j in range(n):
                REF[k, r, j] = ref[r, j]
        ke = 0.0
        for i in range(nv):
            s = 0.0
            for j in range(nv):
                s += M[i, j] * vn[j]
            ke += vn[i] * s
        KE[k] = 0.5 * ke
        m = M[0, 0]
        rot = quat_rotation(pn)
        z_com = pn[P_Z] + (rot[6] * M[5, 1] + rot[7] * M[3, 2] + rot[8] * M[4, 0]) / m
        PE[k] = -m * g * z_com


def record(T, Y, ctx, full, VDOT, TAU, Q, P, V, REF, KE, PE):
    """:func:`record_outputs` from Python, with the compiled right-hand side passed by address.

    Arguments as :func:`record_outputs` less ``rhs``: exactly its declared types (C-contiguous float64
    arrays, the context tuple of :func:`~ornithopter.sim._context.flight_context`).
    """
    if _RHS_ARGS not in _rhs.overloads:
        # compiled (or loaded from the cache) by its argument types alone, the key under which it is cached
        # as the integrator's callee: the function type's signature, return type included, is another key
        _rhs.compile(_RHS_ARGS)
    entry_point(record_outputs)(T, Y, ctx, _rhs, full, VDOT, TAU, Q, P, V, REF, KE, PE)


_RHS_ARGS = tuple(RHS_FUNCTION.signature.args)
