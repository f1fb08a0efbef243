"""Closed-form planar elastica: the analytical oracles of the rod solver.

Two classical solutions of the inextensible, unshearable planar rod (Euler's elastica), both for a
cantilever clamped at ``s = 0`` with its tangent along ``+x`` and bending in the ``xy``-plane:

* :func:`circular_arc_tip`: a pure end moment bends the rod into a circular arc of curvature
  ``M / EI``.
* :func:`elastica_dead_tip_force` and :func:`elastica_dead_tip_force_shape`: a dead (fixed
  direction) tip force ``P`` along ``+y``, perpendicular to the clamp tangent. The solution of
  Bisshopp and Drucker (Q. Appl. Math. 3, 1945) in Jacobi elliptic form, with
  ``alpha = P L^2 / EI``:

  ``EI theta'' = -P cos(theta)``, ``theta(0) = 0``, ``theta'(L) = 0``. With the tip angle
  ``theta0`` put ``k^2 = (1 + sin theta0) / 2`` and ``1 + sin theta = 2 k^2 sin^2 phi``; the
  clamp is at ``phi1 = arcsin(1 / (k sqrt 2))``, the tip at ``phi = pi/2``. Then

  - ``sqrt(alpha) = K(k) - F(phi1, k)`` (the equation solved for ``k``),
  - ``s / L = (F(phi, k) - F(phi1, k)) / sqrt(alpha)``,
  - ``x / L = sqrt(2 / alpha) (sqrt(sin theta0) - sqrt(sin theta0 - sin theta))``,
  - ``y / L = s / L - 2 (E(phi, k) - E(phi1, k)) / sqrt(alpha)``,

  so the tip deflection is ``v / L = 1 - 2 (E(k) - E(phi1, k)) / sqrt(alpha)`` and the
  shortening ``(L - x) / L = 1 - sqrt(2 sin(theta0) / alpha)``.

The modulus is found with Brent's method to rounding, in ``theta0`` for tip angles below
``pi/4`` and in ``delta = pi/2 - theta0`` above (``1 - k^2 = sin^2(delta / 2)``), so that
``1 - k^2`` and ``sin(theta0)`` keep full relative precision at both ends. The "tails"
``K - F(phi1)`` and ``E - E(phi1)`` are evaluated without cancellation: as elliptic integrals of
negative parameter over ``[0, pi/2 - phi1]`` for moderate ``k``, with
:func:`scipy.special.ellipkm1` near ``k = 1``; beyond ``alpha ~ 1e4`` the ``k -> 1`` limit is
exact in float64 and is used directly. The deflection ``v / L = 1 - ...`` has an absolute
rounding error of about ``1e-16``, i.e. a relative one of ``1e-16 / alpha`` for tiny loads.

Moduli follow scipy's convention: the functions take the *parameter* ``m = k^2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.special import ellipe, ellipeinc, ellipj, ellipkinc, ellipkm1

from softshape._validation import SoftshapeError, as_array, as_finite_float

__all__ = [
    "CircularArcTip",
    "ElasticaShape",
    "ElasticaTip",
    "circular_arc_tip",
    "elastica_dead_tip_force",
    "elastica_dead_tip_force_shape",
]

_SQRT_HALF = np.sqrt(0.5)
# F(pi/4 | m = 1) = artanh(sin(pi/4)), the clamp term of the k -> 1 limit.
_F_QUARTER_PI_M1 = float(np.arctanh(_SQRT_HALF))
# Below this 1 - m the k -> 1 limit is exact to float64 rounding (errors O(p log p)).
_P_ASYMPTOTIC = 1e-60


@dataclass(frozen=True)
class ElasticaTip:
    """Tip of a cantilever elastica under a dead tip force (dimensionless).

    Attributes
    ----------
    alpha : float or ndarray
        Load parameter ``P L^2 / EI`` [-], shape ``(...)``.
    deflection : float or ndarray
        Tip deflection along the force, ``v / L`` [-].
    shortening : float or ndarray
        Shortening of the projection on the clamp tangent, ``(L - x) / L`` [-].
    tip_angle_rad : float or ndarray
        Angle of the tip tangent from the clamp tangent, ``theta0`` [rad], in ``[0, pi/2)``.
    modulus_k : float or ndarray
        Elliptic modulus ``k = sqrt((1 + sin theta0) / 2)`` [-].
    """

    alpha: float | np.ndarray
    deflection: float | np.ndarray
    shortening: float | np.ndarray
    tip_angle_rad: float | np.ndarray
    modulus_k: float | np.ndarray


@dataclass(frozen=True)
class ElasticaShape:
    """Shape of a cantilever elastica under a dead tip force, at given ``zeta = s / L``.

    Attributes
    ----------
    zeta : ndarray, shape (N,)
        Normalised arc lengths [-].
    x, y : ndarray, shape (N,)
        Position along the clamp tangent and along the force, divided by ``L`` [-].
    theta_rad : ndarray, shape (N,)
        Tangent angle from the clamp tangent [rad].
    tip : ElasticaTip
        The tip values (scalar fields).
    """

    zeta: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta_rad: np.ndarray
    tip: ElasticaTip


@dataclass(frozen=True)
class CircularArcTip:
    """Tip of a cantilever bent by a pure end moment (a circular arc).

    Attributes
    ----------
    x_m, y_m : float or ndarray
        Tip position along the clamp tangent and towards the centre of curvature [m].
    tip_angle_rad : float or ndarray
        Tip tangent angle ``mu = M L / EI`` [rad].
    curvature_1_m : float or ndarray
        Curvature ``M / EI`` [1/m].
    """

    x_m: float | np.ndarray
    y_m: float | np.ndarray
    tip_angle_rad: float | np.ndarray
    curvature_1_m: float | np.ndarray


class _State:
    """Elliptic quantities of the elastica for one tip angle, free of cancellation.

    Built from ``theta0`` when the tip angle is small (``theta0 <= pi/4``) and from
    ``delta = pi/2 - theta0`` otherwise, so that ``p = 1 - k^2`` and ``sin(theta0)`` keep full
    relative precision at both ends. ``tail_f = K(k) - F(phi1, k)`` and
    ``tail_e = E(k) - E(phi1, k)`` are evaluated as integrals over ``[phi1, pi/2]`` directly:
    with ``psi = pi/2 - phi``, ``1 - k^2 sin^2 phi = p (1 + (m/p) sin^2 psi)``, an elliptic
    integral of negative parameter ``-m/p`` from ``0`` to ``psi1 = arctan(sqrt(sin theta0))``.
    """

    __slots__ = ("m", "p", "phi1", "sin_theta0", "tail_e", "tail_f", "theta0")

    def __init__(self, *, theta0: float | None = None, delta: float | None = None) -> None:
        if theta0 is not None:
            half = 0.25 * np.pi - 0.5 * theta0
            self.sin_theta0 = float(np.sin(theta0))
            self.theta0 = float(theta0)
        else:
            assert delta is not None
            half = 0.5 * delta
            self.sin_theta0 = float(np.cos(delta))
            self.theta0 = float(0.5 * np.pi - delta)
        self.p = float(np.sin(half) ** 2)
        self.m = float(np.cos(half) ** 2)
        root = np.sqrt(self.sin_theta0)
        self.phi1 = float(np.arctan2(1.0, root))
        if self.p > 0.1:
            psi1 = float(np.arctan(root))
            sp = np.sqrt(self.p)
            self.tail_f = float(ellipkinc(psi1, -self.m / self.p) / sp)
            self.tail_e = float(ellipeinc(psi1, -self.m / self.p) * sp)
        else:
            self.tail_f = float(ellipkm1(self.p) - ellipkinc(self.phi1, self.m))
            self.tail_e = float(ellipe(self.m) - ellipeinc(self.phi1, self.m))


def _solve_state(alpha: float) -> _State:
    """Return the elastica state whose ``K(k) - F(phi1, k)`` equals ``sqrt(alpha)``."""
    sa = float(np.sqrt(alpha))
    # The tail integral grows monotonically with the tip angle, from 0 at theta0 = 0 to
    # +inf at theta0 = pi/2. Its value at theta0 = pi/4 decides the branch.
    if _State(theta0=0.25 * np.pi).tail_f >= sa:
        theta0 = brentq(
            lambda t: _State(theta0=t).tail_f - sa, 0.0, 0.25 * np.pi, xtol=1e-300, rtol=1e-15
        )
        return _State(theta0=theta0)
    # k -> 1 limit: K ~ log(4 / sqrt(p)), F(phi1) -> F(pi/4 | 1).
    sqrt_p = 4.0 * np.exp(-(sa + _F_QUARTER_PI_M1))
    if sqrt_p**2 < _P_ASYMPTOTIC:
        return _State(delta=float(2.0 * np.arcsin(sqrt_p)))
    lo = min(0.25 * np.pi, 4.0 * sqrt_p)
    while _State(delta=lo).tail_f <= sa:
        lo *= 1e-3
        if lo < 1e-300:  # pragma: no cover - excluded by the asymptotic branch
            raise SoftshapeError(f"alpha = {alpha}: could not bracket the elastica modulus")
    delta = brentq(lambda d: _State(delta=d).tail_f - sa, lo, 0.25 * np.pi, xtol=1e-300, rtol=1e-15)
    return _State(delta=delta)


def _tip_scalar(alpha: float) -> tuple[float, float, float, float]:
    if alpha == 0.0:
        return 0.0, 0.0, 0.0, float(_SQRT_HALF)
    st = _solve_state(alpha)
    sa = np.sqrt(alpha)
    v = 1.0 - 2.0 * st.tail_e / sa
    x = np.sqrt(2.0 * st.sin_theta0 / alpha)
    return float(v), float(1.0 - x), st.theta0, float(np.sqrt(st.m))


def _check_alpha(alpha: object) -> np.ndarray:
    a = as_array(alpha, "alpha (= P L^2 / EI)", unit="-")
    if np.any(a < 0):
        raise SoftshapeError(
            f"alpha (= P L^2 / EI) [-] = {a.min()}: expected a non-negative load parameter "
            "(the force direction defines +y)"
        )
    return a


def elastica_dead_tip_force(alpha: object) -> ElasticaTip:
    """Tip of a cantilever elastica under a dead tip force perpendicular to the clamp.

    Parameters
    ----------
    alpha : float or array_like, shape (...)
        Load parameter ``P L^2 / EI`` [-], non-negative (``P`` tip force [N], ``L`` length
        [m], ``EI`` bending stiffness [N m^2]).

    Returns
    -------
    ElasticaTip
        ``deflection = v / L``, ``shortening = (L - x) / L``, ``tip_angle_rad`` and the elliptic
        modulus ``k``; floats for a scalar ``alpha``, arrays of its shape otherwise.

    Notes
    -----
    Bisshopp and Drucker's solution (see the module docstring); the modulus is the root of
    ``K(k) - F(phi1, k) = sqrt(alpha)``, solved with Brent's method to rounding. Small loads give
    the linear cantilever ``v / L = alpha / 3``.

    Examples
    --------
    >>> round(elastica_dead_tip_force(1.0).deflection, 5)
    0.30172
    """
    a = _check_alpha(alpha)
    flat = a.reshape(-1)
    out = np.array([_tip_scalar(float(x)) for x in flat]).reshape(*a.shape, 4)
    if a.ndim == 0:
        v, sh, th, k = (float(out[i]) for i in range(4))
        return ElasticaTip(float(a), v, sh, th, k)
    return ElasticaTip(a.copy(), out[..., 0], out[..., 1], out[..., 2], out[..., 3])


def elastica_dead_tip_force_shape(alpha: object, zeta: object) -> ElasticaShape:
    """Shape of the cantilever elastica under a dead tip force at normalised arc lengths.

    Parameters
    ----------
    alpha : float
        Load parameter ``P L^2 / EI`` [-], non-negative.
    zeta : array_like, shape (N,)
        Normalised arc lengths ``s / L`` in ``[0, 1]``.

    Returns
    -------
    ElasticaShape
        ``x / L``, ``y / L`` (along the force) and the tangent angle at each ``zeta``.
    """
    a = float(_check_alpha(as_finite_float(alpha, "alpha (= P L^2 / EI)", unit="-")))
    z = as_array(zeta, "zeta (= s / L)", shape=(None,), unit="-")
    if np.any(z < 0) or np.any(z > 1):
        raise SoftshapeError(f"zeta (= s / L) [-] has values outside [0, 1]: {z.min()}..{z.max()}")
    tip = elastica_dead_tip_force(a)
    if a == 0.0:
        zeros = np.zeros_like(z)
        return ElasticaShape(z.copy(), z.copy(), zeros, zeros.copy(), tip)
    st = _solve_state(a)
    m, phi1 = st.m, st.phi1
    sa = np.sqrt(a)
    u = ellipkinc(phi1, m) + sa * z
    _, _, _, phi = ellipj(u, m)
    phi = np.minimum(phi, 0.5 * np.pi)  # rounding at the tip
    sin_theta = np.clip(2.0 * m * np.sin(phi) ** 2 - 1.0, -1.0, 1.0)
    sin_theta0 = np.sin(tip.tip_angle_rad)
    x = np.sqrt(2.0 / a) * (np.sqrt(sin_theta0) - np.sqrt(np.maximum(sin_theta0 - sin_theta, 0.0)))
    y = z - 2.0 * (ellipeinc(phi, m) - ellipeinc(phi1, m)) / sa
    theta = np.arcsin(sin_theta)
    return ElasticaShape(z.copy(), x, y, theta, tip)


def circular_arc_tip(
    moment_nm: object, *, length_m: object, bending_stiffness_nm2: object
) -> CircularArcTip:
    """Tip of a straight cantilever bent by a pure end moment: a circular arc.

    Parameters
    ----------
    moment_nm : float or array_like, shape (...)
        End moment about the normal of the bending plane [N m]; positive bends towards ``+y``.
    length_m : float
        Rod length ``L`` [m], positive.
    bending_stiffness_nm2 : float
        Bending stiffness ``EI`` [N m^2], positive.

    Returns
    -------
    CircularArcTip
        Tip ``x = L sin(mu) / mu``, ``y = L (1 - cos(mu)) / mu`` with ``mu = M L / EI``
        (evaluated without cancellation for small ``mu``), tip angle ``mu`` and curvature.
    """
    m = as_array(moment_nm, "moment_nm", unit="N m")
    length = as_finite_float(length_m, "length_m", unit="m", positive=True)
    ei = as_finite_float(
        bending_stiffness_nm2, "bending_stiffness_nm2", unit="N m^2", positive=True
    )
    kappa = m / ei
    mu = kappa * length
    # sin(mu)/mu = sinc(mu/pi); (1 - cos mu)/mu = (mu/2) sinc(mu/(2 pi))^2
    x = length * np.sinc(mu / np.pi)
    y = length * 0.5 * mu * np.sinc(mu / (2.0 * np.pi)) ** 2
    if m.ndim == 0:
        return CircularArcTip(float(x), float(y), float(mu), float(kappa))
    return CircularArcTip(x, y, mu, kappa)
