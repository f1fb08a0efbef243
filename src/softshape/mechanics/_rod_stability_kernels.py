"""Compiled kernels of the rod solver's stability test and station Jacobians (numba).

Both read the tangent columns that :func:`softshape.mechanics._rod_kernels.integrate_nb` leaves
at the nodes and section ends (see that module for the state and the columns): the stability
test propagates the Jacobi fields of the solution between nodes and looks for a focal point
(a conjugate point of the clamped rod under dead loads); the station Jacobians are the pressure
derivatives of every station's position and frame.
"""

from __future__ import annotations

import numpy as np

from .._geometry_nb import matrix_from_quaternion_derivative, rotation_vector_of_change
from .._kernel_cache import njit

__all__ = ["station_jacobians_nb", "unstable_node_nb"]


@njit(cache=True, error_model="numpy")
def _focal_test(A):
    """True if the 3x3 matrix ``A`` has ``det <= 0`` or a negative real eigenvalue."""
    a00, a01, a02 = A[0, 0], A[0, 1], A[0, 2]
    a10, a11, a12 = A[1, 0], A[1, 1], A[1, 2]
    a20, a21, a22 = A[2, 0], A[2, 1], A[2, 2]
    det = (
        a00 * (a11 * a22 - a12 * a21)
        - a01 * (a10 * a22 - a12 * a20)
        + a02 * (a10 * a21 - a11 * a20)
    )
    if not det > 0.0:
        return True
    tr = a00 + a11 + a22
    c2 = (a00 * a11 - a01 * a10) + (a00 * a22 - a02 * a20) + (a11 * a22 - a12 * a21)
    # characteristic polynomial l^3 - tr l^2 + c2 l - det: with det > 0 a negative real root
    # means two, i.e. the local maximum (smaller critical point) is negative with value >= 0
    disc = tr * tr - 3.0 * c2
    if disc >= 0.0:
        lc = (tr - np.sqrt(disc)) / 3.0
        if lc < 0.0 and ((lc - tr) * lc + c2) * lc - det >= 0.0:
            return True
    return False


@njit(cache=True, error_model="numpy")
def _matmul_6x6_6x3(A, B):
    """``A @ B`` for a (6, 6) and a (6, 3) matrix (no BLAS call to compile)."""
    C = np.zeros((6, 3))
    for r in range(6):
        for c in range(3):
            acc = 0.0
            for j in range(6):
                acc += A[r, j] * B[j, c]
            C[r, c] = acc
    return C


@njit(cache=True, error_model="numpy")
def unstable_node_nb(node_dy, seg_node, nloc, end_y, end_dy):
    """First node where ``A(s) = dm(s)/dm(0)`` (along the whole rod) shows a focal point, or -1.

    ``A(0) = I``; an eigenvalue of ``A`` reaching zero (a focal point of the clamped-free
    problem with dead loads) makes the equilibrium unstable. Flagged when ``det A <= 0`` or
    ``A`` has a negative real eigenvalue (a double crossing, as in symmetric buckling, keeps
    ``det A > 0``). With several segments the segment maps are chained.
    """
    K = seg_node.shape[0]
    N = node_dy.shape[0]
    T = np.zeros((6, 3))  # (dtheta, dm) at the current segment start per unit dm(0)
    for i in range(3):
        T[3 + i, i] = 1.0
    A = np.empty((3, 3))
    Phi = np.zeros((6, 6))
    off = 6 - nloc  # local column of perturbation j is j - off
    kseg = 0
    for n in range(1, N):
        if kseg + 1 < K and n == seg_node[kseg + 1]:
            for j in range(off, 6):
                lc = j - off
                o0, o1, o2 = rotation_vector_of_change(
                    end_y[kseg, 3:7],
                    end_dy[kseg, 3, lc],
                    end_dy[kseg, 4, lc],
                    end_dy[kseg, 5, lc],
                    end_dy[kseg, 6, lc],
                )
                Phi[0, j] = o0
                Phi[1, j] = o1
                Phi[2, j] = o2
                for r in range(3):
                    Phi[3 + r, j] = end_dy[kseg, 7 + r, lc]
            T = _matmul_6x6_6x3(Phi, T)
            kseg += 1
        for r in range(3):
            for c in range(3):
                acc = 0.0
                for j in range(off, 6):
                    acc += node_dy[n, 7 + r, j - off] * T[j, c]
                A[r, c] = acc
        if _focal_test(A):
            return n
    return -1


