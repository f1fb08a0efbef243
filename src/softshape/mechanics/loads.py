"""External loads on a rod: gravity, a tip wrench and point wrenches (dead loads, world frame).

All loads are *dead* loads: their directions are fixed in the world frame and do not follow the
deforming rod. Vectors are in the world frame, SI units (m/s^2, N, N m); arc lengths in m from
the clamped base.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import SoftshapeError, as_array, as_finite_float

__all__ = ["Loads", "PointLoad"]


def _vec3(value: object, name: str, unit: str) -> np.ndarray:
    a = as_array(value, name, shape=(3,), unit=unit).copy()
    a.flags.writeable = False
    return a


_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False


@dataclass(frozen=True, eq=False, init=False)
class PointLoad:
    """A concentrated wrench applied to the rod at arc length ``s_m`` (world frame, dead load).

    Parameters
    ----------
    s_m : float
        Arc length of the point of application [m], from the clamped base, in ``[0, L]``
        (checked by the solver, which knows ``L``). A load at ``s_m = 0`` acts on the clamp
        and does not deform the rod; a load at ``s_m = L`` adds to the tip wrench.
    force : array_like, shape (3,)
        Force [N], world frame.
    moment : array_like, shape (3,)
        Moment [N m], world frame.
    """

    s_m: float
    force: np.ndarray
    moment: np.ndarray

    def __init__(
        self, s_m: float, force: object = (0.0, 0.0, 0.0), moment: object = (0.0, 0.0, 0.0)
    ) -> None:
        object.__setattr__(
            self, "s_m", as_finite_float(s_m, "PointLoad.s_m", unit="m", nonnegative=True)
        )
        object.__setattr__(self, "force", _vec3(force, "PointLoad.force", "N"))
        object.__setattr__(self, "moment", _vec3(moment, "PointLoad.moment", "N m"))

    def scaled(self, factor: float) -> PointLoad:
        """The same load with force and moment multiplied by ``factor``."""
        return PointLoad(self.s_m, self.force * factor, self.moment * factor)

    def _key(self) -> tuple:
        return (self.s_m, tuple(self.force.tolist()), tuple(self.moment.tolist()))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PointLoad):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        return (
            f"PointLoad(s_m={self.s_m!r}, force={self.force.tolist()!r}, "
            f"moment={self.moment.tolist()!r})"
        )


@dataclass(frozen=True, eq=False, init=False)
class Loads:
    """External loads on a rod, all dead loads in the world frame (SI).

    Parameters
    ----------
    gravity : array_like, shape (3,), or None
        Gravitational acceleration [m/s^2]; the rod's self weight is ``mu * gravity`` per unit
        length. ``None`` means "the robot's default gravity" (resolve it with
        :meth:`resolved` before calling the solver); ``(0, 0, 0)`` means no gravity.
    tip_force : array_like, shape (3,)
        Force at the tip [N], ``n(L) = tip_force``.
    tip_moment : array_like, shape (3,)
        Moment at the tip [N m], ``m(L) = tip_moment``.
    point_loads : sequence of PointLoad
        Concentrated wrenches along the rod.

    Examples
    --------
    >>> from softshape.mechanics import Loads, PointLoad
    >>> loads = Loads(gravity=(0, 0, -9.81), tip_force=(0, 0, -1.962),
    ...               point_loads=[PointLoad(0.15, force=(0.5, 0, 0))])
    """

    gravity: np.ndarray | None
    tip_force: np.ndarray
    tip_moment: np.ndarray
    point_loads: tuple[PointLoad, ...] = field(default=())
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __init__(
        self,
        *,
        gravity: object = None,
        tip_force: object = (0.0, 0.0, 0.0),
        tip_moment: object = (0.0, 0.0, 0.0),
        point_loads: object = (),
    ) -> None:
        g = None if gravity is None else _vec3(gravity, "Loads.gravity", "m/s^2")
        object.__setattr__(self, "gravity", g)
        object.__setattr__(self, "tip_force", _vec3(tip_force, "Loads.tip_force", "N"))
        object.__setattr__(self, "tip_moment", _vec3(tip_moment, "Loads.tip_moment", "N m"))
        if isinstance(point_loads, PointLoad):
            point_loads = (point_loads,)
        try:
            pls = tuple(point_loads)  # type: ignore[arg-type]
        except TypeError:
            raise SoftshapeError(
                f"Loads.point_loads = {point_loads!r}: expected a sequence of PointLoad"
            ) from None
        for i, pl in enumerate(pls):
            if not isinstance(pl, PointLoad):
                raise SoftshapeError(
                    f"Loads.point_loads[{i}] = {pl!r}: expected a softshape.PointLoad"
                )
        object.__setattr__(self, "point_loads", pls)
        # solver set-up derived from these (immutable) loads, keyed by the rod
        object.__setattr__(self, "_cache", {})

    # -- derived ------------------------------------------------------------------------------
    @property
    def is_resolved(self) -> bool:
        """``True`` when the gravity is given explicitly (not ``None``)."""
        return self.gravity is not None

    def resolved(self, default_gravity: object) -> Loads:
        """These loads with ``gravity=None`` replaced by ``default_gravity`` [m/s^2].

        Returns ``self`` when the gravity is already given.
        """
        if self.gravity is not None:
            return self
        return Loads(
            gravity=default_gravity,
            tip_force=self.tip_force,
            tip_moment=self.tip_moment,
            point_loads=self.point_loads,
        )

    def scaled(self, factor: float) -> Loads:
        """All loads (gravity included) multiplied by ``factor`` (used for load continuation)."""
        f = float(factor)
        return Loads(
            gravity=None if self.gravity is None else self.gravity * f,
            tip_force=self.tip_force * f,
            tip_moment=self.tip_moment * f,
            point_loads=tuple(pl.scaled(f) for pl in self.point_loads),
        )

    def _with_point_forces(self, s_m: list, forces: np.ndarray) -> Loads:
        """These loads plus point forces ``forces`` (k, 3) [N] at arc lengths ``s_m`` (k,) [m],
        from finite values the caller produced itself (no argument checks: the contact
        solver's rod solves, a few per Newton step)."""
        extra = []
        for s, f in zip(s_m, forces, strict=True):
            pl = object.__new__(PointLoad)
            force = np.array(f, dtype=float)
            force.flags.writeable = False
            object.__setattr__(pl, "s_m", float(s))
            object.__setattr__(pl, "force", force)
            object.__setattr__(pl, "moment", _ZERO3)
            extra.append(pl)
        out = object.__new__(Loads)
        for name in ("gravity", "tip_force", "tip_moment"):
            object.__setattr__(out, name, getattr(self, name))
        object.__setattr__(out, "point_loads", self.point_loads + tuple(extra))
        object.__setattr__(out, "_cache", {})
        return out

    def _key(self) -> tuple:
        g = None if self.gravity is None else tuple(self.gravity.tolist())
        return (
            g,
            tuple(self.tip_force.tolist()),
            tuple(self.tip_moment.tolist()),
            tuple(pl._key() for pl in self.point_loads),
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Loads):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        g = None if self.gravity is None else self.gravity.tolist()
        return (
            f"Loads(gravity={g!r}, tip_force={self.tip_force.tolist()!r}, "
            f"tip_moment={self.tip_moment.tolist()!r}, point_loads={self.point_loads!r})"
        )
