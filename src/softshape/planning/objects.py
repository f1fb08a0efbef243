"""Built-in grasp objects: the paper's ball and a mango-like contour (Section V-A, Fig. 8).

* ``ball``: a circle of 90 mm diameter (the paper's ball), centred at the origin.
* ``mango``: a smooth, convex, egg-like closed curve with a tilted tip, bounding box exactly
  105 mm x 75 mm centred at the origin, radius of curvature from about 14.5 mm (the tip, at
  ``+x``) to about 160 mm (the flat lower flank). It is the anisotropic scaling of the
  trigonometric polynomial (harmonics 0 to 2)

  .. math::

      u(t) = \\cos t, \\qquad
      v(t) = b \\sin t - \\tfrac{b e}{2} \\sin 2t - \\tfrac{d}{2} (1 + \\cos 2t),
      \\qquad t \\in [0, 2\\pi),

  with ``b = 0.7`` (aspect), ``e = 0.2`` (egg asymmetry: narrower towards ``+x``) and
  ``d = 0.15`` (bend: both flanks sag towards the tip, which points down and the lower
  flank flattens), mapped to ``x = 52.5 mm * u`` and ``y = 75 mm * (v - v_mid) / (v_max -
  v_min)`` so that ``x`` spans exactly ``[-52.5, 52.5]`` mm and ``y`` exactly
  ``[-37.5, 37.5]`` mm (``v_min``, ``v_max`` are found to machine precision). The curve runs
  counter-clockwise from the tip ``t = 0``.

Both are sampled uniformly in arc length of the analytic curve, with every vertex exactly on
the curve.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.integrate import cumulative_trapezoid

from softshape._validation import as_int
from softshape.planning.contour import Contour, ContourError

__all__ = [
    "BALL_DIAMETER_M",
    "BUILTIN_OBJECTS",
    "MANGO_SIZE_M",
    "builtin_object",
    "mango_curve",
]

#: Diameter of the built-in ball [m] (the paper's ball, Section V-A).
BALL_DIAMETER_M = 0.090
#: Bounding box (width along x, height along y) of the built-in mango [m].
MANGO_SIZE_M = (0.105, 0.075)
#: Names accepted by :func:`builtin_object`.
BUILTIN_OBJECTS = ("ball", "mango")

_MANGO_B = 0.7
_MANGO_E = 0.2
_MANGO_D = 0.15
_DEFAULT_POINTS = 720


def _v(t: np.ndarray) -> np.ndarray:
    b, e, d = _MANGO_B, _MANGO_E, _MANGO_D
    return b * np.sin(t) - 0.5 * b * e * np.sin(2 * t) - 0.5 * d * (1 + np.cos(2 * t))


def _dv(t: np.ndarray) -> np.ndarray:
    b, e, d = _MANGO_B, _MANGO_E, _MANGO_D
    return b * np.cos(t) - b * e * np.cos(2 * t) + d * np.sin(2 * t)


def _ddv(t: np.ndarray) -> np.ndarray:
    b, e, d = _MANGO_B, _MANGO_E, _MANGO_D
    return -b * np.sin(t) + 2 * b * e * np.sin(2 * t) + 2 * d * np.cos(2 * t)


@lru_cache(maxsize=1)
def _v_range() -> tuple[float, float]:
    """(min, max) of v(t): dense sampling, then Newton on v'(t) = 0."""
    t = np.linspace(0.0, 2 * np.pi, 4097)[:-1]
    v = _v(t)
    out = []
    for k in (int(np.argmin(v)), int(np.argmax(v))):
        x = float(t[k])
        for _ in range(50):
            step = float(_dv(x) / _ddv(x))
            x -= step
            if abs(step) < 1e-15:
                break
        out.append(float(_v(x)))
    return out[0], out[1]


def mango_curve(t: np.ndarray | float) -> np.ndarray:
    """Points of the built-in mango's analytic curve, shape ``(..., 2)`` [m].

    Parameters
    ----------
    t : float or array_like, shape (...)
        Curve parameter [rad]; ``t = 0`` is the tip (``+x``), increasing ``t`` runs
        counter-clockwise. Not an arc length.
    """
    t = np.asarray(t, dtype=np.float64)
    v0, v1 = _v_range()
    w, h = MANGO_SIZE_M
    x = 0.5 * w * np.cos(t)
    y = h * (_v(t) - 0.5 * (v0 + v1)) / (v1 - v0)
    return np.stack([x, y], axis=-1)


def _mango_speed(t: np.ndarray) -> np.ndarray:
    v0, v1 = _v_range()
    w, h = MANGO_SIZE_M
    return np.hypot(0.5 * w * np.sin(t), h * _dv(t) / (v1 - v0))


def _mango_points(n: int) -> np.ndarray:
    """``n`` points on the mango curve, uniform in its arc length, starting at the tip."""
    m = 1 << 16
    t = np.linspace(0.0, 2 * np.pi, m + 1)
    s = cumulative_trapezoid(_mango_speed(t), t, initial=0.0)
    target = np.arange(n) * (s[-1] / n)
    # trapezoid rule and linear inversion on 65536 intervals: arc-length error ~1e-9 relative
    return mango_curve(np.interp(target, s, t))


def _ball_points(n: int) -> np.ndarray:
    th = 2 * np.pi * np.arange(n) / n
    r = 0.5 * BALL_DIAMETER_M
    return np.column_stack([r * np.cos(th), r * np.sin(th)])


def builtin_object(name: str, *, n_points: int = _DEFAULT_POINTS) -> Contour:
    """A built-in object's contour.

    Parameters
    ----------
    name : str
        One of :data:`BUILTIN_OBJECTS` (``"ball"``, ``"mango"``), case-insensitive.
    n_points : int, optional
        Number of vertices (>= 16), uniform in the curve's arc length, all on the analytic
        curve; default 720 (about 0.4 mm apart).

    Returns
    -------
    Contour
        Counter-clockwise, centred (bounding box) at the origin, in metres; its polygon
        length is slightly below the curve's (by ``pi^2 / (6 n^2)`` relative for the ball).

    Raises
    ------
    ContourError
        Unknown name (the message lists the known ones) or bad ``n_points``.
    """
    key = str(name).strip().lower()
    if key not in BUILTIN_OBJECTS:
        known = ", ".join(repr(k) for k in BUILTIN_OBJECTS)
        raise ContourError(f"unknown built-in object {name!r}: expected one of {known}")
    n = as_int(n_points, "n_points", minimum=16, error=ContourError)
    pts = _ball_points(n) if key == "ball" else _mango_points(n)
    return Contour(pts, name=key, source=f"builtin:{key}")
