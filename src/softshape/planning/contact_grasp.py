"""Grasps with contact: fingers pressed onto the object, their grip force, hold or slip.

A shape-matching plan (:func:`softshape.planning.grasp.plan_grasp`) puts each finger along the
object's outline. Pressed harder, the finger wants to curl more tightly than the object and the
object pushes back: the contact statics (:func:`softshape.mechanics.solve_contact_statics`)
give each finger's shape, contact points and forces. From those this module finds the pressures
of a requested grip force and checks whether friction can hold the object's weight. The method
and its limits are in ``docs/contact.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import brentq, linprog

from .._status import ContactGraspStatus
from .._validation import SoftshapeError, as_finite_float
from ..mechanics.contact import Contact, ContactSolution, solve_contact_statics
from ..mechanics.loads import Loads
from ..mechanics.obstacles import Prism
from ..models.contact import contact_radius_m
from ..models.robot import Robot
from .contour import Contour

if TYPE_CHECKING:  # the plan's types only: grasp.py calls this module
    from .grasp import FingerPlan, GraspPlan

__all__ = [
    "ContactGrasp",
    "FingerContact",
    "HoldCheck",
    "hold_check",
    "press_finger",
    "press_grasp",
]

G_M_S2 = 9.81
_DOWN = np.array([0.0, -1.0, 0.0])  # the grasp plane is vertical, y up (planning convention)


@dataclass(frozen=True, eq=False)
class FingerContact:
    """One finger pressed onto the object (object frame, SI).

    Attributes
    ----------
    side : int
        The finger's side of the approach axis (as in its :class:`FingerPlan`).
    pressures_pa : ndarray, shape (n_chambers,)
    contacts : tuple of Contact
        Contact stations in the object frame (``force_n`` on the finger).
    force_on_object_n : ndarray, shape (3,)
        Net force of this finger on the object [N].
    grip_force_n : float
        Its magnitude [N].
    shape_m : ndarray, shape (N, 3)
        The pressed finger's centreline [m], uniform in arc length, base first.
    max_penetration_m : float
    success : bool
    message : str
    solution : ContactSolution
        The contact solve, in the robot's own frame.
    """

    side: int
    pressures_pa: np.ndarray
    contacts: tuple[Contact, ...]
    force_on_object_n: np.ndarray
    grip_force_n: float
    shape_m: np.ndarray
    max_penetration_m: float
    success: bool
    message: str
    solution: ContactSolution = field(repr=False)


@dataclass(frozen=True)
class HoldCheck:
    """Whether friction at the contacts can hold the object against gravity.

    Attributes
    ----------
    holds : bool
        ``True`` when friction forces within the cones balance the normal forces and the weight
        (plus ``disturbance_n`` along gravity).
    margin_n : float
        The largest extra force along gravity [N] the grasp resists beyond the weight and the
        disturbance (negative when it slips).
    mu_needed : float
        The smallest friction coefficient that holds (``inf``: no friction suffices, the
        normal forces cannot balance the weight).
    friction : float or None
        The friction coefficient checked (``None``: only ``mu_needed`` was computed).
    object_mass_kg, disturbance_n : float
    message : str
    """

    holds: bool
    margin_n: float
    mu_needed: float
    friction: float | None
    object_mass_kg: float
    disturbance_n: float
    message: str


@dataclass(frozen=True, eq=False)
class ContactGrasp:
    """A grasp plan with its fingers pressed onto the object.

    ``status`` is a :class:`~softshape.ContactGraspStatus` (``docs/results.md``).
    """

    plan: GraspPlan = field(repr=False)
    fingers: tuple[FingerContact, ...]
    net_force_n: np.ndarray
    net_moment_nm: float
    hold: HoldCheck | None
    success: bool
    status: ContactGraspStatus
    message: str

    def to_dict(self) -> dict:
        """JSON-ready summary (SI): per finger ``contacts`` and ``grip_force_n``; ``holds``."""
        return {
            "success": self.success,
            "status": int(self.status),
            "message": self.message,
            "net_force_n": self.net_force_n.tolist(),
            "net_moment_nm": self.net_moment_nm,
            "holds": None if self.hold is None else self.hold.holds,
            "hold": None
            if self.hold is None
            else {
                "holds": self.hold.holds,
                "margin_n": self.hold.margin_n,
                "mu_needed": None if math.isinf(self.hold.mu_needed) else self.hold.mu_needed,
                "friction": self.hold.friction,
                "object_mass_kg": self.hold.object_mass_kg,
                "disturbance_n": self.hold.disturbance_n,
                "message": self.hold.message,
            },
            "fingers": [
                {
                    "side": f.side,
                    "pressures_pa": f.pressures_pa.tolist(),
                    "grip_force_n": f.grip_force_n,
                    "force_on_object_n": f.force_on_object_n.tolist(),
                    "max_penetration_m": f.max_penetration_m,
                    "success": f.success,
                    "message": f.message,
                    "contacts": [
                        {
                            "s_m": c.s_m,
                            "position_m": c.position_m.tolist(),
                            "normal": c.normal.tolist(),
                            "force_n": c.force_n.tolist(),
                        }
                        for c in f.contacts
                    ],
                }
                for f in self.fingers
            ],
        }


def _centroid3(contour: Contour) -> np.ndarray:
    c = np.zeros(3)
    c[:2] = np.asarray(contour.centroid_m, dtype=float)[:2]
    return c


def _to_robot(robot: Robot, finger: FingerPlan, pts: np.ndarray) -> np.ndarray:
    """Object-frame points (N, 3) in the robot file's frame of ``finger``."""
    return robot.base_position_m + (pts - finger.base_position_m) @ finger.rotation


