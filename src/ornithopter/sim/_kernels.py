"""The fused compiled right-hand side of a flight and the compiled DOP853 integrator that drives it.

:func:`flight_rhs` evaluates ẏ for y = [p, v, x_f, W_joint, W_ext] from a context
tuple (:data:`CONTEXT`) holding the packed tree, the preallocated workspace, and
the kernels and packed parameters of the joint reference, the control law and
up to :data:`FORCE_SLOTS` force models, passed as first-class function values
of the signatures in :mod:`ornithopter.protocols` (so one compiled, cached
right-hand side serves any combination of kernels). One kinematics pass per
evaluation fills the workspace that CRBA, RNEA and the force kernels read.

:func:`integrate` is the Dormand–Prince 8(5,3) method (coefficients in
:mod:`ornithopter.sim._dop853`) with SciPy's step-size control, error norm,
initial step and 7th-order dense output, the envelope events located on the
dense output, and the uniform output grid; it runs a given number of steps and
returns, so a caller can resume it (a progress bar) without changing the step
sequence. No Python runs per step or per evaluation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from ..dynamics.kinematic_equation import position_derivative_into
from ..dynamics.recursive import cholesky_solve, crba_ws, forward_kinematics, quat_rotation, rnea_ws
from ..protocols import FORCE_SIGNATURE, LAW_SIGNATURE, REFERENCE_SIGNATURE
from . import _dop853 as _dop

#: Force models fused into one right-hand side.
FORCE_SLOTS = 3

_A1 = types.float64[::1]
_A2 = types.float64[:, ::1]
_A3 = types.float64[:, :, ::1]
_I1 = types.int64[::1]
_FORCE = types.FunctionType(FORCE_SIGNATURE)
_LAW = types.FunctionType(LAW_SIGNATURE)
_REF = types.FunctionType(REFERENCE_SIGNATURE)

#: Layout of the context tuple: ints, reals, tree (3), reference (2), law (2), forces (2 per slot), workspace.
CONTEXT = types.Tuple([
    _I1, _A1,                      # ints [nq, nv, nf, nb, prescribed, off_0, n_0, off_1, n_1, off_2, n_2], reals [g, λ]
    _I1, _A2, _A3,                 # parent, geom, inertia
    _REF, _A1, _LAW, _A1,          # reference kernel and params, law kernel and params
    _FORCE, _A1, _FORCE, _A1, _FORCE, _A1,
    _A2, _A2, _A2, _A2,            # W (nb, 27), Ic (nb, 13), M, Ms
    _A2, _A2, _A1, _A1, _A1, _A2,  # Acc, F, h, tau, Q, ref
    _A1, _A1, _A1, _A1,            # p, v, zero (nv), b (nv)
])

#: Status codes of :func:`integrate`.
RUNNING, COMPLETED, NON_FINITE, FAILED, GROUND, SPEED, PITCH, ROLL = range(8)
STATUS_NAMES = ("running", "completed", "non_finite", "failed", "ground_contact", "left_envelope_speed",
                "left_envelope_pitch", "left_envelope_roll")


@njit(FORCE_SIGNATURE, cache=True)
def no_force(t, p, v, x, params, W, Q, xdot):
    """Force kernel of an empty slot: adds nothing."""
    return


@njit(types.void(types.float64, _A1, _A1, CONTEXT), cache=True)
def flight_rhs(t, y, dy, ctx):
    """ẏ of y = [p, v, x_f, W_joint, W_ext] into ``dy``."""
    (ints, reals, parent, geom, inertia, ref_k, ref_p, law_k, law_p, f0, p0, f1, p1, f2, p2,
     W, Ic, M, Ms, Acc, F, h, tau, Q, ref, pn, vn, zero, b) = ctx
    nq = ints[0]
    nv = ints[1]
    nf = ints[2]
    n = nq - 7
    for k in range(nq):
        pn[k] = y[k]
    for k in range(nv):
        vn[k] = y[nq + k]
    position_derivative_into(pn, vn, reals[1], dy[:nq])
    nrm = math.sqrt(pn[3] * pn[3] + pn[4] * pn[4] + pn[5] * pn[5] + pn[6] * pn[6])
    for k in range(3, 7):
        pn[k] /= nrm
    ref_k(t, ref_p, ref)
    if ints[4] != 0:  # prescribed motion: joints on the reference
        for k in range(n):
            pn[7 + k] = ref[0, k]
            vn[6 + k] = ref[1, k]
            dy[7 + k] = ref[1, k]
    forward_kinematics(parent, geom, pn[7:], vn, W)
    crba_ws(parent, geom, inertia, W, M, Ic)
    rnea_ws(parent, geom, inertia, W, pn, vn, zero, reals[0], h, Acc, F)
    for i in range(nv):
        Q[i] = 0.0
    x0 = nq + nv
    o = ints[5]
    f0(t, pn, vn, y[x0 + o:x0 + o + ints[6]], p0, W, Q, dy[x0 + o:x0 + o + ints[6]])
    o = ints[7]
    f1(t, pn, vn, y[x0 + o:x0 + o + ints[8]], p1, W, Q, dy[x0 + o:x0 + o + ints[8]])
    o = ints[9]
    f2(t, pn, vn, y[x0 + o:x0 + o + ints[10]], p2, W, Q, dy[x0 + o:x0 + o + ints[10]])
    for i in range(nv):
        h[i] -= Q[i]
    law_k(t, pn, vn, ref, law_p, M, h, tau)
    for i in range(nv):
        b[i] = tau[i] - h[i]
        for j in range(nv):
            Ms[i, j] = M[i, j]
    cholesky_solve(Ms, b, nv)
    wj = 0.0
    we = 0.0
    for i in range(nv):
        dy[nq + i] = b[i]
        we += Q[i] * vn[i]
    for k in range(n):
        wj += tau[6 + k] * vn[6 + k]
    dy[nq + nv + nf] = wj
    dy[nq + nv + nf + 1] = we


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
    out[0] = -y[2] - env[1]
    out[1] = env[2] - math.sqrt(y[nq] ** 2 + y[nq + 1] ** 2 + y[nq + 2] ** 2)
    w, x, yy, z = y[3], y[4], y[5], y[6]
    s = 2.0 * (x * z - w * yy) / (w * w + x * x + yy * yy + z * z)
    out[2] = env[3] - abs(math.asin(min(1.0, max(-1.0, s))))
    out[3] = env[4] - abs(math.atan2(2.0 * (yy * z + w * x), w * w - x * x - yy * yy + z * z))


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
def _dense_output(ctx, K, Fd, y_old, y, f, t_old, h, tmp):
    """Three extra stages and the 7th-order interpolant coefficients ``Fd`` of the last step."""
    ny = y.size
    for s in range(_NSX - _NS - 1):
        row = _NS + 1 + s
        for i in range(ny):
            acc = 0.0
            for j in range(row):
                acc += K[j, i] * _A_EXTRA[s, j]
            tmp[i] = y_old[i] + acc * h
        flight_rhs(t_old + _C_EXTRA[s] * h, tmp, K[row], ctx)
    for i in range(ny):
        dy = y[i] - y_old[i]
        Fd[0, i] = dy
        Fd[1, i] = h * K[0, i] - dy
        Fd[2, i] = 2.0 * dy - h * (f[i] + K[0, i])
    for r in range(_D.shape[0]):
        for i in range(ny):
            acc = 0.0
            for j in range(_NSX):
                acc += _D[r, j] * K[j, i]
            Fd[3 + r, i] = h * acc


@njit(types.void(CONTEXT, types.float64, _A1, _A1, _A1, types.float64, types.float64, types.float64, _A1, _A2,
                 _A1, _A1, types.int64, _A2, _A2, _A1, _A1, _A1, _A1, _A1),
      cache=True, nogil=True)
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
        Output instants; samples go to ``Tout``/``Yout`` rows ``n_written...``.
    Yout : (N + 2, ny) ndarray, Tout : (N + 2,) ndarray, out
    env : (5,) ndarray
        ``[enabled, min_altitude, max_speed, max_pitch, max_roll]``.
    max_steps : int
    K, Fd, y_old, y_new, tmp, ev_prev, ev_now : scratch
        (16, ny), (7, ny), (ny,) ×3, (4,) ×2.
    """
    ny = y.size
    nq = ctx[0][0]
    t = st[0]
    h_abs = st[1]
    nfev = int(st[2])
    k_next = int(st[3])
    n_out = int(st[4])
    status = int(st[5])
    n_grid = t_grid.size
    use_env = env[0] != 0.0
    if st[7] == 0.0:  # first call: derivative, initial step, first sample and events at the start
        flight_rhs(t, y, f, ctx)
        nfev += 1
        st[7] = 1.0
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
            flight_rhs(t + h0, y_new, K[1], ctx)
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
                for i in range(ny):
                    acc = 0.0
                    for j in range(s):
                        acc += K[j, i] * _A[s, j]
                    tmp[i] = y[i] + acc * h
                flight_rhs(t + _C[s] * h, tmp, K[s], ctx)
                nfev += 1
            for i in range(ny):
                acc = 0.0
                for j in range(_NS):
                    acc += K[j, i] * _B[j]
                y_new[i] = y[i] + h * acc
            flight_rhs(t + h, y_new, K[_NS], ctx)
            nfev += 1
            if not _finite(K[_NS]) or not _finite(y_new):
                status = NON_FINITE
                break
            e5 = 0.0
            e3 = 0.0
            for i in range(ny):
                sc = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                a5 = 0.0
                a3 = 0.0
                for j in range(_NS + 1):
                    a5 += K[j, i] * _E5[j]
                    a3 += K[j, i] * _E3[j]
                e5 += (a5 / sc) ** 2
                e3 += (a3 / sc) ** 2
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
                    if not dense:
                        _dense_output(ctx, K, Fd, y_old, y, f, t_old, h, tmp)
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
        if k_next < n_grid and t_grid[k_next] <= t_end:
            if not dense:
                _dense_output(ctx, K, Fd, y_old, y, f, t_old, h, tmp)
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
    st[0] = t
    st[1] = h_abs
    st[2] = nfev
    st[3] = k_next
    st[4] = n_out
    st[5] = status
    st[6] += steps


