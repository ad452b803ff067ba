"""Section aerodynamics: coefficient curves and per-strip section loads.

Everything here is a scalar function of one strip's local flow, compiled with
Numba (``njit``) and also callable as plain Python through ``.py_func`` (the
slow reference path in :mod:`ornithopter.aero.reference` does that).

Local flow of a strip (all in its body frame, see :mod:`ornithopter.aero`):
``uc`` is the chordwise component of the air velocity relative to the quarter
chord (positive from leading to trailing edge, i.e. ordinary forward flight),
``w14``, ``w34`` and ``w2`` the components along the strip normal of the
relative air velocity at the quarter chord, three-quarter chord and mid
chord (positive when the air comes from the side opposite the normal, which
gives positive angle of attack and lift toward the normal).

A section function returns ``(fc, fn, m, alpha)``: force per unit span along
the chordwise unit vector and along the normal [N/m], pitching moment per unit
span about the quarter chord, positive nose up (about ``e_n x e_c``) [N],
and the angle of attack it used [rad]. Models with states read their states
``x[i0], x[i0 + 1]`` and write their rates into ``xdot``.

Parameter rows (``par``, one per strip, built by the model classes) hold the
coefficients already combined with the surface's aspect ratio and the trim
scale factors; the column layout of each model is listed at its function.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir as llvm_ir
from numba import njit, types
from numba.extending import intrinsic

__all__: list[str] = []

TWO_PI = 2.0 * math.pi

#: R. T. Jones' two-exponential approximation of Wagner's function,
#: φ(s) = 1 − A1 e^(−b1 s) − A2 e^(−b2 s), s = 2 U t / c: (A1, b1, A2, b2).
WAGNER_JONES = (0.165, 0.0455, 0.335, 0.3)


def lift_slope(kind, aspect_ratio: float) -> float:
    """Lift-curve slope of a section [1/rad].

    Parameters
    ----------
    kind : {"thin_airfoil", "helmbold", "jones"} or float
        ``"thin_airfoil"``: 2π (two-dimensional thin-airfoil theory);
        ``"helmbold"``: Helmbold's 2π AR / (2 + sqrt(AR² + 4)); ``"jones"``:
        R. T. Jones' edge correction 2π AR / (2 + AR) (DeLaurier's factor);
        a number is used as the slope itself.
    aspect_ratio : float
        Aspect ratio of the surface (of the whole wing for a mirrored pair).
    """
    if isinstance(kind, (int, float)) and not isinstance(kind, bool):
        return float(kind)
    AR = float(aspect_ratio)
    if kind == "thin_airfoil":
        return TWO_PI
    if kind == "helmbold":
        return TWO_PI * AR / (2.0 + math.sqrt(AR * AR + 4.0))
    if kind == "jones":
        return TWO_PI * AR / (2.0 + AR)
    raise ValueError(f"unknown lift slope {kind!r}")


def jones_coefficients(aspect_ratio: float) -> tuple[float, float]:
    """DeLaurier's constants of Jones' modified Theodorsen function, (C1, C2).

    C1 = 0.5 AR / (2.32 + AR), C2 = 0.181 + 0.772 / AR.
    """
    AR = float(aspect_ratio)
    return 0.5 * AR / (2.32 + AR), 0.181 + 0.772 / AR


@njit(cache=True, error_model="numpy")
def separation_blend(alpha, stall_angle, rate):
    """Separated-flow weight σ(α) in [0, 1]: 0 attached, 1 fully separated.

    σ = 1 − (1 − s₊)(1 − s₋) with logistic steps s₊ = S(rate (α − α_s)) and
    s₋ = S(rate (−α − α_s)) (the smooth blend of Beard & McLain, *Small
    Unmanned Aircraft*, 2012, eq. 4.10). ``alpha`` in [−π, π] [rad]; with
    E = e^(rate α) and K = e^(rate α_s), s₊ = E/(E + K) and s₋ = 1/(1 + E K),
    one exponential (``rate`` up to 200/rad keeps E K finite).
    """
    return _blend(alpha, rate, math.exp(rate * stall_angle))


@njit(cache=True, error_model="numpy", inline="always")
def _blend(alpha, rate, K):
    """:func:`separation_blend` with K = e^(rate α_s) precomputed."""
    E = math.exp(rate * alpha)
    s1 = E / (E + K)
    s2 = 1.0 / (1.0 + E * K)
    return 1.0 - (1.0 - s1) * (1.0 - s2)


@njit(cache=True, error_model="numpy")
def quasi_steady_coefficients(alpha, par):
    """Quasi-steady section coefficients over the full circle.

    Attached: C_L = a (α − α0), C_D = C_D0 + k C_L² (k = 1/(π e AR)), C_m = C_m0.
    Flat plate: C_L = C_D90 sin α cos α, C_D = C_D0 cos² α + C_D90 sin² α,
    normal force at ``cp`` of the chord (C_m = −(cp − ¼) C_D90 sin α). The two
    are blended with :func:`separation_blend`; C_D is multiplied by the drag
    scale.

    Parameters
    ----------
    alpha : float [rad]
    par : (16,) ndarray
        ``[a, α0, C_D0, k, α_stall, blend_rate, C_D90, C_m0, cp, drag_scale, -, -, -, -, K, K_v]`` with
        K = e^(blend_rate α_stall) (columns 10–13 are used by the Wagner model). With K_v > 0 the
        attached branch is Polhamus' (1966) potential plus vortex lift,
        C_L,att = a sin ε cos² ε + K_v |sin ε| sin ε cos ε with ε = α − α0 (→ a ε at small ε).

    Returns
    -------
    cl, cd, cm : float
    """
    sa = math.sin(alpha)
    ca = math.cos(alpha)
    return _qs_coefficients_sc(alpha, sa, ca, par)


@njit(cache=True, error_model="numpy", inline="always")
def _qs_coefficients_sc(alpha, sa, ca, par):
    a = par[0]
    sig = _blend(alpha, par[5], par[14])
    cl_att = a * (alpha - par[1])
    if par[15] > 0.0:  # Polhamus vortex lift (K_v = par[15]); K_p = a
        se = math.sin(alpha - par[1])
        ce = math.cos(alpha - par[1])
        cl_att = a * se * ce * ce + par[15] * abs(se) * se * ce
    cd_att = par[2] + par[3] * cl_att * cl_att
    cl_fp = par[6] * sa * ca
    cd_fp = par[2] * ca * ca + par[6] * sa * sa
    cl = (1.0 - sig) * cl_att + sig * cl_fp
    cd = par[9] * ((1.0 - sig) * cd_att + sig * cd_fp)
    cm = (1.0 - sig) * par[7] - sig * (par[8] - 0.25) * par[6] * sa
    return cl, cd, cm


@njit(cache=True, error_model="numpy", inline="always")
def _lift_drag_to_strip(L, D, uc, w14, U):
    """Lift ⟂ and drag ∥ the quarter-chord flow → (chordwise, normal) components."""
    return (-L * w14 + D * uc) / U, (L * uc + D * w14) / U


@njit(cache=True, error_model="numpy", inline="always")
def qs_section(rho, uc, w14, w34, w2, c, par, x, i0, xdot):
    """Quasi-steady section loads (no states); α from the three-quarter-chord flow.

    ``par`` layout as :func:`quasi_steady_coefficients`.
    """
    U2 = uc * uc + w14 * w14
    if U2 < 1e-24:
        return 0.0, 0.0, 0.0, 0.0
    U = math.sqrt(U2)
    alpha = math.atan2(w34, uc)
    r = math.sqrt(uc * uc + w34 * w34)
    sa = w34 / r if r > 0.0 else 0.0
    ca = uc / r if r > 0.0 else 1.0
    cl, cd, cm = _qs_coefficients_sc(alpha, sa, ca, par)  # one inlined copy
    qc = 0.5 * rho * U2 * c
    fc, fn = _lift_drag_to_strip(qc * cl, qc * cd, uc, w14, U)
    return fc, fn, qc * c * cm, alpha


@njit(cache=True, error_model="numpy", inline="always")
def wagner_section(rho, uc, w14, w34, w2, c, par, x, i0, xdot):
    """Quasi-steady coefficients at a Wagner-lagged angle of attack (two states).

    The normal velocity at the three-quarter chord ``w34`` drives two lag
    states, ẋ_i = (2U/c) b_i (A_i w34 − x_i); the effective normal velocity is
    w_e = (1 − A1 − A2) w34 + x_1 + x_2, whose step response is Jones'
    φ(s) = 1 − A1 e^(−b1 s) − A2 e^(−b2 s). α_e = atan2(w_e, uc).

    ``par`` layout: the quasi-steady columns, with ``[A1, b1, A2, b2]`` in 10–13.
    """
    U2 = uc * uc + w14 * w14
    U = math.sqrt(U2)
    A1 = par[10]
    b1 = par[11]
    A2 = par[12]
    b2 = par[13]
    g = 2.0 * U / c
    x1 = x[i0]
    x2 = x[i0 + 1]
    xdot[i0] = g * b1 * (A1 * w34 - x1)
    xdot[i0 + 1] = g * b2 * (A2 * w34 - x2)
    if U2 < 1e-24:
        return 0.0, 0.0, 0.0, 0.0
    we = (1.0 - A1 - A2) * w34 + x1 + x2
    alpha = math.atan2(we, uc)
    r = math.sqrt(uc * uc + we * we)
    sa = we / r if r > 0.0 else 0.0
    ca = uc / r if r > 0.0 else 1.0
    cl, cd, cm = _qs_coefficients_sc(alpha, sa, ca, par)  # one inlined copy
    qc = 0.5 * rho * U2 * c
    fc, fn = _lift_drag_to_strip(qc * cl, qc * cd, uc, w14, U)
    return fc, fn, qc * c * cm, alpha


@njit(cache=True, error_model="numpy", inline="always")
def turbulent_friction_coefficient(reynolds):
    """DeLaurier's chordwise friction drag coefficient 0.89 / (log10 Re)^2.58 (Re floored at 1e3)."""
    re = reynolds if reynolds > 1e3 else 1e3
    return 0.89 / math.log10(re) ** 2.58