def _to_object(robot: Robot, finger: FingerPlan, pts: np.ndarray) -> np.ndarray:
    return finger.base_position_m + (pts - robot.base_position_m) @ finger.rotation.T


def _finger_obstacle(robot: Robot, finger: FingerPlan, contour: Contour) -> Prism:
    """The object's prism in the finger's own frame, shrunk where the clamp sits inside it.

    The base is placed on the (smoothed) outline while the prism is the raw polygon: where the
    two differ by less than 0.5 % of the finger's length the polygon is moved inwards by that
    much, so the clamp rests on its surface instead of inside it.
    """
    pts = np.c_[np.asarray(contour.points_m, dtype=float)[:, :2], np.zeros(contour.n_points)]
    local = _to_robot(robot, finger, pts)
    if np.abs(local[:, 2]).max() > 1e-9:
        raise SoftshapeError(
            "the finger's bending plane is not the contour's plane: contact grasps need the "
            "planar fingers of a planar plan"
        )
    prism = Prism(local[:, :2])
    d, _ = prism.signed_distance(robot.base_position_m[None])
    inside = -float(d[0]) + contact_radius_m(robot)
    if inside > 0.0:
        if inside > 5e-3 * robot.length_m:
            raise SoftshapeError(
                f"finger {finger.side:+d}: its base is {1e3 * inside:.3f} mm inside the object: "
                "expected the clamp on the object's surface"
            )
        centre = local[:, :2].mean(axis=0)
        r = local[:, :2] - centre
        shrink = 1.0 - (inside + 1e-6 * robot.length_m) / np.linalg.norm(r, axis=1).min()
        prism = Prism(centre + r * shrink)
    return prism


