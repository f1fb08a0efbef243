"""The shape of a robot: the general result of ``robot.forward`` for every model.

A :class:`Shape` is a centreline given at stations (arc lengths ``s_m``, positions ``p``, frames
``R``), with optional curvatures ``u`` (which make the interpolation quintic in position), the
internal force ``n`` and moment ``m`` (rod model), the pressure Jacobians and the solver report.
It knows nothing about robots: models build it (:meth:`Shape.from_rod_solution` for the rod
model). Interpolation is the one of :class:`softshape.mechanics.rod.StationCurveMixin`, shared
with :class:`softshape.mechanics.RodSolution`.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields
from typing import Any

import numpy as np

from .._status import ContactStatus, RodStatus
from .._validation import SoftshapeError, as_array
from ..mechanics.rod import RodSolution, StationCurveMixin, StationJacobians

__all__ = ["Shape"]


def _ro(a: np.ndarray | None) -> np.ndarray | None:
    if a is None:
        return None
    if a.flags.writeable:
        a = a.view()
        a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False, kw_only=True)
class Shape(StationCurveMixin):
    """Centreline and frames of a robot, from any model.

    Parameters
    ----------
    s_m : array_like, shape (N,)
        Arc lengths of the stations [m], non-decreasing, ``N >= 2``, first ``0`` at the base.
        A station may be repeated (one-sided limits of ``n``, ``m``, ``u`` at a section
        boundary or a point load).
    p : array_like, shape (N, 3)
        Positions [m] (world frame).
    R : array_like, shape (N, 3, 3)
        Frames ``[d1 d2 d3]`` (columns, world frame); ``d3`` is the unit tangent.
    n, m : array_like, shape (N, 3), optional
        Internal force [N] and moment [N m] (world frame), rod model.
    u : array_like, shape (N, 3), optional
        Curvature/twist in the material frame [1/m]; enables quintic position and cubic
        quaternion interpolation.
    curve : object, optional
        The model's own curve (e.g. a PH spline of the PH-EB model), kept as is.
    model : str
        Name of the model that produced the shape (``"rod"``, ``"ph-eb"``, ...).
    pressures_pa : array_like, shape (n_chambers,)
        Chamber pressures of this shape [Pa].
    success, status, message, residual, nit, nfev :
        Solver report (scipy style): ``status`` is a :class:`~softshape.RodStatus` (``0``
        converged; the closed-form and PH-EB models report the rod solve they used, or ``0``),
        ``residual`` the boundary-condition residual of the model, ``nit`` its iteration
        count, ``nfev`` its function evaluations. See ``docs/results.md``.
    jacobians : StationJacobians, optional
        Pressure derivatives (tip pose and stations).
    solution : object, optional
        The model's full result (e.g. the :class:`~softshape.mechanics.RodSolution`, or the
        :class:`~softshape.mechanics.contact.ContactSolution` of a solve with obstacles).
    contacts : tuple of Contact
        With obstacles (``robot.forward(P, obstacles=...)``): the contact stations, each with
        ``s_m``, ``position_m``, ``normal``, ``force_n`` (on the robot) and ``obstacle``;
        ``status`` is then a :class:`~softshape.ContactStatus`.
    obstacle_forces_n : ndarray, shape (n_obstacles, 3), optional
        With obstacles: the total force the robot exerts on each obstacle [N].
    max_penetration_m : float
        With obstacles: the largest penetration into any obstacle [m] (0 without).

    Examples
    --------
    >>> import numpy as np
    >>> s = np.linspace(0, 0.1, 5)
    >>> shp = Shape(s_m=s, p=np.c_[s, 0 * s, 0 * s],
    ...             R=np.repeat(np.array([[[0, 0, 1], [0, 1, 0], [-1, 0, 0]]]), 5, 0),
    ...             model="straight")
    >>> shp.points(3)[:, 0].tolist()
    [0.0, 0.05, 0.1]
    """

    s_m: np.ndarray
    p: np.ndarray
    R: np.ndarray
    n: np.ndarray | None = None
    m: np.ndarray | None = None
    u: np.ndarray | None = None
    curve: Any = None
    model: str = ""
    pressures_pa: np.ndarray = field(default_factory=lambda: np.zeros(0))
    success: bool = True
    status: RodStatus = RodStatus.CONVERGED
    message: str = ""
    residual: float = 0.0
    nit: int = 0
    nfev: int = 0
    jacobians: StationJacobians | None = field(default=None, repr=False)
    solution: Any = field(default=None, repr=False)
    contacts: tuple = ()
    obstacle_forces_n: np.ndarray | None = field(default=None, repr=False)
    max_penetration_m: float = 0.0
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        s = as_array(self.s_m, "Shape.s_m", shape=(None,), unit="m")
        N = s.shape[0]
        if N < 2:
            raise SoftshapeError(f"Shape.s_m has {N} station(s): expected at least 2")
        if np.any(np.diff(s) < 0) or not s[-1] > s[0]:
            raise SoftshapeError(
                "Shape.s_m [m]: expected non-decreasing arc lengths with s[-1] > s[0]"
            )
        set_(self, "s_m", _ro(s))
        set_(self, "p", _ro(as_array(self.p, "Shape.p", shape=(N, 3), unit="m")))
        set_(self, "R", _ro(as_array(self.R, "Shape.R", shape=(N, 3, 3))))
        for name, unit in (("n", "N"), ("m", "N m"), ("u", "1/m")):
            v = getattr(self, name)
            if v is not None:
                set_(self, name, _ro(as_array(v, f"Shape.{name}", shape=(N, 3), unit=unit)))
        set_(
            self,
            "pressures_pa",
            _ro(as_array(self.pressures_pa, "Shape.pressures_pa", unit="Pa").reshape(-1)),
        )
        if self.jacobians is not None and not isinstance(self.jacobians, StationJacobians):
            raise SoftshapeError(
                f"Shape.jacobians = {type(self.jacobians).__name__}: expected StationJacobians"
            )
        set_(self, "model", str(self.model))
        set_(self, "success", bool(self.success))
        # a contact solve reports a ContactStatus; every other model a RodStatus
        if not isinstance(self.status, ContactStatus):
            set_(self, "status", RodStatus(int(self.status)))
        set_(self, "message", str(self.message))
        set_(self, "residual", float(self.residual))
        set_(self, "nit", int(self.nit))
        set_(self, "nfev", int(self.nfev))

    @classmethod
    def _trusted(cls, **values: Any) -> Shape:
        """A shape from arrays a model built itself (float64, the documented shapes, plain
        Python scalars and a :class:`~softshape.RodStatus`): no checks, arrays shared as
        read-only views. Missing fields take their defaults."""
        obj = object.__new__(cls)
        d = obj.__dict__  # a frozen dataclass without slots: its fields live here
        for name, default, factory in _field_defaults(cls):
            v = values.get(name, MISSING)
            if v is MISSING:
                v = factory() if factory is not None else default
            elif name in _ARRAY_FIELDS:
                v = _ro(v)
            d[name] = v
        return obj

    @classmethod
    def from_rod_solution(
        cls, sol: RodSolution, *, pressures_pa: object = None, model: str = "rod", curve: Any = None
    ) -> Shape:
        """The shape of a :class:`~softshape.mechanics.RodSolution` (arrays shared, not copied).

        Parameters
        ----------
        sol : RodSolution
            A rod solve.
        pressures_pa : array_like, optional
            Pressures to report [Pa]; default the solve's own.
        model : str
            Model name, default ``"rod"``.
        curve : object, optional
            A curve to attach.
        """
        if not isinstance(sol, RodSolution):
            raise SoftshapeError(f"sol = {type(sol).__name__}: expected a RodSolution")
        if pressures_pa is None:
            P = sol.pressures_pa
        else:
            P = as_array(pressures_pa, "pressures_pa", unit="Pa").reshape(-1)
        # a RodSolution holds checked float64 arrays of the right shapes: trusted
        return cls._trusted(
            s_m=sol.s_m,
            p=sol.p,
            R=sol.R,
            n=sol.n,
            m=sol.m,
            u=sol.u,
            curve=curve,
            model=model,
            pressures_pa=P,
            success=sol.success,
            status=sol.status,
            message=sol.message,
            residual=float(sol.residual),
            nit=int(sol.nit),
            nfev=int(sol.nfev),
            jacobians=sol.jacobians,
            solution=sol,
            _cache=sol._cache,
        )

    @property
    def has_internal_wrench(self) -> bool:
        """Whether the shape carries the internal force and moment (rod model)."""
        return self.n is not None and self.m is not None

    @property
    def has_jacobian(self) -> bool:
        """Whether pressure Jacobians are available."""
        return self.jacobians is not None

    def __repr__(self) -> str:
        tip = np.array2string(self.p[-1] * 1e3, precision=3)
        return (
            f"Shape(model={self.model!r}, stations={len(self.s_m)}, "
            f"length={self.length_m * 1e3:.4g} mm, tip={tip} mm, success={self.success})"
        )


_ARRAY_FIELDS = frozenset(("s_m", "p", "R", "n", "m", "u", "pressures_pa"))


def _field_defaults(cls: type) -> tuple[tuple[str, Any, Any], ...]:
    """``(name, default, default_factory or None)`` of every field of a Shape class."""
    hit = _FIELD_DEFAULTS.get(cls)
    if hit is None:
        hit = tuple(
            (f.name, f.default, None if f.default_factory is MISSING else f.default_factory)
            for f in fields(cls)
        )
        _FIELD_DEFAULTS[cls] = hit
    return hit


_FIELD_DEFAULTS: dict[type, tuple[tuple[str, Any, Any], ...]] = {}