@njit(cache=True, error_model="numpy", inline="always")
def delaurier_section(rho, uc, w14, w34, w2, c, par, x, i0, xdot):
    """DeLaurier's (1993) modified strip theory, with a lag state and a rate state.

    States: ``z = x[i0]`` realises Jones' modified Theodorsen function
    C'(k) = 1 − C1 ik/(ik + C2) on the three-quarter-chord normal velocity,
    ż = (2U/c) C2 (w34 − z), w_lag = (1 − C1) w34 + C1 z; ``y = x[i0 + 1]``
    is a first-order filter of the mid-chord normal velocity, ẏ = (w2 − y)/τ,
    whose rate (w2 − y)/τ stands for v̇₂ in the added-mass force.

    Attached branch (weight 1 − σ): circulatory normal force
    N_c = ½ρU²c a (α_lag − α0); chordwise force toward the leading edge
    X = ½ρU²c [η_s 2π (α_c − (α_¾ − α_½))² − a α0 α_c] − C_df ½ρ u_c|u_c| c with
    α_c = (a/2π) α_lag; added mass N_a = ρπc²/4 v̇₂ at mid chord.
    Separated branch (weight σ, from the mid-chord angle): cross-flow normal
    force C_dcf ½ρ V̂ w₂ c, half the added mass, no chordwise force.

    ``par`` layout: ``[a, α0, η_s, C_df (< 0: turbulent formula), α_stall,
    blend_rate, C_dcf, C_m0, ν, drag_scale, C1, C2, τ, K]`` with K = e^(blend_rate α_stall).
    """
    U2 = uc * uc + w14 * w14
    U = math.sqrt(U2)
    a = par[0]
    a0 = par[1]
    C1 = par[10]
    C2 = par[11]
    tau = par[12]
    z = x[i0]
    y = x[i0 + 1]
    xdot[i0] = 2.0 * U / c * C2 * (w34 - z)
    w2dot = (w2 - y) / tau
    xdot[i0 + 1] = w2dot
    wl = (1.0 - C1) * w34 + C1 * z
    alpha_lag = math.atan2(wl, uc)
    alpha_c = a / TWO_PI * alpha_lag
    alpha34 = math.atan2(w34, uc)
    alpha2 = math.atan2(w2, uc)
    qc = 0.5 * rho * U2 * c
    sig = _blend(alpha2, par[5], par[13])
    cn = a * (alpha_lag - a0)
    ds = alpha_c - (alpha34 - alpha2)
    cx = par[2] * TWO_PI * ds * ds - a * a0 * alpha_c
    cdf = par[3]
    if cdf < 0.0:
        cdf = turbulent_friction_coefficient(U * c / par[8])
    xf = -par[9] * cdf * 0.5 * rho * uc * abs(uc) * c
    vhat = math.sqrt(uc * uc + w2 * w2)
    n_sep = par[6] * 0.5 * rho * vhat * w2 * c
    n_am = rho * math.pi * c * c * 0.25 * w2dot * (1.0 - 0.5 * sig)
    fn = (1.0 - sig) * qc * cn + sig * n_sep + n_am
    X = (1.0 - sig) * (qc * cx + xf)
    m = (1.0 - sig) * qc * c * par[7] - 0.25 * c * (n_am + sig * n_sep)
    return -X, fn, m, alpha_lag


