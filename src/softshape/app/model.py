"""The state and computations of the browser app, free of any user interface.

:class:`AppModel` holds the robot, the slider values and the target's control points, and
answers with frozen results: the forward shapes of the pressures (rod and PH-EB), the inverse
of the target (pressures, predicted shape, errors) and grasp plans. The web page
(:mod:`softshape.app.server`) only shows them.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._validation import SoftshapeError
from ..control.trajectory import bezier_points
from ..curves.ph_quintic import CurveWarning
from ..mechanics.loads import Loads
from ..models.checks import InputWarning
from ..models.robot import Robot, load_robot
from ..planning.contour import Contour
from ..planning.contour_readers import contour_from_csv
from ..planning.grasp import GraspPlan, plan_grasp
from ..planning.objects import builtin_object
from ..planning.photo import contour_from_photo
from ..robots.files import builtin_robot_names

__all__ = ["AppModel", "ForwardView", "InverseView", "load_object"]

N_POINTS = 61  # points of every drawn curve


@dataclass(frozen=True)
class ForwardView:
    """The forward shapes of the current pressures and payload.

    Attributes
    ----------
    pressures_pa : ndarray, shape (n_chambers,)
    payload_kg : float
    rod_m, ph_eb_m : ndarray, shape (N_POINTS, 3)
        The rod model's and the PH-EB model's shapes [m].
    control_points_m : ndarray, shape (n_sections, 6, 3)
        The PH-EB curve's control points [m].
    tip_gap_m : float
        Distance between the two models' tips [m].
    success : bool
    message : str
        The rod solve's outcome.
    """

    pressures_pa: np.ndarray
    payload_kg: float
    rod_m: np.ndarray
    ph_eb_m: np.ndarray
    control_points_m: np.ndarray
    tip_gap_m: float
    success: bool
    message: str


@dataclass(frozen=True)
class InverseView:
    """The inverse of the target: pressures, predicted shape, errors.

    Attributes
    ----------
    control_points_m : ndarray, shape (n_sections, 6, 3)
        The target's control points [m].
    target_m, predicted_m : ndarray, shape (N, 3)
        The target's points and the rod model's shape at the found pressures [m].
    pressures_pa : ndarray, shape (n_chambers,)
    sme_m, max_error_m : float
        Shape mean and largest error of the prediction [m].
    success : bool
    message : str
    """

    control_points_m: np.ndarray
    target_m: np.ndarray
    predicted_m: np.ndarray
    pressures_pa: np.ndarray
    sme_m: float
    max_error_m: float
    success: bool
    message: str


def load_object(source: str, *, mm_per_px: float | None = None) -> Contour:
    """A grasp object: a built-in name (``ball``, ``mango``), a contour CSV, or a photo.

    Raises
    ------
    SoftshapeError
        Unknown name, unreadable file, a photo without its scale.
    """
    src = source.strip()
    if src.lower().endswith(".csv"):
        return contour_from_csv(src)
    if Path(src).suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"):
        if mm_per_px is None or not mm_per_px > 0:
            raise SoftshapeError(f"photo {src!r}: give its scale in mm per pixel (> 0)")
        return contour_from_photo(src, mm_per_px=mm_per_px).contour
    return builtin_object(src)


def _quiet_forward(robot: Robot, p: np.ndarray, loads: Loads, model: str):
    # a straight robot's PH-EB curve warns of near-degenerate quintics: not news on a slider
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CurveWarning)
        return robot.forward(p, loads=loads, model=model)


class AppModel:
    """What the app shows, for one robot at a time.

    Parameters
    ----------
    robot : str, Path or Robot
        A built-in name or a robot file.
    """

    def __init__(self, robot: str | Path | Robot = "fea-1") -> None:
        self.robot_choices: list[str] = list(builtin_robot_names())
        self.grasp: GraspPlan | None = None
        self.set_robot(robot)

    # ------------------------------------------------------------------ robot
    def set_robot(self, robot: str | Path | Robot) -> Robot:
        """Choose the robot (a name, a file or a Robot); resets the pressures (zero), the
        target (the PH-EB shape at zero pressure) and solves its inverse, so that the page
        shows a target and its inverse at once."""
        r = robot if isinstance(robot, Robot) else load_robot(robot)
        self.robot = r
        key = str(robot) if not isinstance(robot, Robot) else r.name
        if key not in self.robot_choices:
            self.robot_choices.append(key)
        self.robot_key = key
        self.pressures_pa = np.zeros(r.n_chambers)
        self.payload_kg = 0.0
        self.gravity = True
        self.s = np.linspace(0.0, r.length_m, N_POINTS)
        self.forward_view = self.forward()
        self.target_cp = np.array(self.forward_view.control_points_m)
        self.inverse_view: InverseView | None = None
        self.grasp = None
        self.solve_inverse()
        return r

    @property
    def bounds_pa(self) -> np.ndarray:
        """Pressure bounds of the chambers [Pa], shape ``(n_chambers, 2)``."""
        return np.asarray(self.robot.pressure_bounds_pa)

    def loads(self) -> Loads:
        """The loads of the sliders: payload at the tip, the robot's weight if ``gravity``."""
        return self.robot.loads(payload_kg=self.payload_kg, gravity=self.gravity)

    # ------------------------------------------------------------------ forward
    def forward(
        self, pressures_pa: object = None, *, payload_kg: float | None = None
    ) -> ForwardView:
        """Rod and PH-EB shapes of the pressures (default: the current ones) and payload."""
        r = self.robot
        if pressures_pa is not None:
            p = np.asarray(pressures_pa, dtype=np.float64).reshape(-1)
            self.pressures_pa = r.check_pressures(np.clip(p, *self.bounds_pa.T))
        if payload_kg is not None:
            if not payload_kg >= 0:
                raise SoftshapeError(f"payload = {payload_kg} kg: expected a mass >= 0")
            self.payload_kg = float(payload_kg)
        loads = self.loads()
        rod = _quiet_forward(r, self.pressures_pa, loads, "rod")
        ph = _quiet_forward(r, self.pressures_pa, loads, "ph-eb")
        a, b = rod.at(self.s), ph.at(self.s)
        self.forward_view = ForwardView(
            pressures_pa=self.pressures_pa.copy(),
            payload_kg=self.payload_kg,
            rod_m=a,
            ph_eb_m=b,
            control_points_m=np.asarray(ph.curve.control_points),
            tip_gap_m=float(np.linalg.norm(a[-1] - b[-1])),
            success=bool(rod.success),
            message=str(rod.message),
        )
        return self.forward_view

    # ------------------------------------------------------------------ inverse
    def target_from_shape(self) -> np.ndarray:
        """The target becomes the current PH-EB shape (its control points)."""
        self.target_cp = np.array(self.forward_view.control_points_m)
        return self.target_cp

    def move_control_point(self, section: int, index: int, position_m: object) -> InverseView:
        """Move one control point of the target (a point shared by two sections moves in
        both), then solve the inverse."""
        cp = self.target_cp
        x = np.asarray(position_m, dtype=np.float64).reshape(3)
        if not (0 <= section < cp.shape[0] and 0 <= index < 6):
            raise SoftshapeError(f"control point ({section}, {index}): no such point")
        cp[section, index] = x
        if index == 5 and section + 1 < cp.shape[0]:
            cp[section + 1, 0] = x
        if index == 0 and section > 0:
            cp[section - 1, 5] = x
        return self.solve_inverse()

    def move_tip(self, position_m: object) -> InverseView:
        """Move the target's tip: every control point follows by a weight that grows from
        0 at the base tangent's point to 1 at the tip (the square of its place along the
        chain), so the base and its tangent stay; then solve the inverse."""
        cp = self.target_cp
        x = np.asarray(position_m, dtype=np.float64).reshape(3)
        ns = cp.shape[0]
        u = (np.arange(ns)[:, None] * 5 + np.arange(6)[None, :]) / (5.0 * ns)
        u1 = 1.0 / (5.0 * ns)  # the second point: the base tangent
        w = np.clip((u - u1) / (1.0 - u1), 0.0, 1.0) ** 2
        self.target_cp = cp + w[:, :, None] * (x - cp[-1, -1])
        return self.solve_inverse()

    def solve_inverse(self) -> InverseView:
        """Pressures of the target (PH-EB inverse under the slider loads), the rod model's
        shape at them and its errors."""
        r = self.robot
        target = bezier_points(self.target_cp)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CurveWarning)
            warnings.simplefilter("ignore", InputWarning)
            res = r.inverse(target, loads=self.loads(), allow_short=True)
        pred = res.shape.at(self.s) if res.shape is not None else np.full((N_POINTS, 3), np.nan)
        self.inverse_view = InverseView(
            control_points_m=self.target_cp.copy(),
            target_m=target,
            predicted_m=pred,
            pressures_pa=np.asarray(res.pressures_pa),
            sme_m=float(res.sme_m),
            max_error_m=float(res.max_error_m),
            success=bool(res.success),
            message=str(res.message),
        )
        return self.inverse_view

    # ------------------------------------------------------------------ grasp
    def plan_grasp(self, source: str = "mango", *, mm_per_px: float | None = None) -> GraspPlan:
        """Plan a two-finger grasp of an object with the current robot as finger."""
        contour = load_object(source, mm_per_px=mm_per_px)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CurveWarning)
            self.grasp = plan_grasp(contour, self.robot)
        return self.grasp