def press_finger(
    robot: Robot,
    finger: FingerPlan,
    contour: Contour,
    pressures_pa: object,
    *,
    gravity: bool = False,
    initial: ContactSolution | None = None,
) -> FingerContact:
    """One finger of a plan pressed onto the object at ``pressures_pa`` (contact statics).

    Parameters
    ----------
    robot : Robot
    finger : FingerPlan
        Its placement (base and rotation) from the plan.
    contour : Contour
        The object.
    pressures_pa : array_like, shape (n_chambers,)
    gravity : bool
        Include the finger's own weight (the plan's choice).
    initial : ContactSolution, optional
        Warm start.
    """
    obstacle = _finger_obstacle(robot, finger, contour)
    g = robot.gravity_m_s2 if gravity else np.zeros(3)
    P = robot.check_pressures(pressures_pa)
    cs = solve_contact_statics(
        robot.rod_spec(),
        P,
        Loads(gravity=g),
        [obstacle],
        radius_m=contact_radius_m(robot),
        initial=initial,
    )
    R = finger.rotation
    contacts = tuple(
        Contact(
            s_m=c.s_m,
            position_m=_to_object(robot, finger, c.position_m[None])[0],
            normal=R @ c.normal,
            force_n=R @ c.force_n,
            obstacle=0,
            gap_m=c.gap_m,
        )
        for c in cs.contacts
    )
    on_object = -sum((c.force_n for c in contacts), np.zeros(3))
    return FingerContact(
        side=finger.side,
        pressures_pa=P,
        contacts=contacts,
        force_on_object_n=on_object,
        grip_force_n=float(np.linalg.norm(on_object)),
        shape_m=_to_object(robot, finger, cs.rod.points(200)),
        max_penetration_m=cs.max_penetration_m,
        success=cs.success,
        message=cs.message,
        solution=cs,
    )


def _grip_pressures(robot, finger, contour, target_n, gravity, rtol=1e-3):
    """Pressures between the plan's and the chambers' maxima with the requested grip force."""
    p0 = np.asarray(finger.pressures_pa, dtype=float)
    p_max = np.array([c.max_pressure_pa for c in robot.chambers], dtype=float)
    direction = np.where(p0 > 0, p_max - p0, 0.0)
    if not np.any(direction > 0):
        direction = p_max - p0
    cache: dict[float, FingerContact] = {}

    def at(t: float) -> FingerContact:
        if t not in cache:
            near = min(cache, key=lambda u: abs(u - t), default=None)
            seed = None if near is None or not cache[near].success else cache[near].solution
            cache[t] = press_finger(
                robot, finger, contour, p0 + t * direction, gravity=gravity, initial=seed
            )
        return cache[t]

    # march towards the bounds from the plan's pressures (each solve warm-started from the
    # last) until the grip force is bracketed
    low = at(0.0)
    if not low.success:
        return low, f"the contact solve at the plan's pressures failed: {low.message}"
    if low.grip_force_n >= target_n:
        return low, ""
    t_lo, t_hi = 0.0, None
    for t in (0.1, 0.2, 0.4, 0.7, 1.0):
        fc = at(t)
        if not fc.success:
            return fc, f"the contact solve at {_kpa(fc.pressures_pa)} kPa failed: {fc.message}"
        if fc.grip_force_n >= target_n:
            t_hi = t
            break
        t_lo = t
    if t_hi is None:
        top = at(1.0)
        return top, (
            f"grip force {target_n:.3g} N is beyond reach: {top.grip_force_n:.3g} N at the "
            "chambers' maximum pressures"
        )

    def f(t: float) -> float:
        fc = at(t)
        if not fc.success:
            raise _PressFailed(fc)
        return fc.grip_force_n - target_n

    try:
        t = brentq(f, t_lo, t_hi, rtol=rtol, xtol=1e-6)
    except _PressFailed as exc:
        return exc.finger, f"a contact solve failed: {exc.finger.message}"
    return at(t), ""


def _kpa(p: np.ndarray) -> str:
    return " / ".join(f"{x / 1e3:.1f}" for x in p)


class _PressFailed(Exception):
    def __init__(self, finger: FingerContact) -> None:
        self.finger = finger