# ------------------------------------------------- polynomial transcendentals
# Branch-free forms of atan2, exp and sin/cos for the quasi-steady strip loop
# (:func:`ornithopter.aero._kernel._qs_strips`): only multiplications, additions,
# one division, comparisons and selects, which LLVM vectorises across strips
# (the C library's functions are calls it cannot). Their accuracy over their
# whole domains is tested against NumPy (tests/test_aero_approximations.py).

#: tan(π/8) = √2 − 1, the bound of the reduced argument of :func:`fast_atan2`.
_TAN_PI_8 = 0.41421356237309503
#: atan(t)/t = Σ_j _ATAN[j] t^(2j) for |t| ≤ tan(π/8): the Chebyshev interpolant of degree 10 in t²
#: (interpolation error 7e-17 relative).
_ATAN = (1.0, -0.3333333333332844, 0.1999999999885511, -0.14285714180976467, 0.11111106180455946,
         -0.09090773074808414, 0.07689953496306857, -0.06640233930429408, 0.056883492268090106,
         -0.04348052215716462, 0.021135373157693246)
_PI = math.pi
_PI_2 = 0.5 * math.pi
_PI_4 = 0.25 * math.pi


@njit(cache=True, error_model="numpy", inline="always")
def fast_atan2(y, x):
    """atan2(y, x) [rad] in [−π, π] without a library call (relative error ≤ 1e-15, any finite y, x).

    With m = min(|x|, |y|) and M = max(|x|, |y|): t = m/M, or (m − M)/(m + M) and
    π/4 added when m/M > tan(π/8), so |t| ≤ tan(π/8); atan t by a polynomial of
    degree 10 in t²; then the octant by π/2 − a (|y| > |x|), π − a (x < 0, −0
    included) and the sign of y. atan2(0, 0) = 0.
    """
    ax = abs(x)
    ay = abs(y)
    mx = ax if ax > ay else ay
    mn = ay if ax > ay else ax
    big = mn > _TAN_PI_8 * mx
    num = mn - mx if big else mn
    den = mn + mx if big else mx
    den = den if den > 0.0 else 1.0
    t = num / den
    z = t * t
    p = _ATAN[10]
    p = p * z + _ATAN[9]
    p = p * z + _ATAN[8]
    p = p * z + _ATAN[7]
    p = p * z + _ATAN[6]
    p = p * z + _ATAN[5]
    p = p * z + _ATAN[4]
    p = p * z + _ATAN[3]
    p = p * z + _ATAN[2]
    p = p * z + _ATAN[1]
    a = t + t * z * p
    a = a + _PI_4 if big else a
    a = _PI_2 - a if ay > ax else a
    a = _PI - a if math.copysign(1.0, x) < 0.0 else a
    return math.copysign(a, y)


