"""One compiled variant per curve kernel, whatever layout the caller's arrays have.

numba compiles a kernel (and everything it calls) once per combination of argument layouts;
read-only (frozen results, broadcast views) and strided (column slices) inputs used to add up
to eight variants of the G1 construction, about a minute of a first run. The public functions
hand the kernels C-contiguous writable float64 arrays (``kernel_input``); these calls feed them
every awkward layout and check that no second variant appears.
"""

from __future__ import annotations

import numpy as np

from softshape._validation import kernel_input, readonly
from softshape.curves import PHQuintic, PHSpline, fit_ph
from softshape.curves._angle_kernels import _nb_canonical
from softshape.curves._fit_kernels import _nb_chain, _nb_jac
from softshape.curves._ph_kernels import _nb_c1_batch, _nb_g1, _nb_g1_batch


def _awkward(a):
    """a read-only copy and a strided (non-contiguous) copy of a."""
    a = np.asarray(a, dtype=np.float64)
    wide = np.zeros((*a.shape[:-1], 2 * a.shape[-1]))
    wide[..., ::2] = a
    return readonly(a), wide[..., ::2]


def test_kernel_input_copies_only_what_a_kernel_cannot_take():
    a = np.arange(6.0)
    assert kernel_input(a) is a
    for b in (readonly(a), a[::2], a.astype(np.float32), np.asfortranarray(a.reshape(2, 3))):
        c = kernel_input(b)
        assert c is not b and c.dtype == np.float64
        assert c.flags.c_contiguous and c.flags.writeable
        np.testing.assert_array_equal(c, b)


def test_g1_c1_and_fit_compile_one_variant_each():
    p0, p1 = np.zeros(3), np.array([0.01, 0.0, 0.08])
    t0, t1 = np.array([0.0, 0.0, 1.0]), np.array([0.3, 0.0, 0.95]) / np.hypot(0.3, 0.95)
    for a0, a1 in zip(_awkward(p0), _awkward(p1), strict=True):
        for b0, b1 in zip(_awkward(t0), _awkward(t1), strict=True):
            PHQuintic.g1(a0, b0, a1, b1, 0.1)
            PHQuintic.g1(a0, b0, a1, b1, 0.1, normal=readonly([0.0, 1.0, 0.0]))
            PHQuintic.g1(a0, b0, a1, b1, 0.1, angles=readonly([1.0, 2.0]))
    P = np.stack([p0, p1, 2 * p1])
    T = np.stack([t0, t1, t1])
    for Pa, Ta in zip(_awkward(P), _awkward(T), strict=True):
        PHQuintic.g1(Pa[:2], Ta[:2], Pa[1:], Ta[1:], readonly([0.1, 0.1]))
        PHQuintic.g1(np.broadcast_to(p0, (2, 3)), Ta[:2], Pa[1:], Ta[1:], readonly([0.1, 0.17]))
        PHQuintic.c1(Pa[:2], 0.1 * Ta[:2], Pa[1:], 0.1 * Ta[1:])
        PHQuintic.c1(p0, 0.1 * t0, p1, 0.1 * t1)
        PHQuintic.c1(Pa[0], readonly(0.1 * t0), Pa[1], Ta[1])
    truth = PHSpline.g1_chain(P, T, [0.1, 0.1])
    q = truth.points(60)
    for base_p, base_t in zip(_awkward(p0), _awkward(t0), strict=True):
        r = fit_ph(readonly(q), readonly([0.1, 0.1]), base_position=base_p, base_tangent=base_t)
        assert r.success
    for kernel in (_nb_g1, _nb_g1_batch, _nb_canonical, _nb_c1_batch, _nb_chain, _nb_jac):
        assert len(kernel.signatures) == 1, (kernel.py_func.__name__, kernel.signatures)
