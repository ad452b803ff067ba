"""The context of the fused compiled right-hand side: one named structure, built by one function.

:class:`FlightContext` names everything the compiled right-hand side of a
flight reads besides (t, y): the sizes and switches, the packed tree, the
kernels and packed parameters of the joint reference, the control law and up
to :data:`FORCE_SLOTS` force models (with each model's slice of the
force-model states), and the preallocated workspace. :func:`flight_context`
is the only place that fills it, field by field, and the compiled functions
(:mod:`ornithopter.sim._kernels`) read it field by field
(``c = FlightContext(*ctx)``, then ``c.nq``, ``c.law_kernel``, ...).

The compiled functions take the context as the plain tuple of these fields
in the order of :data:`FIELDS` (``tuple(flight_context(...))``), typed
:data:`CONTEXT`: Numba converts the kernels (``@njit`` dispatchers) to
first-class function values inside an anonymous tuple, not inside a named
one. Both the order and the types come from the one table :data:`FIELDS`,
so nothing is kept in step by hand. Its last field, ``layout``, is an empty
array whose structured dtype (:data:`LAYOUT_DTYPE`) names the other fields in
order: Numba's on-disk cache is keyed by argument types and by the file of each
compiled function, so it is through this field's type that a change of the
table (a reordering of fields of equal types included) reaches the cache and
recompiles rather than reusing code compiled for the previous order.
"""

from __future__ import annotations

from collections import namedtuple

import numba
import numpy as np
from numba import types

from ..dynamics.recursive import NWORK
from ..protocols import FORCE_SIGNATURE, LAW_SIGNATURE, REFERENCE_SIGNATURE

__all__ = ["FIELDS", "FORCE_SLOTS", "CONTEXT", "FlightContext", "KERNEL_FIELDS", "LAYOUT_DTYPE", "flight_context",
           "remember_kernel_addresses"]

#: Force models fused into one right-hand side.
FORCE_SLOTS = 3

_I8 = types.int64
_F8 = types.float64
_B1 = types.boolean
_I1 = types.int64[::1]
_A1 = types.float64[::1]
_A2 = types.float64[:, ::1]
_A3 = types.float64[:, :, ::1]
_FORCE = types.FunctionType(FORCE_SIGNATURE)
_LAW = types.FunctionType(LAW_SIGNATURE)
_REF = types.FunctionType(REFERENCE_SIGNATURE)


def _force_fields():
    out = []
    for s in range(FORCE_SLOTS):
        out += [(f"force_kernel_{s}", _FORCE), (f"force_params_{s}", _A1),
                (f"force_offset_{s}", _I8), (f"force_size_{s}", _I8)]
    return tuple(out)


#: (name, Numba type) of the data fields of the context, in the order of the tuple the compiled functions take
#: (:data:`FIELDS` adds the layout stamp).
#: Sizes: nq = 7 + n, nv = 6 + n, nf force-model states, nb bodies; ``force_offset_s`` is the first
#: state of slot s within x_f and ``force_size_s`` its number of states (an empty slot holds
#: :func:`~ornithopter.sim._kernels.no_force` with zero states at offset -1, and is not called).
_DATA_FIELDS = (
    ("nq", _I8), ("nv", _I8), ("nf", _I8), ("nb", _I8),
    ("prescribed", _B1),                    # joints held on the reference
    ("gravity", _F8),                       # g [m/s²]
    ("quaternion_gain", _F8),               # λ [1/s] of the constraint stabilisation
    ("parent", _I1), ("geom", _A2), ("inertia", _A3),   # packed tree
    ("ref_kernel", _REF), ("ref_params", _A1),
    ("law_kernel", _LAW), ("law_params", _A1),
    *_force_fields(),
    # workspace
    ("W", _A2),                             # (nb, NWORK) kinematics
    ("Ic", _A2),                            # (nb, 13) composite inertias
    ("M", _A2), ("Ms", _A2),                # (nv, nv) mass matrix and its factorised copy
    ("Acc", _A2), ("F", _A2),               # (nb, 6) body accelerations and forces of RNEA
    ("h", _A1), ("tau", _A1), ("Q", _A1),   # (nv,) bias, applied and external generalized force
    ("ref", _A2),                           # (3, n) θ_d, θ̇_d, θ̈_d
    ("p", _A1), ("v", _A1),                 # (nq,), (nv,) the state as used
    ("zero", _A1), ("b", _A1),              # (nv,) zero acceleration, right-hand side of M v̇ = b
)