#: Bound of the argument of :func:`exp_abs` and of the logistic steps: beyond it a step is 0 or 1 to
#: within e^(−40) ≈ 4.2e-18.
EXP_BOUND = 40.0


@intrinsic
def _pow2(typingctx, k):
    """2^k [-] for an integral float64 k in [−1022, 1023], built from its exponent bits (no library call)."""
    if k != types.float64:
        return None

    def codegen(context, builder, signature, args):
        i64 = llvm_ir.IntType(64)
        e = builder.add(builder.fptosi(args[0], i64), llvm_ir.Constant(i64, 1023))
        return builder.bitcast(builder.shl(e, llvm_ir.Constant(i64, 52)), llvm_ir.DoubleType())

    return types.float64(types.float64), codegen


#: ln 2 in two parts (fdlibm's ln2_hi, ln2_lo): k·ln2_hi is exact for |k| < 2^20.
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_LOG2_E = 1.4426950408889634


@njit(cache=True, error_model="numpy", inline="always")
def exp_abs(x):
    """e^|x| for |x| ≤ :data:`EXP_BOUND` (|x| clamped to it) without a library call (relative error ≤ 1e-13).

    |x| = k ln 2 + r with k = round(|x|/ln 2) and r by ln 2 in two parts (|r| ≤ ln2/2); e^r by its
    Taylor series to r^13 (truncation 4e-18 relative) in Estrin's scheme (a short dependency chain);
    2^k from its exponent bits.
    """
    a = abs(x)
    a = a if a < EXP_BOUND else EXP_BOUND
    k = np.floor(a * _LOG2_E + 0.5)
    r = (a - k * _LN2_HI) - k * _LN2_LO
    r2 = r * r
    r4 = r2 * r2
    r8 = r4 * r4
    p01 = 1.0 + r
    p23 = 0.5 + 0.16666666666666666 * r
    p45 = 0.041666666666666664 + 0.008333333333333333 * r
    p67 = 0.001388888888888889 + 0.0001984126984126984 * r
    p89 = 2.48015873015873e-05 + 2.7557319223985893e-06 * r
    pab = 2.755731922398589e-07 + 2.505210838544172e-08 * r
    pcd = 2.08767569878681e-09 + 1.6059043836821613e-10 * r
    q0 = p01 + p23 * r2
    q1 = p45 + p67 * r2
    q2 = p89 + pab * r2
    e = (q0 + q1 * r4) + (q2 + pcd * r4) * r8
    return e * _pow2(k)


