"""Grasp-shape planning from an object's contour (the paper's Sections IV-B and V-A, Fig. 8).

A parallel enclosure grasp with two soft fingers in the fingers' bending plane:

1. The object's contour lies in the grasp plane (world ``z = 0``, metres, y up). The fingers
   approach along a unit direction ``a`` (default: the object's principal axis, oriented from
   the contour's centroid towards its farther end); the palm is on the ``-a`` side.
2. The two finger bases touch the contour on the palm side at lateral offsets ``+-w/2`` from
   the axis through the centroid (``w``: the gripper width, default 60 % of the object's width
   across the approach axis). Each base is clamped tangent to the contour.
3. Each finger's desired shape is the contour arc of the finger's length from its base,
   running around its side of the object (away from the axis, then along ``+a``), offset
   outwards by the finger's half thickness (``half_thickness_m`` of the robot file).
4. Per finger: the desired shape is expressed in the finger's own frame (the robot file's
   frame, base at the clamp), fitted with the finger's section lengths, the pressures come
   from ``robot.inverse`` (gravity off by default) and the predicted shape from the rod model;
   errors are measured against the desired shape.

The finger is placed by the rigid motion that maps its clamp tangent to the contour tangent at
the base and its bending direction (away from the chambers) to the contour's inward normal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .._geometry import polyline_arc_lengths, resample_at
from .._status import GraspStatus, InverseStatus
from .._validation import SoftshapeError, as_finite_float, as_int
from ..mechanics.loads import Loads
from ..models.inverse import InverseResult
from ..models.robot import Robot, load_robot
from .contact_grasp import ContactGrasp, press_grasp
from .contour import Contour, contour_from_points
from .fairing import Bridge, convex_envelope, fair_contour
from .objects import builtin_object
from .photo import resolution_note

__all__ = ["FingerPlan", "GraspError", "GraspPlan", "plan_grasp", "plan_on_envelope"]


class GraspError(SoftshapeError):
    """The grasp cannot be planned (geometry, not reachability: that is ``success=False``)."""


@dataclass(frozen=True, eq=False)
class FingerPlan:
    """One finger of a grasp plan (object frame: the contour's plane is ``z = 0``, metres).

    Attributes
    ----------
    side : int
        ``+1`` or ``-1``: the side of the approach axis.
    base_position_m : ndarray, shape (3,)
    base_tangent : ndarray, shape (3,)
    rotation : ndarray, shape (3, 3)
        Rotation from the robot file's frame to the object frame (about the robot's base).
    pressures_pa : ndarray, shape (n_chambers,)
    desired_m, predicted_m : ndarray, shape (N, 3)
        Desired shape and the rod model's predicted shape, ``N`` points uniform in arc length.
    control_points_m : ndarray, shape (n_sections, 6, 3)
        PH control points of the fitted desired shape (object frame).
    errors_m : ndarray, shape (N,)
        Distance between prediction and desired shape along the length.
    sme_m, max_error_m : float
    success : bool
        ``status == GraspStatus.PLANNED``.
    status : GraspStatus
        ``PLANNED`` (0), ``UNREACHABLE`` (the shape is missed where the contour's curvature
        is beyond the finger's reach) or ``INVERSE_FAILED`` (see ``inverse.status``).
    message : str
    inverse : InverseResult
        The inverse solve, in the robot's own frame.
    """

    side: int
    base_position_m: np.ndarray
    base_tangent: np.ndarray
    rotation: np.ndarray
    pressures_pa: np.ndarray
    desired_m: np.ndarray
    predicted_m: np.ndarray
    control_points_m: np.ndarray
    errors_m: np.ndarray
    sme_m: float
    max_error_m: float
    success: bool
    status: GraspStatus
    message: str
    inverse: InverseResult = field(repr=False)
    bridges: tuple[Bridge, ...] = ()


@dataclass(frozen=True, eq=False)
class GraspPlan:
    """A two-finger grasp plan: the object, the robot, the two fingers."""

    object_name: str
    robot_name: str
    contour: Contour = field(repr=False)
    approach: np.ndarray
    width_m: float
    fingers: tuple[FingerPlan, FingerPlan]
    gravity: bool
    envelope: Contour | None = field(default=None, repr=False)
    contact: ContactGrasp | None = field(default=None, repr=False)

    @property
    def success(self) -> bool:
        """Both fingers reach their desired shapes."""
        return all(f.success for f in self.fingers)

    @property
    def status(self) -> GraspStatus:
        """``PLANNED`` (0) if both fingers reach, else the first failing finger's status."""
        return next((f.status for f in self.fingers if not f.success), GraspStatus.PLANNED)

    @property
    def message(self) -> str:
        """The outcome: the shape error, or which finger fails and why; for a contour from a
        photo of an object under :data:`~softshape.planning.photo.MIN_ACCURATE_PX` px
        across, also how accurate its stretch lengths are."""
        if self.success:
            msg = f"both fingers reach their desired shapes (mean error {self.sme_m * 1e3:.3g} mm)"
        else:
            msg = "; ".join(
                f"finger {f.side:+d}: {f.message}" for f in self.fingers if not f.success
            )
        warn = resolution_note(self.contour)
        return msg if warn is None else f"{msg}; {warn}"

    @property
    def sme_m(self) -> float:
        """Mean of the two fingers' shape mean errors [m]."""
        return float(np.mean([f.sme_m for f in self.fingers]))

    def to_dict(self) -> dict:
        """JSON-ready summary (SI units); with contact also per finger ``contacts`` and
        ``grip_force_n``, and ``holds`` and ``contact`` for the plan."""
        out = self._plan_dict()
        if self.contact is not None:
            pressed = self.contact.to_dict()
            out["holds"] = pressed["holds"]
            out["contact"] = {k: v for k, v in pressed.items() if k != "fingers"}
            for f, pf in zip(out["fingers"], pressed["fingers"], strict=False):
                f["grip_force_n"] = pf["grip_force_n"]
                f["contacts"] = pf["contacts"]
                f["pressed_pressures_pa"] = pf["pressures_pa"]
        return out

    def _plan_dict(self) -> dict:
        return {
            "object": self.object_name,
            "robot": self.robot_name,
            "approach": self.approach[:2].tolist(),
            "width_m": self.width_m,
            "gravity": self.gravity,
            "success": self.success,
            "status": int(self.status),
            "message": self.message,
            "fingers": [
                {
                    "side": f.side,
                    "base_position_m": f.base_position_m.tolist(),
                    "base_tangent": f.base_tangent.tolist(),
                    "pressures_pa": f.pressures_pa.tolist(),
                    "desired_m": f.desired_m.tolist(),
                    "predicted_m": f.predicted_m.tolist(),
                    "control_points_m": f.control_points_m.tolist(),
                    "sme_m": f.sme_m,
                    "max_error_m": f.max_error_m,
                    "success": f.success,
                    "status": int(f.status),
                    "message": f.message,
                    "bridged_m": [[b.s_start_m, b.s_end_m] for b in f.bridges],
                }
                for f in self.fingers
            ],
        }


def _as_contour(obj: object) -> Contour:
    if isinstance(obj, Contour):
        return obj
    if isinstance(obj, str):
        return builtin_object(obj)
    return contour_from_points(obj, units="m")


def _frame(t: np.ndarray, b: np.ndarray) -> np.ndarray:
    t = t / np.linalg.norm(t)
    b = b - (b @ t) * t
    b = b / np.linalg.norm(b)
    return np.column_stack([t, b, np.cross(t, b)])


def _bending_direction(robot: Robot) -> np.ndarray:
    """World direction (robot file frame) towards which a planar finger bends at its base."""
    c = robot.chambers[0]
    # bends away from the chamber: -(cos beta d1 + sin beta d2)
    r0 = np.asarray(robot.base_rotation)
    return -(math.cos(c.angle_rad) * r0[:, 0] + math.sin(c.angle_rad) * r0[:, 1])


def plan_grasp(
    contour_or_object: object,
    robot: Robot | str,
    *,
    approach: object = None,
    width_m: float | None = None,
    gravity: bool = False,
    method: str = "ph-eb",
    n_points: int = 200,
    noise_m: float | None = None,
    contact: bool = False,
    grip_force_n: float | None = None,
    object_mass_kg: float | None = None,
    friction: float | None = None,
) -> GraspPlan:
    """Plan a two-finger enclosure grasp of an object with a planar soft finger robot.

    Parameters
    ----------
    contour_or_object : Contour, str or array_like (N, 2)
        The object: a contour, a built-in name (``"ball"``, ``"mango"``) or points [m].
    robot : Robot or str
        A planar finger (``fea-1``, ``fea-2`` or a robot file), used for both fingers.
    approach : array_like (2,) or float, optional
        Approach direction in the contour's plane (a vector, or an angle in degrees from +x).
        Default: the principal axis, oriented towards the contour's farther end.
    width_m : float, optional
        Gripper width: distance between the two finger bases across the approach axis [m].
        Default 60 % of the object's width across the axis.
    gravity : bool
        Include the fingers' weight (their robot file's gravity, in the finger's own frame).
    method : {"ph-eb", "optimal"}
        Inverse method for each finger.
    n_points : int
        Points of the desired and predicted shapes in the plan.
    noise_m : float, optional
        Edge noise of the contour [m]: it becomes a smooth closed curve by a periodic
        smoothing spline with this noise (:func:`~softshape.planning.fairing.fair_contour`;
        default: estimated from the contour itself, near zero for exact outlines), and its
        concave stretches are bridged (:func:`~softshape.planning.fairing.convex_envelope`).
        Every length, tangent and curvature of the plan is measured on that curve.
    contact : bool
        Also press each finger onto the object (contact statics,
        :func:`~softshape.planning.contact_grasp.press_grasp`): its shape, contact points and
        forces, in ``plan.contact`` (``docs/contact.md``).
    grip_force_n : float, optional
        With ``contact``: raise the pressures until each finger pushes on the object with this
        force [N].
    object_mass_kg, friction : float, optional
        With ``contact``: check whether friction (coefficient ``friction``) holds an object of
        this mass [kg]; without ``friction`` the check reports the coefficient needed.

    Returns
    -------
    GraspPlan
        ``success=False`` fingers carry the best bounded answer, a :class:`GraspStatus` and a
        message (e.g. an object too small for the fingers to wrap: curvature beyond reach).

    Raises
    ------
    GraspError
        The grasp geometry is impossible: a width wider than the object, fingers longer than
        half the contour, a non-planar robot.
    """
    n_points = as_int(n_points, "n_points", minimum=2)
    contour = _as_contour(contour_or_object)
    if noise_m is not None:
        noise_m = as_finite_float(noise_m, "noise_m", unit="m", nonnegative=True)
    env, bridges = convex_envelope(fair_contour(contour, noise_m=noise_m))
    robot = load_robot(robot)
    if not robot.is_planar:
        raise GraspError(
            f"robot {robot.name!r} is not a planar finger: grasp planning needs fingers that "
            "bend in the grasp plane (e.g. fea-1, fea-2)"
        )
    plan = plan_on_envelope(
        contour,
        env,
        bridges=bridges,
        robot=robot,
        approach=approach,
        width_m=width_m,
        gravity=gravity,
        method=method,
        n_points=n_points,
    )
    if not contact:
        if grip_force_n is not None or object_mass_kg is not None or friction is not None:
            raise GraspError(
                "grip_force_n, object_mass_kg and friction need contact=True (the fingers "
                "pressed onto the object)"
            )
        return plan
    pressed = press_grasp(
        plan, robot, grip_force_n=grip_force_n, object_mass_kg=object_mass_kg, friction=friction
    )
    return replace(plan, contact=pressed)


def plan_on_envelope(
    contour: Contour,
    env: Contour,
    *,
    bridges: tuple[Bridge, ...],
    robot: Robot,
    approach: object = None,
    width_m: float | None = None,
    gravity: bool = False,
    method: str = "ph-eb",
    n_points: int = 200,
) -> GraspPlan:
    """:func:`plan_grasp` without contact on an envelope already made (the placement search
    plans many placements on one): ``env, bridges = convex_envelope(fair_contour(contour))``,
    ``robot`` a loaded planar robot; the other arguments as :func:`plan_grasp`."""
    pts2 = np.asarray(env.points_m)
    centroid = np.asarray(env.centroid_m)
    if approach is None:
        a = np.asarray(env.principal_axis, dtype=float)
        proj = (pts2 - centroid) @ a
        if abs(proj.max()) < abs(proj.min()):
            a = -a
    elif np.isscalar(approach):
        ang = math.radians(as_finite_float(approach, "approach", unit="deg"))
        a = np.array([math.cos(ang), math.sin(ang)])
    else:
        a = np.asarray(approach, dtype=float).reshape(-1)
        if a.shape != (2,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) == 0:
            raise GraspError(f"approach = {approach!r}: expected a non-zero 2-vector or degrees")
        a = a / np.linalg.norm(a)
    b = np.array([-a[1], a[0]])
    lateral = (pts2 - centroid) @ b
    object_width = float(lateral.max() - lateral.min())
    if width_m is None:
        w = 0.6 * object_width
    else:
        w = as_finite_float(width_m, "width_m", unit="m", positive=True)
    half = w / 2.0
    for side, extreme in ((1, lateral.max()), (-1, -lateral.min())):
        if half >= extreme:
            raise GraspError(
                f"gripper width {w * 1e3:.1f} mm: the finger base on side {side:+d} would lie "
                f"{half * 1e3:.1f} mm from the axis, beyond the object's extent there "
                f"({extreme * 1e3:.1f} mm; object width across the approach "
                f"{object_width * 1e3:.1f} mm)"
            )
    L = robot.length_m
    if L > 0.5 * env.length_m:
        raise GraspError(
            f"finger length {L * 1e3:.1f} mm exceeds half the contour length "
            f"({env.length_m * 500:.1f} mm of {contour.name!r}): the two fingers would "
            "overlap; use a larger object or shorter fingers"
        )
    _check_enclosure(env, robot, a=a, b=b, centroid=centroid, half=half, name=contour.name)
    fingers = []
    for side in (1, -1):
        fingers.append(
            _plan_finger(
                env,
                bridges,
                robot,
                a=a,
                b=b,
                centroid=centroid,
                offset=side * half,
                side=side,
                gravity=gravity,
                method=method,
                n_points=n_points,
            )
        )
    plan = GraspPlan(
        object_name=contour.name,
        robot_name=robot.name,
        contour=contour,
        approach=np.array([a[0], a[1], 0.0]),
        width_m=w,
        fingers=(fingers[0], fingers[1]),
        gravity=gravity,
        envelope=env,
    )
    return plan


def _check_enclosure(
    env: Contour,
    robot: Robot,
    *,
    a: np.ndarray,
    b: np.ndarray,
    centroid: np.ndarray,
    half: float,
    name: str,
) -> None:
    """Each finger must reach past the object's widest point on its side to enclose it."""
    L = robot.length_m
    pts = np.asarray(env.points_m)
    lat = (pts - centroid) @ b
    width = float(lat.max() - lat.min())
    for side in (1, -1):
        s0 = _base_on_contour(env, a=a, b=b, centroid=centroid, offset=side * half)
        t = _chord_tangent(env, s0)
        direction = 1 if float(t @ b) * side > 0 else -1
        # the nearest point as wide as the widest (within 1 % of the width: flat flanks)
        wide = side * lat >= float(np.max(side * lat)) - 0.01 * width
        arcs = np.mod(direction * (np.asarray(env.s_m)[wide] - s0), env.length_m)
        arc = float(arcs.min())
        if arc > L:
            raise GraspError(
                f"{name!r} is {width * 1e3:.0f} mm wide across the approach: too large for this "
                f"gripper: finger {side:+d} ({L * 1e3:.0f} mm) ends {(arc - L) * 1e3:.0f} mm "
                "before the object's widest point on its side, so the fingers cannot enclose "
                "it; check the scale (--mm-per-px, --marker-mm) or use longer fingers"
            )


def _base_on_contour(
    contour: Contour, *, a: np.ndarray, b: np.ndarray, centroid: np.ndarray, offset: float
) -> float:
    """Arc length of the palm-side contour point at lateral offset ``offset``."""
    s = np.asarray(contour.s_m)
    p = np.asarray(contour.points_m)
    lat = (p - centroid) @ b - offset
    lon = (p - centroid) @ a
    nxt = np.roll(np.arange(p.shape[0]), -1)
    seg = np.asarray(contour.segment_lengths_m)
    best = None
    for i in np.nonzero(np.sign(lat) != np.sign(lat[nxt]))[0]:
        f = lat[i] / (lat[i] - lat[nxt[i]])
        x = lon[i] + f * (lon[nxt[i]] - lon[i])
        if best is None or x < best[0]:
            best = (x, s[i] + f * seg[i])
    if best is None:  # pragma: no cover - excluded by the width check
        raise GraspError(f"no contour point at lateral offset {offset * 1e3:.1f} mm")
    return float(best[1] % contour.length_m)


def _plan_finger(
    env: Contour,
    bridges: tuple[Bridge, ...],
    robot: Robot,
    *,
    a: np.ndarray,
    b: np.ndarray,
    centroid: np.ndarray,
    offset: float,
    side: int,
    gravity: bool,
    method: str,
    n_points: int,
) -> FingerPlan:
    L = robot.length_m
    s0 = _base_on_contour(env, a=a, b=b, centroid=centroid, offset=offset)
    t = _chord_tangent(env, s0)
    # run around this finger's side: away from the axis first
    direction = 1 if float(t @ b) * side > 0 else -1
    arc = env.arc(s0, L, direction=direction, n=max(400, n_points, math.ceil(L / 2e-4)))
    ht = float(robot.half_thickness_m)
    if ht > 0:
        sarc = s0 + direction * np.linspace(0.0, L, arc.shape[0])
        arc = arc + ht * np.asarray(env.normal_at(sarc))
    desired = np.column_stack([arc, np.zeros(arc.shape[0])])
    base = desired[0]
    tan3 = np.array([*(direction * t), 0.0])
    inward = np.array([-t[1], t[0], 0.0])  # the tangent turned +90 deg: into the CCW contour
    # rigid motion robot frame -> object frame: tangent to tangent, bending to inward normal
    f_obj = _frame(tan3, inward)
    f_rob = _frame(np.asarray(robot.base_tangent), _bending_direction(robot))
    rot = f_obj @ f_rob.T
    p_rob0 = np.asarray(robot.base_position_m)

    def to_robot(x: np.ndarray) -> np.ndarray:
        return (x - base) @ rot + p_rob0  # rot^T (x - base)

    def to_object(x: np.ndarray) -> np.ndarray:
        return (np.asarray(x) - p_rob0) @ rot.T + base

    target = to_robot(desired)
    loads = None if gravity else Loads(gravity=(0.0, 0.0, 0.0))
    res = robot.inverse(target, loads=loads, method=method, tol_m=0.01 * L)
    s = np.linspace(0.0, L, n_points)
    predicted = to_object(res.shape.at(s))
    want = to_object(res.shape.at(s) * 0 + _resample(target, s))
    err = np.linalg.norm(predicted - want, axis=1)
    cps = to_object(res.target_fit.control_points.reshape(-1, 3)).reshape(-1, 6, 3)
    msg = res.message
    status = GraspStatus.PLANNED if res.success else GraspStatus.INVERSE_FAILED
    # the envelope's curvature along the finger, against each section's reach
    kap = _arc_curvature(env, s0, direction, L)
    mine = _bridges_along(bridges, env, s0, direction, L)
    br = robot.section_breaks_m
    reach = robot.max_curvatures_1_m
    sl = np.linspace(0.0, L, kap.size)
    k_sec = np.clip(np.searchsorted(br, sl, side="right") - 1, 0, robot.n_sections - 1)
    over = kap > reach[k_sec] * (1 + 1e-3)
    if over.any():
        i = int(np.argmax(kap - reach[k_sec]))
        where = (
            f"{kap[i]:.1f} 1/m (radius {1e3 / kap[i]:.1f} mm) at {sl[i] * 1e3:.1f} mm along the "
            f"finger, where section {k_sec[i] + 1} bends at most {reach[k_sec[i]]:.1f} 1/m"
        )
        if res.success:
            # a short stretch (a rounded corner, an outline's ripple) the finger cannot bend
            # into, bridged within the tolerance: the shape is reached
            msg = (
                f"{res.message}; the contour bends beyond the finger's reach over "
                f"{np.count_nonzero(over) * L / (kap.size - 1) * 1e3:.0f} mm ({where}), "
                "followed within the tolerance"
            )
        else:
            status = GraspStatus.UNREACHABLE
            msg = (
                f"the contour's curvature is beyond the finger's reach: {where}; the object is "
                f"too small (or too sharp) for this finger. Inverse: {res.message}"
            )
    elif not res.success and res.status == InverseStatus.UNREACHABLE:
        status = GraspStatus.UNREACHABLE
        msg = (
            f"the contour's curvature is beyond the finger's reach ({res.message}); the "
            "object may be too small for this finger"
        )
    if mine:
        msg = f"{msg}; " + "; ".join(mine)
    return FingerPlan(
        side=side,
        base_position_m=base,
        base_tangent=tan3,
        rotation=rot,
        pressures_pa=res.pressures_pa,
        desired_m=want,
        predicted_m=predicted,
        control_points_m=cps,
        errors_m=err,
        sme_m=float(res.sme_m),
        max_error_m=float(res.max_error_m),
        success=status == GraspStatus.PLANNED,
        status=status,
        message=msg,
        inverse=res,
        bridges=tuple(b for b, _ in _mine_raw(bridges, env, s0, direction, L)),
    )


def _chord_tangent(contour: Contour, s: float, half_m: float = 2.5e-3) -> np.ndarray:
    """Unit tangent (increasing ``s``) at ``s`` from the chord over ``s -+ half_m``.

    The clamp sets the whole finger's direction; the chord over 5 mm averages the ripples of a
    photographed outline that would tilt a pointwise tangent (and the finger) by a degree.
    """
    p0, p1 = np.asarray(contour.point_at(np.array([s - half_m, s + half_m])))
    d = p1 - p0
    return d / np.linalg.norm(d)


def _arc_curvature(contour: Contour, s0: float, direction: int, length: float) -> np.ndarray:
    """Curvature of the (convex) envelope along the finger's arc [1/m], shape (200,).

    The turning of the envelope's chords over 5 mm steps of arc length: a finger section
    (tens of millimetres long) does not follow ripples a few millimetres long, and the
    outline of a photographed object carries such ripples (a curvature of tens of 1/m at the
    pixel scale, from edge noise); the envelope turns one way only, so negative values are
    rounding.
    """
    ds, h = 5e-3, 2.5e-4
    w = round(ds / h)
    u = np.arange(-w, math.ceil(length / h) + w + 1) * h  # along the finger [m]
    p = np.asarray(contour.point_at(s0 + direction * u))
    c = p[w:] - p[:-w]  # chords of 5 mm
    ang = np.unwrap(np.arctan2(c[:, 1], c[:, 0]))
    k = direction * (ang[w:] - ang[:-w]) / ds  # turning between chords 5 mm apart
    sk = u[w : w + len(k)]  # the middle of the two chords
    return np.maximum(np.interp(np.linspace(0.0, length, 200), sk, k), 0.0)


def _mine_raw(
    bridges: tuple[Bridge, ...], env: Contour, s0: float, direction: int, length: float
) -> list[tuple[Bridge, tuple[float, float]]]:
    """The bridges under the finger, with where they lie along it [m from the base]."""
    out = []
    Le = env.length_m
    for br in bridges:
        ends = np.asarray(env.closest_s(br.ends_m))
        along = np.mod(direction * (ends - s0), Le)
        lo, hi = float(along.min()), float(along.max())
        if hi - lo > 0.5 * Le:  # the bridge wraps past the base
            lo, hi = hi - Le, lo
        if hi > 0 and lo < length:
            out.append((br, (max(lo, 0.0), min(hi, length))))
    return out


def _bridges_along(
    bridges: tuple[Bridge, ...], env: Contour, s0: float, direction: int, length: float
) -> list[str]:
    return [
        f"concave stretch of {br.stretch_m * 1e3:.1f} mm bridged ({br.depth_m * 1e3:.1f} mm deep, "
        f"{lo * 1e3:.0f}-{hi * 1e3:.0f} mm along the finger)"
        for br, (lo, hi) in _mine_raw(bridges, env, s0, direction, length)
    ]


def _resample(points: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points at arc lengths ``s``, the polyline's chord lengths stretched to ``s[-1]``."""
    c = polyline_arc_lengths(points)
    return resample_at(points, s, arc_lengths=c * (s[-1] / c[-1]))