#: The layout stamp: an empty array whose structured dtype names the fields before it, in order.
#: Numba keys its on-disk cache by the argument types and by the file defining each function, not
#: by this table; through the stamp's type the context's type names the layout, so a reordering of
#: fields of equal types cannot reuse compiled code of the previous order.
LAYOUT_DTYPE = np.dtype([(name, np.uint8) for name, _ in _DATA_FIELDS])

FIELDS = (*_DATA_FIELDS, ("layout", numba.typeof(np.zeros(0, LAYOUT_DTYPE))))

#: The named structure of the context (a ``namedtuple`` of the names of :data:`FIELDS`).
FlightContext = namedtuple("FlightContext", [name for name, _ in FIELDS])
FlightContext.__doc__ = "Fields of the compiled right-hand side's context (module documentation, :data:`FIELDS`)."

#: Numba type of the context tuple the compiled functions take.
CONTEXT = types.Tuple([typ for _, typ in FIELDS])

#: Fields holding kernels (compile-time constants of a bound right-hand side).
KERNEL_FIELDS = tuple(name for name, typ in FIELDS if isinstance(typ, types.FunctionType))


def flight_context(layout, packed, *, gravity: float, quaternion_gain: float, prescribed: bool, reference, law,
                   forces, force_slices, no_force) -> FlightContext:
    """The context of one flight's compiled right-hand side, with a fresh workspace.

    Parameters
    ----------
    layout : StateLayout
        The layout of the flight's state y (:class:`ornithopter.layout.StateLayout`: nq, nv, n, n_force).
    packed : PackedTree
        The model's packed tree (parent, geom, inertia).
    gravity : float [m/s²]
    quaternion_gain : float [1/s]
    prescribed : bool
        The joints are held on the reference.
    reference, law : CompiledKernel
        The joint reference's and the control law's kernels with their parameters.
    forces : sequence of CompiledKernel
        At most :data:`FORCE_SLOTS` force models' kernels.
    force_slices : sequence of (int, int)
        Each force model's (first state within x_f, number of states).
    no_force : numba dispatcher
        The kernel of an empty force slot.

    Returns
    -------
    FlightContext
        Pass ``tuple(context)`` to the compiled functions. Arrays are writable copies
        (the kernels' signatures take plain, not read-only, arrays).
    """
    if len(forces) > FORCE_SLOTS:
        raise ValueError(f"at most {FORCE_SLOTS} force models fit one compiled right-hand side, got {len(forces)}")
    parent = packed.parent.copy()
    nb = parent.shape[0]
    nq, nv, n = layout.nq, layout.nv, layout.n
    slots = {}
    for s in range(FORCE_SLOTS):
        if s < len(forces):
            o, k = force_slices[s]
            slots.update({f"force_kernel_{s}": forces[s].kernel, f"force_params_{s}": forces[s].params.copy(),
                          f"force_offset_{s}": int(o), f"force_size_{s}": int(k)})
        else:
            slots.update({f"force_kernel_{s}": no_force, f"force_params_{s}": np.zeros(1),
                          f"force_offset_{s}": -1, f"force_size_{s}": 0})
    return FlightContext(
        nq=nq, nv=nv, nf=layout.n_force, nb=nb, prescribed=bool(prescribed), gravity=float(gravity),
        quaternion_gain=float(quaternion_gain),
        parent=parent, geom=packed.geom.copy(), inertia=packed.inertia.copy(),
        ref_kernel=reference.kernel, ref_params=reference.params.copy(),
        law_kernel=law.kernel, law_params=law.params.copy(),
        **slots,
        W=np.zeros((nb, NWORK)), Ic=np.zeros((nb, 13)), M=np.zeros((nv, nv)), Ms=np.zeros((nv, nv)),
        Acc=np.zeros((nb, 6)), F=np.zeros((nb, 6)), h=np.zeros(nv), tau=np.zeros(nv), Q=np.zeros(nv),
        ref=np.zeros((3, n)), p=np.zeros(nq), v=np.zeros(nv), zero=np.zeros(nv), b=np.zeros(nv),
        layout=np.zeros(0, LAYOUT_DTYPE))