def _hold_lp(contacts, centroid, weight_n, mu):
    """Largest extra load along gravity friction can still balance (LP), or None."""
    K = len(contacts)
    if K == 0:
        return None
    r = np.array([c.position_m[:2] - centroid[:2] for c in contacts])
    n = np.array([c.normal[:2] for c in contacts])  # outward normals of the object
    lam = np.array([float(c.force_n @ c.normal) for c in contacts])  # normal force magnitudes
    tau = np.c_[-n[:, 1], n[:, 0]]
    on_obj = -lam[:, None] * n  # the normal forces on the object
    cross = lambda a, b: a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]  # noqa: E731
    # unknowns: tangential forces t (K), extra load d; maximise d
    A = np.zeros((3, K + 1))
    A[0:2, :K] = tau.T
    A[0:2, K] = _DOWN[:2]
    A[2, :K] = cross(r, tau)
    rhs = -np.r_[on_obj.sum(axis=0) + weight_n * _DOWN[:2], cross(r, on_obj).sum()]
    bounds = [(-mu * lam_i, mu * lam_i) for lam_i in lam] + [(None, None)]
    c = np.zeros(K + 1)
    c[K] = -1.0
    res = linprog(c, A_eq=A, b_eq=rhs, bounds=bounds, method="highs")
    if res.status == 2:  # infeasible: not even with the load removed
        return -math.inf
    if res.status == 3:  # unbounded cannot happen with bounded t; be explicit anyway
        return math.inf
    return float(res.x[K]) if res.success else None


def hold_check(
    fingers: tuple[FingerContact, ...],
    contour: Contour,
    *,
    object_mass_kg: float,
    friction: float | None = None,
    disturbance_n: float = 0.0,
) -> HoldCheck:
    """Whether Coulomb friction at the contacts holds the object (planar, gravity along -y).

    The fingers' normal forces are those of the contact statics (the object held still); the
    tangential forces are free within ``|t| <= mu * normal`` and must balance, with them, the
    weight (applied at the contour's centroid) and a disturbance along gravity: forces in the
    plane and the moment about z (a linear programme).
    """
    m = as_finite_float(object_mass_kg, "object_mass_kg", unit="kg", nonnegative=True)
    dist = as_finite_float(disturbance_n, "disturbance_n", unit="N", nonnegative=True)
    contacts = [c for f in fingers for c in f.contacts]
    centroid = _centroid3(contour)
    weight = m * G_M_S2 + dist
    mu_needed = _mu_needed(contacts, centroid, weight)
    unbalanced = ""
    if math.isinf(mu_needed):
        net = -sum((c.force_n for c in contacts), np.zeros(3))
        size = float(np.linalg.norm(net))
        way = net / max(size, 1e-300)
        if math.isinf(_mu_needed(contacts, centroid, 0.0)):
            unbalanced = (
                f"the fingers' contact forces do not balance each other (net push {size:.3g} N "
                f"towards ({way[0]:.2f}, {way[1]:.2f})): the object is pushed out of the grasp"
            )
        else:
            unbalanced = "the contact forces cannot balance the weight with any friction"
    if friction is None:
        holds = math.isfinite(mu_needed)
        msg = (
            f"holds for a friction coefficient mu >= {mu_needed:.3g}"
            if holds
            else f"cannot hold: {unbalanced}"
        )
        return HoldCheck(holds, math.nan, mu_needed, None, m, dist, msg)
    mu = as_finite_float(friction, "friction", unit="1", nonnegative=True)
    margin = _hold_lp(contacts, centroid, weight, mu)
    if margin is None or margin == -math.inf:
        margin = -math.inf
    holds = margin >= 0.0
    if holds:
        msg = f"holds with margin {margin:.3g} N (mu = {mu:.3g}, weight {m * G_M_S2:.3g} N)"
    elif math.isfinite(mu_needed):
        msg = f"slips: needs mu >= {mu_needed:.3g} (mu = {mu:.3g}, weight {m * G_M_S2:.3g} N)"
    else:
        msg = f"slips: {unbalanced}"
    return HoldCheck(bool(holds), float(margin), mu_needed, mu, m, dist, msg)