@njit(cache=True, error_model="numpy")
def station_jacobians_nb(
    node_y,
    node_dy,
    seg_node,
    nloc,
    D,
    end_dy,
    Rn,
    un,
    node_sec,
    kinv,
    ch_sec,
    ch_a,
    ch_b,
    dpos,
    dtan,
    dpp,
    rot,
):
    """Total pressure derivatives at the nodes (fills ``dpos, dtan, dpp, rot``, (N, 3, nc)).

    ``D[k]`` (nloc, nc) are the derivatives of segment ``k``'s unknowns with respect to the
    pressures (implicit function theorem); the node tangents combine them with the direct
    pressure columns; positions add the chord changes of the previous segments.
    """
    N = node_y.shape[0]
    K = seg_node.shape[0]
    nc = D.shape[2]
    T = np.empty((10, nc))
    off = np.zeros((3, nc))
    dR = np.empty((3, 3))
    R = np.empty((3, 3))
    kseg = 0
    for n in range(N):
        if kseg + 1 < K and n == seg_node[kseg + 1]:
            for r in range(3):
                for c in range(nc):
                    acc = end_dy[kseg, r, nloc + c]
                    for j in range(nloc):
                        acc += end_dy[kseg, r, j] * D[kseg, j, c]
                    off[r, c] += acc
            kseg += 1
        for r in range(10):
            for c in range(nc):
                acc = node_dy[n, r, nloc + c]
                for j in range(nloc):
                    acc += node_dy[n, r, j] * D[kseg, j, c]
                T[r, c] = acc
        for r in range(3):
            for c in range(nc):
                T[r, c] += off[r, c]
        q = node_y[n, 3:7]
        for r in range(3):
            for cc in range(3):
                R[r, cc] = Rn[n, r, cc]
        sec = node_sec[n]
        m0, m1, m2 = node_y[n, 7], node_y[n, 8], node_y[n, 9]
        u0, u1, u2 = un[n, 0], un[n, 1], un[n, 2]
        for c in range(nc):
            a, b, cq, d = T[3, c], T[4, c], T[5, c], T[6, c]
            matrix_from_quaternion_derivative(q[0], q[1], q[2], q[3], a, b, cq, d, R, dR)
            e0, e1, e2 = T[7, c], T[8, c], T[9, c]
            dv0 = (
                dR[0, 0] * m0
                + dR[1, 0] * m1
                + dR[2, 0] * m2
                + R[0, 0] * e0
                + R[1, 0] * e1
                + R[2, 0] * e2
            )
            dv1 = (
                dR[0, 1] * m0
                + dR[1, 1] * m1
                + dR[2, 1] * m2
                + R[0, 1] * e0
                + R[1, 1] * e1
                + R[2, 1] * e2
            )
            du0 = kinv[sec, 0] * dv0
            du1 = kinv[sec, 1] * dv1
            if ch_sec[c] == sec:
                du0 += ch_a[c, 0] - ch_b[c, 0] * u0
                du1 += ch_a[c, 1] - ch_b[c, 1] * u1
            for r in range(3):
                dpos[n, r, c] = T[r, c]
                dtan[n, r, c] = dR[r, 2]
                dpp[n, r, c] = du1 * R[r, 0] + u1 * dR[r, 0] - du0 * R[r, 1] - u0 * dR[r, 1]
            o0, o1, o2 = rotation_vector_of_change(q, a, b, cq, d)
            rot[n, 0, c] = o0
            rot[n, 1, c] = o1
            rot[n, 2, c] = o2
        _ = u2