@njit(cache=True, error_model="numpy", inline="always")
def logistic_parts(x):
    """Numerator and denominator (n, d) of the logistic 1/(1 + e^x), n/d, both in [1, 1 + e^40].

    With E = :func:`exp_abs` (x): (1, 1 + E) for x ≥ 0, (E, 1 + E) for x < 0; for
    |x| > :data:`EXP_BOUND` the value is that at the bound (an absolute error
    below 4.3e-18). The parts of several steps multiply into one division.
    """
    E = exp_abs(x)
    return (1.0 if x >= 0.0 else E), 1.0 + E


#: π/2 in three parts of 33 bits (fdlibm's pio2_1, pio2_2, pio2_3), n·part exact for |n| < 2^20, and the tail
#: pio2_3t.
_PIO2_1 = 1.57079632673412561417e+00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
_PIO2_3T = 8.47842766036889956997e-32
#: 2/π.
_TWO_OVER_PI = 0.6366197723675814
#: Largest |x| of :func:`fast_sincos`: 2^20 π/2.
SINCOS_BOUND = 1647099.3291652855


@njit(cache=True, error_model="numpy", inline="always")
def fast_sincos(x):
    """(sin x, cos x) without a library call for |x| ≤ :data:`SINCOS_BOUND` (relative error ≤ 1e-13).

    x = n π/2 + r with n = round(2x/π) and r = x − n π/2 by π/2 in four parts
    (|r| ≤ π/4); sin r and cos r by their Taylor series to
    r^17 and r^16 (truncation below 1e-18); then the quadrant n mod 4.
    """
    n = np.floor(x * _TWO_OVER_PI + 0.5)
    r = (((x - n * _PIO2_1) - n * _PIO2_2) - n * _PIO2_3) - n * _PIO2_3T
    z = r * r
    s = 2.8114572543455206e-15
    s = s * z - 7.647163731819816e-13
    s = s * z + 1.6059043836821613e-10
    s = s * z - 2.505210838544172e-08
    s = s * z + 2.755731922398589e-06
    s = s * z - 0.0001984126984126984
    s = s * z + 0.008333333333333333
    s = s * z - 0.16666666666666666
    s = r + r * z * s
    c = 4.779477332387385e-14
    c = c * z - 1.1470745597729725e-11
    c = c * z + 2.08767569878681e-09
    c = c * z - 2.755731922398589e-07
    c = c * z + 2.48015873015873e-05
    c = c * z - 0.001388888888888889
    c = c * z + 0.041666666666666664
    c = 1.0 - 0.5 * z + z * z * c
    q = n - 4.0 * np.floor(0.25 * n)
    sn = s if q == 0.0 else (c if q == 1.0 else (-s if q == 2.0 else -c))
    cs = c if q == 0.0 else (-s if q == 1.0 else (-c if q == 2.0 else s))
    return sn, cs


