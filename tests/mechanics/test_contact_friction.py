"""Coulomb friction in the contact statics against independent computations.

The finger (fea-1, no gravity) curls onto a cylinder placed across the free tip's path: at 20
kPa the free tip reaches the surface exactly (the touch-down point is known by construction,
the surface there perpendicular to the tip's motion), and the pressure rises to 30 kPa. The
oracles use the plain rod solver only: a stuck tip is the rod whose tip force holds the tip at
the touch-down point; a slipping tip is the rod whose tip force ``f_n (n + mu t)`` keeps the tip
on the surface, ``t`` opposing the slide.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import fsolve

from softshape import SoftshapeError
from softshape._status import ContactStatus
from softshape.mechanics import Loads, solve_statics
from softshape.mechanics.contact import solve_contact_statics
from softshape.mechanics.obstacles import Cylinder, Sphere

NO_G = Loads(gravity=(0, 0, 0))
P_TOUCH, P, R = 20e3, 30e3, 0.03


@pytest.fixture(scope="module")
def setup(fea1):
    spec = fea1.rod_spec()
    a = solve_statics(spec, [P_TOUCH], NO_G, tol_m=1e-11)
    b = solve_statics(spec, [P_TOUCH * 1.0001], NO_G, tol_m=1e-11)
    anchor = a.p[-1]
    v = (b.p[-1] - anchor) / np.linalg.norm(b.p[-1] - anchor)
    centre = anchor + R * v  # the surface passes through the anchor with normal -v
    return spec, anchor, centre, Cylinder(centre, R)


def _tip_force(spec, f):
    return solve_statics(spec, [P], Loads(gravity=(0, 0, 0), tip_force=f), tol_m=1e-11)


def test_large_friction_sticks_where_the_tip_touched(setup):
    spec, anchor, _c, cyl = setup
    mu = 5.0
    cs = solve_contact_statics(spec, [P], NO_G, [cyl], friction=mu, tol_m=1e-9)
    assert cs.success, cs.message
    (c,) = cs.contacts
    assert c.s_m == pytest.approx(spec.length_m) and c.stick and c.state == "stick"

    def held(f):
        return (_tip_force(spec, [f[0], f[1], 0.0]).p[-1] - anchor)[:2]

    f = fsolve(held, [0.0, 0.1], xtol=1e-13)
    assert np.max(np.abs(held(f))) < 1e-12
    F = np.array([f[0], f[1], 0.0])
    np.testing.assert_allclose(c.force_n, F, rtol=0, atol=2e-5 * np.linalg.norm(F))
    np.testing.assert_allclose(cs.rod.p[-1], anchor, atol=1e-8)
    # the oracle's own friction demand is inside the cone, the contact's too
    fn = c.force_n @ c.normal
    assert fn > 0 and np.linalg.norm(c.tangential_force_n) <= mu * fn
    assert np.linalg.norm(c.tangential_force_n) > 0.5 * fn  # friction does hold it
    np.testing.assert_allclose(c.tangential_force_n @ c.normal, 0.0, atol=1e-12)
    # equilibrium of the whole rod: the clamp carries the contact force, the post feels -F
    np.testing.assert_allclose(cs.rod.n[0], c.force_n, atol=1e-9)
    np.testing.assert_allclose(cs.obstacle_forces_n[0], -c.force_n)


def test_small_friction_slips_on_the_cone(setup):
    spec, anchor, centre, cyl = setup
    mu = 0.5
    cs = solve_contact_statics(spec, [P], NO_G, [cyl], friction=mu, tol_m=1e-9)
    assert cs.success, cs.message
    (c,) = cs.contacts
    assert c.state == "slip" and not c.stick
    fn = c.force_n @ c.normal
    assert np.linalg.norm(c.tangential_force_n) == pytest.approx(mu * fn, rel=1e-9)
    slid = cs.rod.p[-1] - anchor
    assert np.linalg.norm(slid) > 1e-4
    assert c.tangential_force_n @ slid < 0  # the friction opposes the slide
    # the oracle: a tip force fn (n + mu t) at the angle th of the tip on the cylinder, t the
    # tangent opposing the slide (its sense from the frictionless solution's slide)
    free = solve_contact_statics(spec, [P], NO_G, [cyl], tol_m=1e-9)
    d_free = free.rod.p[-1] - anchor

    def on_surface(x):
        fn_, th = x
        n = np.array([np.cos(th), np.sin(th), 0.0])
        t = np.array([-np.sin(th), np.cos(th), 0.0])
        t = -t if t @ d_free > 0 else t
        d = _tip_force(spec, fn_ * (n + mu * t)).p[-1] - centre
        return [np.linalg.norm(d[:2]) - R, np.arctan2(d[1], d[0]) - th]

    x0 = [fn, np.arctan2(c.normal[1], c.normal[0])]
    x = fsolve(on_surface, x0, xtol=1e-13)
    assert np.max(np.abs(on_surface(x))) < 1e-12
    assert fn == pytest.approx(x[0], rel=1e-6)
    np.testing.assert_allclose(c.normal[:2], [np.cos(x[1]), np.sin(x[1])], atol=1e-6)


def test_vanishing_friction_recovers_the_frictionless_answer(setup):
    spec, _a, _c, cyl = setup
    free = solve_contact_statics(spec, [P], NO_G, [cyl], tol_m=1e-9)
    tiny = solve_contact_statics(spec, [P], NO_G, [cyl], friction=1e-9, tol_m=1e-9)
    assert free.success and tiny.success
    assert [c.state for c in free.contacts] == ["frictionless"]
    np.testing.assert_allclose(
        tiny.contacts[0].force_n, free.contacts[0].force_n, rtol=0, atol=1e-6
    )
    np.testing.assert_allclose(tiny.rod.p[-1], free.rod.p[-1], atol=1e-8)


def test_zero_friction_is_the_frictionless_solve(setup):
    spec, _a, _c, cyl = setup
    a = solve_contact_statics(spec, [P], NO_G, [cyl])
    b = solve_contact_statics(spec, [P], NO_G, [cyl], friction=0.0)
    for name in ("s_m", "p", "R", "n", "m", "u"):
        np.testing.assert_array_equal(getattr(a.rod, name), getattr(b.rod, name))
    assert [c.force_n.tolist() for c in a.contacts] == [c.force_n.tolist() for c in b.contacts]
    assert all(c.state == "frictionless" and not c.stick for c in b.contacts)
    np.testing.assert_array_equal(b.contacts[0].tangential_force_n, np.zeros(3))


def test_coulomb_cone_and_balance_in_3d(cbha):
    """cbha pressed against a ball: every contact inside its cone, the rod in equilibrium."""
    spec = cbha.rod_spec()
    Pc = [0.0, 60e3, 0.0, 0.0, 60e3, 0.0]
    tip = solve_statics(spec, Pc, NO_G).p[-1]
    bend = (tip - spec.base_position_m) * np.array([1, 1, 0])
    ball = Sphere(tip + 0.02 * bend / np.linalg.norm(bend), 0.025)
    for mu in (0.3, 2.0):
        cs = solve_contact_statics(spec, Pc, NO_G, [ball], friction=mu)
        assert cs.success, cs.message
        assert cs.contacts and cs.max_penetration_m <= 1e-6 * spec.length_m
        for c in cs.contacts:
            fn = c.force_n @ c.normal
            assert fn > 0
            assert np.linalg.norm(c.tangential_force_n) <= mu * fn * (1 + 1e-9)
            assert c.state in ("stick", "slip")
        total = sum(c.force_n for c in cs.contacts)
        np.testing.assert_allclose(cs.rod.n[0], total, atol=1e-9)


def test_bad_friction_is_refused(setup):
    spec, _a, _c, cyl = setup
    for bad in (-0.1, float("nan"), "high"):
        with pytest.raises(SoftshapeError, match="friction"):
            solve_contact_statics(spec, [P], NO_G, [cyl], friction=bad)


@pytest.mark.slow  # the continuation halves its step down to its limit
def test_friction_on_a_wrapped_stretch_is_reported_not_hidden(fea1):
    """Many stuck stations close together (a known limit, docs/contact.md): success=False."""
    spec = fea1.rod_spec()
    cs = solve_contact_statics(
        spec, [55e3], NO_G, [Cylinder((0.0, -0.03, 0.0), 0.03)], friction=0.3
    )
    assert not cs.success
    assert "continuation with friction stopped" in cs.message
    for c in cs.contacts:  # what it reports still obeys Coulomb's law
        fn = c.force_n @ c.normal
        assert np.linalg.norm(c.tangential_force_n) <= 0.3 * fn * (1 + 1e-9) + 1e-12


# the C-clip: fea-1 at 40 kPa clamped tangent to a 45 mm post; at 80 % of the pressure its
# natural curvature equals the post's and the whole finger lies on it at once
P_CLIP, R_CLIP = 40e3, 0.045
POST = Cylinder((0.0, -R_CLIP, 0.0), R_CLIP)


def _arc(s):
    """The post's surface at arc length ``s`` from the clamp: where each material point of the
    finger touched down (at 80 % of the pressure the finger lies on the post)."""
    s = np.atleast_1d(s)
    return np.c_[R_CLIP * np.sin(s / R_CLIP), R_CLIP * (np.cos(s / R_CLIP) - 1.0), 0 * s]


def test_c_clip_tip_held_where_it_touched_is_no_equilibrium(fea1):
    """Why the C-clip's tip slips at any friction: the plain rod whose tip force holds the tip
    where it touched down (on an inextensible finger the whole arc is then locked) pushes the
    middle into the post, so no force at the tip alone holds it there."""
    spec = fea1.rod_spec()
    anchor = _arc(spec.length_m)[0]

    def rod(f):
        ld = Loads(gravity=(0, 0, 0), tip_force=[f[0], f[1], 0.0])
        return solve_statics(spec, [P_CLIP], ld, tol_m=1e-12)

    f = fsolve(lambda f: (rod(f).p[-1] - anchor)[:2], [1.0, -1.0], xtol=1e-13)
    sol = rod(f)
    assert np.max(np.abs(sol.p[-1] - anchor)) < 1e-12
    d, _n = POST.signed_distance(sol.at(np.linspace(0.0, spec.length_m, 201)[1:-1]))
    assert d.min() < -1e-4  # 0.24 mm inside


def test_c_clip_with_vanishing_friction_is_the_frictionless_answer(fea1):
    spec = fea1.rod_spec()
    free = solve_contact_statics(spec, [P_CLIP], NO_G, [POST], tol_m=1e-9)
    tiny = solve_contact_statics(spec, [P_CLIP], NO_G, [POST], friction=1e-9, tol_m=1e-9)
    assert free.success and tiny.success, tiny.message
    (c,) = tiny.contacts
    assert c.s_m == pytest.approx(spec.length_m)
    np.testing.assert_allclose(c.force_n, free.contacts[0].force_n, rtol=0, atol=1e-6)
    np.testing.assert_allclose(tiny.rod.p[-1], free.rod.p[-1], atol=1e-8)


@pytest.mark.slow  # about 1900 rod solves along the continuation (one to two minutes)
def test_c_clip_with_friction_slips_at_the_tip_and_holds_a_stretch_at_the_clamp(fea1):
    spec = fea1.rod_spec()
    L, mu = spec.length_m, 0.8
    cs = solve_contact_statics(spec, [P_CLIP], NO_G, [POST], friction=mu)
    assert cs.success, cs.message
    assert cs.max_penetration_m <= 1e-6 * L
    for c in cs.contacts:  # Coulomb's law at every contact
        fn = c.force_n @ c.normal
        assert fn > 0
        np.testing.assert_allclose(c.tangential_force_n @ c.normal, 0.0, atol=1e-12)
        assert np.linalg.norm(c.tangential_force_n) <= mu * fn * (1 + 1e-9)
    # the clamp carries the contact forces, the post feels their opposite
    total = sum(c.force_n for c in cs.contacts)
    np.testing.assert_allclose(cs.rod.n[0], total, atol=1e-9)
    np.testing.assert_allclose(cs.obstacle_forces_n[0], -total, atol=1e-15)
    # the tip slides back along the post from where it touched, the friction against it
    tip = cs.contacts[-1]
    assert tip.s_m == pytest.approx(L) and tip.state == "slip"
    fn = tip.force_n @ tip.normal
    assert np.linalg.norm(tip.tangential_force_n) == pytest.approx(mu * fn, rel=1e-9)
    slid = cs.rod.p[-1] - _arc(L)[0]
    assert np.linalg.norm(slid) > 1e-4
    assert tip.tangential_force_n @ slid < -0.9 * np.linalg.norm(slid) * mu * fn
    # a stretch at the clamp stays where it touched down; the middle lifts off
    stuck = [c for c in cs.contacts if c.stick]
    assert len(stuck) >= 5 and max(c.s_m for c in stuck) < 0.5 * L
    for c in stuck:
        np.testing.assert_allclose(cs.rod.at([c.s_m])[0], _arc(c.s_m)[0], atol=1e-6 * L)
    d, _n = POST.signed_distance(cs.rod.at([0.7 * L]))
    assert d[0] > 1e-4


def test_a_friction_continuation_stops_at_its_path_budget(fea1):
    """Five per-step budgets along the whole path: a continuation that needs more stops with
    ITERATION_LIMIT and says so (the C-clip with mu = 0.8 needs 800 iterations)."""
    cs = solve_contact_statics(
        fea1.rod_spec(),
        [40e3],
        NO_G,
        [Cylinder((0.0, -0.045, 0.0), 0.045)],
        friction=0.8,
        max_iter=3,
    )
    assert not cs.success
    assert cs.status == ContactStatus.ITERATION_LIMIT
    assert cs.nit >= 15
    assert "Newton iterations along the path (at most 5 x max_iter = 15)" in cs.message