@njit(types.void(types.float64, _A1, _A1, CONTEXT, types.int64), cache=True)
def repeat_rhs(t, y, dy, ctx, number):
    """Evaluate :func:`flight_rhs` ``number`` times (timing without call overhead)."""
    for _ in range(number):
        flight_rhs(t, y, dy, ctx)


_BOUND = {}


def bind_rhs(ctx):
    """A compiled ``rhs(t, y, dy, *arrays)`` with the context's kernels fixed, and the arrays to pass it.

    Calling :func:`flight_rhs` from Python with the context tuple costs hundreds
    of microseconds (typing the tuple and unboxing its function values); the
    bound function takes only the context's arrays, so a call from Python costs
    about a microsecond over the evaluation. One bound function is compiled per
    combination of kernels and kept for the process.
    """
    fn_idx = tuple(i for i, x in enumerate(ctx) if not isinstance(x, np.ndarray))
    arrays = tuple(x for x in ctx if isinstance(x, np.ndarray))
    key = tuple(ctx[i] for i in fn_idx)
    bound = _BOUND.get(key)
    if bound is None:
        arr_idx = [i for i in range(len(ctx)) if i not in fn_idx]
        names = ", ".join(f"a{i}" for i in arr_idx)
        members = ", ".join(f"k{i}" if i in fn_idx else f"a{i}" for i in range(len(ctx)))
        src = f"def bound_rhs(t, y, dy, {names}):\n    flight_rhs(t, y, dy, ({members},))\n"
        namespace = {"flight_rhs": flight_rhs, **{f"k{i}": ctx[i] for i in fn_idx}}
        exec(src, namespace)  # the kernels become compile-time constants of the bound function
        bound = _BOUND[key] = njit(namespace["bound_rhs"])
    return bound, arrays