def _mu_needed(contacts, centroid, weight, mu_max=100.0) -> float:
    """Smallest friction coefficient holding ``weight`` (bisection on the LP's feasibility)."""

    def ok(mu: float) -> bool:
        d = _hold_lp(contacts, centroid, weight, mu)
        return d is not None and d >= 0.0

    if not ok(mu_max):
        return math.inf
    lo, hi = 0.0, mu_max
    if ok(0.0):
        return 0.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
        if hi - lo <= 1e-4 * hi:
            break
    return hi


def press_grasp(
    plan: GraspPlan,
    robot: Robot,
    *,
    grip_force_n: float | None = None,
    object_mass_kg: float | None = None,
    friction: float | None = None,
    disturbance_n: float = 0.0,
) -> ContactGrasp:
    """Press both fingers of a shape-matching plan onto its object.

    Parameters
    ----------
    plan : GraspPlan
        A plan of ``robot``: its pressures are the start. A finger that could not match its
        desired shape is pressed with its best bounded pressures (where the shape-matching
        model would cut into the object, the contact statics show where it touches instead).
    robot : Robot
    grip_force_n : float, optional
        Requested grip force of each finger [N]: the pressures are raised from the plan's
        towards the chambers' maxima until each finger pushes on the object with this force.
        Default: the plan's pressures as they are.
    object_mass_kg : float, optional
        The object's mass [kg]: with it the grasp is checked for hold or slip.
    friction : float, optional
        Coulomb friction coefficient finger-object; without it the check reports the friction
        the grasp needs.
    disturbance_n : float
        An extra force along gravity the grasp must also resist [N].
    """
    if not all(np.all(np.isfinite(f.pressures_pa)) for f in plan.fingers):
        return ContactGrasp(
            plan,
            (),
            np.zeros(3),
            0.0,
            None,
            False,
            ContactGraspStatus.PLAN_FAILED,
            f"the shape-matching plan has no pressures to press with: {plan.message}",
        )
    contour = plan.contour
    fingers = []
    reasons = []
    failed = unreachable = False
    for fp in plan.fingers:
        if grip_force_n is None:
            fc = press_finger(robot, fp, contour, fp.pressures_pa, gravity=plan.gravity)
            why = "" if fc.success else f"contact solve failed: {fc.message}"
        else:
            target = as_finite_float(grip_force_n, "grip_force_n", unit="N", nonnegative=True)
            fc, why = _grip_pressures(robot, fp, contour, target, plan.gravity)
            unreachable |= bool(why) and fc.success
        failed |= not fc.success
        if why:
            reasons.append(f"finger {fp.side:+d}: {why}")
        fingers.append(fc)
    net_f = sum((f.force_on_object_n for f in fingers), np.zeros(3))
    centroid = _centroid3(contour)
    net_m = float(
        sum(np.cross(c.position_m - centroid, -c.force_n)[2] for f in fingers for c in f.contacts)
    )
    hold = None
    status = (
        ContactGraspStatus.CONTACT_FAILED
        if failed
        else ContactGraspStatus.GRIP_UNREACHABLE
        if unreachable
        else ContactGraspStatus.HOLDS
    )
    if object_mass_kg is not None and status == ContactGraspStatus.HOLDS:
        hold = hold_check(
            tuple(fingers),
            contour,
            object_mass_kg=object_mass_kg,
            friction=friction,
            disturbance_n=disturbance_n,
        )
        if not hold.holds:
            status = ContactGraspStatus.SLIPS
        reasons.append(hold.message)
    grips = ", ".join(f"finger {f.side:+d} {f.grip_force_n:.3g} N" for f in fingers)
    message = f"grip force {grips}" + ("; " + "; ".join(reasons) if reasons else "")
    return ContactGrasp(
        plan=plan,
        fingers=tuple(fingers),
        net_force_n=net_f,
        net_moment_nm=net_m,
        hold=hold,
        success=status == ContactGraspStatus.HOLDS,
        status=status,
        message=message,
    )