def remember_kernel_addresses() -> bool:
    """Look up each kernel's compiled address once per (dispatcher, signature), not on every call.

    When a compiled function takes a kernel (an ``@njit`` dispatcher) as a first-class
    function value, Numba unboxes it on every call from Python by asking the dispatcher
    for its compile result and the code's two addresses
    (``numba.experimental.function_type._get_wrapper_address`` and ``_get_jit_address``,
    about 0.1 ms for the pair). The context holds five kernels, so each call of the
    integrator or of the output recorder paid about half a millisecond for lookups
    whose answers never change: a dispatcher's compiled overloads are only ever added.
    This replaces the two lookups, for this package's dispatchers, by ones that remember
    their answer per (dispatcher, signature) for the process; anything else (other code's
    dispatchers, cfuncs, objects with ``__wrapper_address__``) goes to Numba's own lookup
    as before. The addresses are
    the ones Numba would return, so the compiled code runs exactly as before. The one
    exception is a dispatcher compiled again in place (``recompile()``, which the kernels
    of this package never are): its first-class function values keep the first code.

    Returns
    -------
    bool
        True when the lookups remember their answers (installed now or before); False
        when this Numba has no such lookups (nothing is changed).
    """
    try:
        from numba.core.dispatcher import Dispatcher
        from numba.experimental import function_type as ft
    except ImportError:  # pragma: no cover - another Numba layout
        return False
    if getattr(ft._get_wrapper_address, "remembers", False):
        return True
    if not (callable(getattr(ft, "_get_wrapper_address", None)) and callable(getattr(ft, "_get_jit_address", None))):
        return False  # pragma: no cover
    ft._get_wrapper_address = _remembering(ft._get_wrapper_address, Dispatcher)
    ft._get_jit_address = _remembering(ft._get_jit_address, Dispatcher)
    return True


def _of_this_package(dispatcher) -> bool:
    """Whether a dispatcher's Python function belongs to this package (other code's kernels keep Numba's
    lookups, recompiled in place or not)."""
    module = getattr(getattr(dispatcher, "py_func", None), "__module__", None) or ""
    return module == "ornithopter" or module.startswith("ornithopter.")


def _remembering(lookup, dispatcher_type):
    """``lookup(func, sig)`` remembered per (func, sig) for Numba dispatchers with a precise signature."""
    known = {}  # (func, sig) -> address
    # (id(func), id(sig)) -> (func, sig, address): compiled unboxing passes the same signature object on every
    # call (Numba keeps what it unpickles), so most lookups skip hashing the signature's types; the entry
    # holds both objects, so a match by identity is never an id reused by another object
    by_id = {}

    def remembered(func, sig):
        hit = by_id.get((id(func), id(sig)))
        if hit is not None and hit[0] is func and hit[1] is sig:
            return hit[2]
        if not isinstance(func, dispatcher_type) or not _of_this_package(func):
            return lookup(func, sig)
        key = (func, sig)
        addr = known.get(key)
        if addr is None:
            addr = lookup(func, sig)
            if addr <= 0:  # -1: no implementation for an imprecise signature, asked again next time
                return addr
            known[key] = addr
        if len(by_id) >= 4096:  # signatures built afresh on each call (not Numba's unboxing): kept bounded
            by_id.clear()
        by_id[(id(func), id(sig))] = (func, sig, addr)
        return addr

    remembered.remembers = True
    remembered.__wrapped__ = lookup
    remembered.__doc__ = lookup.__doc__
    return remembered