# --------------------------------------------------------------- references
def theodorsen(k):
    """Theodorsen's function C(k) = H1⁽²⁾(k) / (H1⁽²⁾(k) + i H0⁽²⁾(k)) (complex).

    Parameters
    ----------
    k : float or ndarray, > 0
        Reduced frequency ω c / (2U).
    """
    from scipy.special import hankel2

    k = np.asarray(k, dtype=float)
    h1 = hankel2(1, k)
    h0 = hankel2(0, k)
    return h1 / (h1 + 1j * h0)


def wagner_jones_transfer(k, coefficients=WAGNER_JONES):
    """Frequency response of Jones' two-exponential Wagner approximation at reduced frequency k.

    C_J(k) = 1 − A1 ik/(ik + b1) − A2 ik/(ik + b2): the lift deficiency that the
    ``wagner`` model reproduces exactly for small harmonic motion.
    """
    A1, b1, A2, b2 = coefficients
    s = 1j * np.asarray(k, dtype=float)
    return 1.0 - A1 * s / (s + b1) - A2 * s / (s + b2)


def jones_modified_theodorsen(k, aspect_ratio):
    """DeLaurier's finite-aspect-ratio lift deficiency F'(k) + i G'(k) (without the AR/(2+AR) factor).

    F' = 1 − C1 k²/(k² + C2²), G' = −C1 C2 k/(k² + C2²).
    """
    C1, C2 = jones_coefficients(aspect_ratio)
    k = np.asarray(k, dtype=float)
    return 1.0 - C1 * k * k / (k * k + C2 * C2) - 1j * C1 * C2 * k / (k * k + C2 * C2)
