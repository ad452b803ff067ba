"""The force-model interface shared by the aerodynamic models, and their result object."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Mapping, Optional

import numpy as np

from ..kinematics import TreeArrays, tree_arrays
from ..vehicle.description import Vehicle
from ..errors import InputError
from ..layout import V_P, V_U
from ..limits import LIMITS, violation
from ..dynamics.recursive import pack_tree, repack_tree
from ..protocols import CompiledKernel, ForceModel
from ._kernel import (D_AIRSPEED, D_ALPHA, D_CD, D_CL, D_DRAG, D_F_0, D_F_B, D_LIFT, D_M_0, D_M_B, D_R_0,
                      N_DETAIL, aero_force, aero_force_field, force_kernel, kernels, pack_data, strip_loads,
                      strip_positions)
from .environment import Environment
from .geometry import DEFAULT_STRIPS, StripGeometry, strip_geometry
from .parasite import parasite_drag_force, parasite_params, with_parasite_drag

__all__ = ["ForceModel", "AeroModel", "AeroResult", "SurfaceLoads"]


@dataclass(frozen=True)
class SurfaceLoads:
    """Loads of one lifting surface, summed over its strips.

    Attributes
    ----------
    force_0 : (3,) ndarray [N]
        Force in the fuselage frame K_0.
    moment_0 : (3,) ndarray [N m]
        Moment about the fuselage-frame origin, in K_0.
    lift, drag : float [N]
        Sums of the strip lifts (⟂ local flow, toward the normal side) and drags (∥ local flow).
    """

    force_0: np.ndarray
    moment_0: np.ndarray
    lift: float
    drag: float


@dataclass(frozen=True, eq=False)
class AeroResult:
    """Everything an aerodynamic model computed at one instant.

    Attributes
    ----------
    t : float [s]
    Q : (nv,) ndarray [N, N m]
        Generalized aerodynamic force, conjugate to v (right-hand side of the
        equations of motion, M v̇ + C v + g = τ + Q).
    xdot : (n_states,) ndarray
        Rates of the model's states.
    strips : StripGeometry
    force_b, moment_b : (ns, 3) ndarray [N, N m]
        Strip force and moment about the strip's quarter-chord point, in the
        strip's body frame.
    force_0 : (ns, 3) ndarray [N]
        Strip force in K_0.
    moment_0 : (ns, 3) ndarray [N m]
        Strip moment about the K_0 origin (the fuselage reference point), in K_0.
    position_0 : (ns, 3) ndarray [m]
        Strip quarter-chord points in K_0.
    alpha : (ns,) ndarray [rad]
        Angle of attack used by the section model (the effective, lagged one
        for the unsteady models).
    airspeed : (ns,) ndarray [m/s]
        Local airspeed at the quarter chord, spanwise component dropped.
    cl, cd : (ns,) ndarray [-]
        Strip lift and drag divided by ½ ρ U² c Δy.
    lift, drag : (ns,) ndarray [N]
        Strip force components ⟂ (toward the normal side) and ∥ to the local flow.
    surfaces : dict of str to SurfaceLoads
    parasite_force_0, parasite_moment_0 : (3,) ndarray [N, N m]
        The fuselage parasite drag (:mod:`ornithopter.aero.parasite`) in K_0 and its moment about the
        K_0 origin (zeros without a vehicle ``parasite_drag``).
    """

    t: float
    Q: np.ndarray
    xdot: np.ndarray
    strips: StripGeometry
    force_b: np.ndarray
    moment_b: np.ndarray
    force_0: np.ndarray
    moment_0: np.ndarray
    position_0: np.ndarray
    alpha: np.ndarray
    airspeed: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    lift: np.ndarray
    drag: np.ndarray
    surfaces: dict
    parasite_force_0: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    parasite_moment_0: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))

    @property
    def total_force_0(self) -> np.ndarray:
        """(3,) ndarray [N]: resultant force in K_0, strips and parasite drag (equals ``Q[:3]``)."""
        return self.force_0.sum(axis=0) + self.parasite_force_0

    @property
    def total_moment_0(self) -> np.ndarray:
        """(3,) ndarray [N m]: resultant moment about the K_0 origin (equals ``Q[3:6]``)."""
        return self.moment_0.sum(axis=0) + self.parasite_moment_0

    def to_pandas(self):
        """Per-strip table (pandas DataFrame), one row per strip."""
        import pandas as pd

        s = self.strips
        data = {
            "surface": [s.surface_names[i] for i in s.surface],
            "span_fraction": s.span_fraction, "chord": s.chord, "width": s.width,
            "alpha": self.alpha, "airspeed": self.airspeed, "cl": self.cl, "cd": self.cd,
            "lift": self.lift, "drag": self.drag,
        }
        for k, name in enumerate("xyz"):
            data[f"r_0_{name}"] = self.position_0[:, k]
            data[f"F_0_{name}"] = self.force_0[:, k]
            data[f"M_0_{name}"] = self.moment_0[:, k]
        return pd.DataFrame(data)


_DUMMY_DETAIL = np.zeros((1, N_DETAIL))


class AeroModel:
    """Base class of the blade-element aerodynamic models (see :mod:`ornithopter.aero`).

    Parameters
    ----------
    vehicle : Vehicle or Model
        The vehicle (or an equations-of-motion model with a ``vehicle``
        attribute); never modified.
    params : the model's parameter dataclass, optional
    environment : Environment, optional
        Default: sea-level ISA density, no wind.
    n_strips : int
        Strips per surface (default 20).
    strips_per_surface, groups, aspect_ratios : mapping, optional
        See :func:`~ornithopter.aero.geometry.strip_geometry`.
    """

    #: Name used by :func:`~ornithopter.aero.make_model` and the CLI.
    name = ""
    #: Parameter dataclass of the model.
    params_type: type = type(None)
    #: States per strip.
    states_per_strip = 0
    _kind = -1

    def __init__(self, vehicle, *, params=None, environment: Optional[Environment] = None,
                 n_strips: int = DEFAULT_STRIPS, strips_per_surface: Optional[Mapping[str, int]] = None,
                 groups: Optional[Mapping[str, str]] = None, aspect_ratios: Optional[Mapping[str, float]] = None,
                 _strips: Optional[StripGeometry] = None):
        veh = vehicle if isinstance(vehicle, Vehicle) else getattr(vehicle, "vehicle", None)
        if not isinstance(veh, Vehicle):
            raise TypeError(f"expected a Vehicle or a Model with a .vehicle, got {type(vehicle).__name__}")
        if params is None:
            params = self.params_type()
        if not isinstance(params, self.params_type):
            raise TypeError(f"{type(self).__name__} needs {self.params_type.__name__} parameters, "
                            f"got {type(params).__name__}")
        environment = Environment() if environment is None else environment
        if not isinstance(environment, Environment):
            raise TypeError(f"environment must be an Environment, got {type(environment).__name__}")
        strips = _strips if _strips is not None else strip_geometry(
            veh, n_strips, strips_per_surface=strips_per_surface, groups=groups, aspect_ratios=aspect_ratios)
        tree = tree_arrays(veh)
        self._assemble(veh, params, environment, strips, tree, pack_tree(tree))

    def _assemble(self, vehicle, params, environment, strips, tree, packed, strip_packed=None) -> None:
        """Set every attribute from checked parts; ``strip_packed`` is ``strips.packed()`` when known."""
        self._vehicle = vehicle
        self._params = params
        self._environment = environment
        self._strips = strips
        self._tree = tree
        self._packed = packed
        self._tree_f, self._parent = packed.geom, packed.parent
        self._strip_f, self._strip_i = strips.packed() if strip_packed is None else strip_packed
        self._par = np.ascontiguousarray(self._parameter_rows(), dtype=float)
        self._rho = float(environment.density)
        self._wind = np.ascontiguousarray(np.array(environment.wind_i, dtype=float).reshape(1, 3))
        self._gust = environment.gust
        self._x_empty = np.zeros(self.n_states)
        self._nv = self._tree.nv
        self._data = pack_data(self._kind, self._tree_f, self._parent, self._strip_f, self._strip_i, self._par,
                               self._rho, self._wind)
        drag = getattr(vehicle, "parasite_drag", None)
        self._pd = None if drag is None or drag.drag_area == 0.0 else parasite_params(drag, self._rho,
                                                                                       environment.wind_i)

    def _variant(self, *, vehicle=None, params=None, environment=None) -> "AeroModel":
        """A copy with some parts replaced, reusing the strips, tree and packed arrays that do not change."""
        new = object.__new__(type(self))
        vehicle = self._vehicle if vehicle is None else vehicle
        strips, tree, packed = self._strips, self._tree, self._packed
        if vehicle is not self._vehicle:
            strips = strips.with_vehicle(vehicle)
            if vehicle.bodies != self._vehicle.bodies:
                tree = tree_arrays(vehicle)
                packed = repack_tree(packed, self._tree, tree)
        strip_packed = (self._strip_f, self._strip_i) if strips is self._strips else None
        new._assemble(vehicle, self._params if params is None else params,
                      self._environment if environment is None else environment, strips, tree, packed, strip_packed)
        return new

    # ---------------------------------------------------------------- views
    @property
    def vehicle(self) -> Vehicle:
        """Vehicle: the vehicle the strips were cut from."""
        return self._vehicle

    @property
    def tree(self) -> TreeArrays:
        """TreeArrays: the vehicle's tree."""
        return self._tree

    @property
    def strips(self) -> StripGeometry:
        """StripGeometry: the blade-element strips."""
        return self._strips

    @property
    def params(self):
        """The model's (frozen) parameter dataclass."""
        return self._params

    @property
    def environment(self) -> Environment:
        """Environment: density and wind."""
        return self._environment

    @property
    def nv(self) -> int:
        """int: length of the velocity vector v."""
        return self._tree.nv

    @property
    def n_states(self) -> int:
        """int: number of model states integrated with the mechanical state."""
        return self.states_per_strip * self._strips.n

    @property
    def parameter_rows(self) -> np.ndarray:
        """(ns, P) ndarray: the section parameter rows passed to the kernel (read-only copy)."""
        return self._par.copy()

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(vehicle={self._vehicle.name!r}, strips={self._strips.n}, "
                f"n_states={self.n_states}, params={self._params!r})")

    # -------------------------------------------------------------- variants
    def with_params(self, **changes) -> "AeroModel":
        """A copy with some parameters changed (``dataclasses.replace``), same strips and environment."""
        return self._variant(params=dataclasses.replace(self._params, **changes))

    def with_environment(self, environment: Environment) -> "AeroModel":
        """A copy flying in another environment."""
        if not isinstance(environment, Environment):
            raise TypeError(f"environment must be an Environment, got {type(environment).__name__}")
        return self._variant(environment=environment)

    def with_vehicle(self, vehicle, *, params=None) -> "AeroModel":
        """The same model of a changed vehicle (and optionally other parameters), reusing what did not change.

        Made for parameter changes (trim parameters, a Monte Carlo case's
        masses or aerodynamic scales): the strips follow the new surfaces
        through :meth:`StripGeometry.with_vehicle
        <ornithopter.aero.geometry.StripGeometry.with_vehicle>` (incidence and
        twist-gain changes update three arrays; any other surface change cuts
        the strips again with the same options), the packed tree is repacked
        only where the joints changed, and the section parameter rows and
        packed kernel data are recomputed.

        Parameters
        ----------
        vehicle : Vehicle or Model
            The changed vehicle (or a model with a ``vehicle`` attribute), of the
            same tree topology.
        params : the model's parameter dataclass, optional
            Default: this model's parameters.

        Returns
        -------
        AeroModel
            Of this model's type, in this model's environment; ``self`` when
            neither the vehicle nor the parameters change. Equal to
            ``type(self)(vehicle, params=..., environment=..., n_strips=...)``
            built from scratch with this model's strip options, to the last bit.

        Raises
        ------
        InputError
            When the tree topology differs (key ``vehicle``): build the model anew.
        TypeError
            When ``vehicle`` or ``params`` has the wrong type.
        """
        veh = vehicle if isinstance(vehicle, Vehicle) else getattr(vehicle, "vehicle", None)
        if not isinstance(veh, Vehicle):
            raise TypeError(f"expected a Vehicle or a Model with a .vehicle, got {type(vehicle).__name__}")
        if params is not None and not isinstance(params, self.params_type):
            raise TypeError(f"{type(self).__name__} needs {self.params_type.__name__} parameters, "
                            f"got {type(params).__name__}")
        if veh is self._vehicle and (params is None or params == self._params):
            return self
        if veh.parent_indices != self._vehicle.parent_indices:
            raise InputError("vehicle", list(veh.parent_indices),
                             f"with_vehicle needs the same tree topology (parent indices "
                             f"{list(self._vehicle.parent_indices)}); a different tree needs a new model")
        return self._variant(vehicle=veh, params=params)

    # ------------------------------------------------------------- subclass
    def _parameter_rows(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _steady_state(self, detail: np.ndarray) -> np.ndarray:
        """States in equilibrium with the instantaneous flow (from the detail columns)."""
        return np.zeros(self.n_states)

    # ---------------------------------------------------------------- calls
    def _wind_array(self, t, p):
        if self._gust is None and self._environment.field is None:
            return self._wind
        pos = strip_positions(self._tree_f, self._parent, self._strip_f, self._strip_i, p)
        return np.ascontiguousarray(self._environment.wind_at(t, pos))

    def _check(self, p, v, x):
        p = np.ascontiguousarray(p, dtype=float)
        v = np.ascontiguousarray(v, dtype=float)
        if p.shape != (self._tree.nq,) or v.shape != (self._tree.nv,):
            raise ValueError(f"p and v must have shapes ({self._tree.nq},) and ({self._tree.nv},), "
                             f"got {p.shape} and {v.shape}")
        if x is None:
            x = self._x_empty
        else:
            x = np.ascontiguousarray(x, dtype=float)
            if x.shape != (self.n_states,):
                raise ValueError(f"x must have shape ({self.n_states},), got {x.shape}")
        return p, v, x

    def generalized_force(self, t: float, p, v, x=None) -> tuple[np.ndarray, np.ndarray]:
        """Generalized aerodynamic force and model-state rates (the fast path).

        Parameters
        ----------
        t : float [s]
        p : (7 + n,) ndarray
            Position state [r (K_I) [m], η (scalar first), θ [rad]].
        v : (6 + n,) ndarray
            Velocity state [v (K_0) [m/s], ω (K_0) [rad/s], θ̇ [rad/s]].
        x : (n_states,) ndarray, optional
            Model states (not needed when ``n_states == 0``; None means zeros).

        Returns
        -------
        Q : (6 + n,) ndarray [N, N m]
            Generalized force conjugate to v, on the right-hand side.

        Notes
        -----
        For speed the arguments are not checked: pass C-contiguous float64
        arrays of the right lengths (``evaluate`` checks them).
        xdot : (n_states,) ndarray
        """
        if x is None:
            x = self._x_empty
        out = strip_loads(self._kind, self._data, p, v, x, self._wind_array(t, p), False, _DUMMY_DETAIL)
        nv = self._nv
        if self._pd is not None:
            parasite_drag_force(p, v, self._pd, out[:nv])
        return out[:nv], out[nv:]

    def compiled_kernel(self) -> CompiledKernel | None:
        """The strips' force kernel with this model's packed constants, or None with a gust function.

        Returns
        -------
        ornithopter.protocols.CompiledKernel or None
            The force kernel of this model's section model
            (:func:`ornithopter.aero._kernel.kernels`, compiling that model's
            strip loop only) and the packed tree, strips, section parameters,
            density and constant wind; None when the environment has a gust
            function (evaluated from Python). With a frozen wind field
            (``Environment.field``) the kernel is the wind-field one with the
            field's parameters appended. With a vehicle ``parasite_drag``, the kernel of
            :func:`ornithopter.aero.parasite.with_parasite_drag` adds the fuselage drag.
        """
        if self._gust is not None:
            return None
        field = self._environment.field
        data = self._data if field is None else np.concatenate([self._data, field.packed])
        if self._pd is not None:  # the parasite-drag kernels call the strips' kernels of any kind
            kernel, data = with_parasite_drag(aero_force if field is None else aero_force_field, data, self._pd)
            return CompiledKernel(kernel, data)
        force, in_field, _ = kernels(self._kind)
        return CompiledKernel(force_kernel(force if field is None else in_field), data)

    def evaluate(self, t: float, p, v, x=None) -> AeroResult:
        """All per-strip and per-surface loads at one instant (the inspection path).

        Parameters as :meth:`generalized_force`; returns an :class:`AeroResult`.
        """
        p, v, x = self._check(p, v, x)
        detail = np.zeros((self._strips.n, N_DETAIL))
        wind = self._wind_array(t, p)
        out = strip_loads(self._kind, self._data, p, v, x, wind, True, detail)
        pf = pm = None
        if self._pd is not None:
            before = out[:self._nv].copy()
            parasite_drag_force(p, v, self._pd, out[:self._nv])
            pf, pm = out[V_U:V_U + 3] - before[V_U:V_U + 3], out[V_P:V_P + 3] - before[V_P:V_P + 3]
        return self._result(t, out[:self._nv], out[self._nv:], detail, pf, pm)

    def initial_state(self, t: float, p, v) -> np.ndarray:
        """Model states in equilibrium with the current flow (steady lag states).

        Returns
        -------
        x0 : (n_states,) ndarray
        """
        p, v, _ = self._check(p, v, None)
        detail = np.zeros((self._strips.n, N_DETAIL))
        strip_loads(self._kind, self._data, p, v, np.zeros(self.n_states), self._wind_array(t, p), True, detail)
        return self._steady_state(detail)

    def _result(self, t, Q, xdot, detail, parasite_force=None, parasite_moment=None) -> AeroResult:
        d = detail
        s = self._strips
        F0 = d[:, D_F_0:D_F_0 + 3].copy()
        M0 = d[:, D_M_0:D_M_0 + 3].copy()
        surfaces = {}
        for name, sl in zip(s.surface_names, s.slices):
            surfaces[name] = SurfaceLoads(F0[sl].sum(axis=0), M0[sl].sum(axis=0),
                                          float(d[sl, D_LIFT].sum()), float(d[sl, D_DRAG].sum()))
        return AeroResult(
            t=float(t), Q=Q, xdot=xdot, strips=s,
            force_b=d[:, D_F_B:D_F_B + 3].copy(), moment_b=d[:, D_M_B:D_M_B + 3].copy(), force_0=F0, moment_0=M0,
            position_0=d[:, D_R_0:D_R_0 + 3].copy(), alpha=d[:, D_ALPHA].copy(), airspeed=d[:, D_AIRSPEED].copy(),
            cl=d[:, D_CL].copy(), cd=d[:, D_CD].copy(), lift=d[:, D_LIFT].copy(), drag=d[:, D_DRAG].copy(),
            surfaces=surfaces,
            parasite_force_0=np.zeros(3) if parasite_force is None else np.asarray(parasite_force, dtype=float),
            parasite_moment_0=np.zeros(3) if parasite_moment is None else np.asarray(parasite_moment, dtype=float),
        )


def _check_positive(key, value, *, allow_zero=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or violation("parameter", value) is not None \
            or value < 0 or (value == 0 and not allow_zero):
        raise InputError(key, value, "must be a " + ("non-negative" if allow_zero else "positive") + " number"
                         f" ({LIMITS['parameter'].rule})")
    return float(value)


def _check_number(key, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or violation("parameter", value) is not None:
        raise InputError(key, value, f"must be a finite number ({LIMITS['parameter'].rule})")
    return float(value)


def _check_slope(key, value):
    if isinstance(value, str):
        if value not in ("thin_airfoil", "helmbold", "jones"):
            raise InputError(key, value, "lift slope must be 'thin_airfoil', 'helmbold', 'jones' or a number [1/rad]")
        return value
    return _check_positive(key, value)