@njit(types.void(_A1, _A2, CONTEXT, types.boolean, _A2, _A2, _A2, _A2, _A2, types.float64[:, :, ::1], _A1, _A1),
      cache=True, nogil=True)
def record_outputs(T, Y, ctx, full, VDOT, TAU, Q, P, V, REF, KE, PE):
    """Outputs at each sample: the state as used, the reference, the energies and, if ``full``, v̇, τ and Q.

    With ``full`` False only the kinematics and the mass matrix are evaluated
    (``VDOT``, ``TAU``, ``Q`` are left alone). ``KE`` = ½ vᵀ M v and ``PE`` =
    −m g z_com [J].
    """
    (ints, reals, parent, geom, inertia, ref_k, ref_p, law_k, law_p, f0, p0, f1, p1, f2, p2,
     W, Ic, M, Ms, Acc, F, h, tau, q, ref, pn, vn, zero, b) = ctx
    nq = ints[0]
    nv = ints[1]
    n = nq - 7
    g = reals[0]
    dy = np.empty(Y.shape[1])
    for k in range(T.size):
        if full:
            flight_rhs(T[k], Y[k], dy, ctx)
            for i in range(nv):
                VDOT[k, i] = dy[nq + i]
                TAU[k, i] = tau[i]
                Q[k, i] = q[i]
        else:
            for i in range(nq):
                pn[i] = Y[k, i]
            for i in range(nv):
                vn[i] = Y[k, nq + i]
            nrm = math.sqrt(pn[3] * pn[3] + pn[4] * pn[4] + pn[5] * pn[5] + pn[6] * pn[6])
            for i in range(3, 7):
                pn[i] /= nrm
            ref_k(T[k], ref_p, ref)
            if ints[4] != 0:
                for j in range(n):
                    pn[7 + j] = ref[0, j]
                    vn[6 + j] = ref[1, j]
            forward_kinematics(parent, geom, pn[7:], vn, W)
            crba_ws(parent, geom, inertia, W, M, Ic)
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
        z_com = pn[2] + (rot[6] * M[5, 1] + rot[7] * M[3, 2] + rot[8] * M[4, 0]) / m
        PE[k] = -m * g * z_com
