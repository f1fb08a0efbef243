"""A closed-form toy forward model for exercising and benchmarking the sweep machinery.

**Not physics.** :func:`constant_curvature_forward` bends the whole robot into one circular arc
whose material curvature is ``sum_j Psi_j P_j (sin beta_j, -cos beta_j, 0) / (E1 I1)`` (every
chamber's moment over the first section's unpressurised stiffness) plus the mean curvature
``L d3 x F / (2 E1 I1)`` of the tip force ``F`` on the straight robot; model ``"rod"`` uses it
as is, model ``"ph-eb"`` scales it by ``1 + PH_EB_GAIN_OFFSET`` (so that the model-vs-rod
error columns have something to show). It costs microseconds, which is what the sweep tests
and the infrastructure benchmark need, and it offers the duck-typed
:class:`~softshape.models.Shape` interface of the sweep recorder: ``points(n)``,
``tip_position``, ``tip_rotation``, ``success``, ``nit``, ``message`` and ``curve`` (with
``control_points``, for ``"ph-eb"``).

Use it as ``ForwardEvaluator(forward=constant_curvature_forward)`` (test support, not part
of the package).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from softshape._geometry import rotation_exp
from softshape._validation import SoftshapeError

__all__ = ["PH_EB_GAIN_OFFSET", "ArcCurve", "ArcShape", "constant_curvature_forward"]

#: Relative curvature offset of the toy ``"ph-eb"`` model.
PH_EB_GAIN_OFFSET = 0.02


@dataclass(frozen=True)
class ArcCurve:
    """Curve attached to toy ``"ph-eb"`` shapes: six points of the arc as control points [m]."""

    control_points: np.ndarray


@dataclass(frozen=True, eq=False)
class ArcShape:
    """A circular arc of length ``length_m`` with constant material curvature ``u`` (u3 = 0)."""

    base_position_m: np.ndarray
    base_rotation: np.ndarray
    u: np.ndarray
    length_m: float
    model: str = "rod"
    curve: Any = None
    success: bool = True
    nit: int = 0
    message: str = ""

    def at(self, s: object) -> np.ndarray:
        """Positions at arc lengths ``s`` [m] -> ``(*s.shape, 3)`` [m]."""
        s = np.asarray(s, dtype=float)
        k = float(np.linalg.norm(self.u))
        e3 = np.array([0.0, 0.0, 1.0])
        if k == 0.0:
            local = s[..., None] * e3
        else:
            a = self.u / k
            side = np.array([a[1], -a[0], 0.0])  # a x e3
            local = (np.sin(k * s) / k)[..., None] * e3 + ((1 - np.cos(k * s)) / k)[
                ..., None
            ] * side
        return self.base_position_m + local @ self.base_rotation.T

    def points(self, n: int = 100) -> np.ndarray:
        """``n`` points uniform in arc length, base to tip -> ``(n, 3)`` [m]."""
        return self.at(np.linspace(0.0, self.length_m, n))

    @property
    def tip_position(self) -> np.ndarray:
        return self.at(self.length_m)

    @property
    def tip_rotation(self) -> np.ndarray:
        return self.base_rotation @ rotation_exp(self.u * self.length_m)


def constant_curvature_forward(
    robot: Any, pressures_pa: object, *, loads: Any = None, model: str = "rod"
) -> ArcShape:
    """Toy forward model (see the module docstring): the robot as one circular arc.

    Parameters
    ----------
    robot : Robot
    pressures_pa : array_like, shape (n_chambers,)
        Chamber pressures [Pa].
    loads : Loads, optional
        Only ``loads.tip_force`` [N] is used.
    model : {"rod", "ph-eb"}
    """
    if model not in ("rod", "ph-eb"):
        raise SoftshapeError(f"model = {model!r}: the toy model knows 'rod' and 'ph-eb'")
    p = robot.check_pressures(pressures_pa)
    sec = robot.sections[0]
    ei = sec.youngs_modulus_pa * sec.second_moment_m4[0]
    u = np.zeros(3)
    for c, P in zip(robot.chambers, p, strict=True):
        u += c.psi_m3 * P * c.moment_direction
    R0 = np.asarray(robot.base_rotation, dtype=float)
    L = robot.length_m
    if loads is not None:
        F = np.asarray(loads.tip_force, dtype=float)
        d = L * R0[:, 2]
        u += R0.T @ np.cross(d, F) / 2.0
    u /= ei
    u[2] = 0.0
    if model == "ph-eb":
        u *= 1.0 + PH_EB_GAIN_OFFSET
    shape = ArcShape(
        base_position_m=np.asarray(robot.base_position_m, dtype=float),
        base_rotation=R0,
        u=u,
        length_m=L,
        model=model,
    )
    if model == "ph-eb":
        object.__setattr__(shape, "curve", ArcCurve(control_points=shape.points(6)))
    return shape
