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
from softshape.mechanics import Loads, _contact_newton, contact, solve_statics
from softshape.mechanics._contact_newton import positions, stick_compliance
from softshape.mechanics.contact import solve_contact_statics
from softshape.mechanics.obstacles import Cylinder, Plane, Prism, Sphere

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


def test_large_friction_sticks_where_the_tip_touched(setup, monkeypatch):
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
    # the elastic stick: the tip holds where its friction puts it, ``anchor - c_t f_t``
    c_t = stick_compliance(spec)
    slide = cs.rod.p[-1] - anchor
    assert np.linalg.norm(slide) > 1e-8  # (c_t |f_t| = 31 nm: the rule is seen)
    np.testing.assert_allclose(slide, -c_t * c.tangential_force_n, rtol=0, atol=1e-8)
    # and it tends to the rigid stick as the stick compliance shrinks: half of it, half the
    # difference from the rigid oracle (measured 1.96e-5 -> 1.05e-5 relative)
    err = np.abs(c.force_n - F).max()
    monkeypatch.setattr(_contact_newton, "STICK_COMPLIANCE", 0.5 * _contact_newton.STICK_COMPLIANCE)
    half = solve_contact_statics(spec, [P], NO_G, [cyl], friction=mu, tol_m=1e-9)
    assert half.success and half.contacts[0].stick, half.message
    err_half = np.abs(half.contacts[0].force_n - F).max()
    assert 0.4 * err < err_half < 0.6 * err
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


def test_a_planar_finger_slipping_on_a_table_stays_planar(fea1):
    """The tip unloads and bears again within the steps (it slips then along its stuck trial
    force): nothing drives the finger out of its plane."""
    spec = fea1.rod_spec()
    table = Plane((0.0, -0.03, 0.0), (0.0, 1.0, 0.0))
    cs = solve_contact_statics(spec, [30e3], NO_G, [table], friction=1.0)
    assert cs.success, cs.message
    (c,) = cs.contacts
    assert c.state == "slip"
    np.testing.assert_allclose(cs.rod.p[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(c.tangential_force_n[2], 0.0, atol=1e-12)
    assert np.linalg.norm(c.tangential_force_n) == pytest.approx(c.force_n @ c.normal, rel=1e-9)


def test_bad_friction_is_refused(setup):
    spec, _a, _c, cyl = setup
    for bad in (-0.1, float("nan"), "high"):
        with pytest.raises(SoftshapeError, match="friction"):
            solve_contact_statics(spec, [P], NO_G, [cyl], friction=bad)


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
    ITERATION_LIMIT and says so (the C-clip with mu = 0.8 needs about 80 iterations)."""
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


# the degenerate touch-downs: at 80 % of the pressure (the C-clip) or 90.9 % (fea-1 at 55 kPa on a
# 30 mm post, the wrapped stretch) the whole finger lies on its post at once
WRAP_P, WRAP_R = 55e3, 0.03
WRAP = Cylinder((0.0, -WRAP_R, 0.0), WRAP_R)


def _solve_kept(monkeypatch, spec, P, post, mu):
    """``solve_contact_statics`` with friction, and the continuation's last state (its anchors)
    and problem."""
    kept = {}
    run = contact.friction_continuation

    def keep(prob, initial, max_iter):
        out = run(prob, initial, max_iter)
        kept["st"], kept["prob"] = out[0], prob
        return out

    monkeypatch.setattr(contact, "friction_continuation", keep)
    cs = solve_contact_statics(spec, [P], NO_G, [post], friction=mu)
    return cs, kept["st"], kept["prob"]


def _assert_coulomb(cs, st, prob, mu):
    """Equilibrium, no penetration, Coulomb's law at every contact and the elastic stick rule."""
    L = prob.spec.length_m
    assert cs.success, cs.message
    assert cs.max_penetration_m <= 1e-6 * L
    F = np.array([c.force_n for c in cs.contacts])
    # force and moment balance of the whole rod: the clamp carries the contact forces
    np.testing.assert_allclose(cs.rod.n[0], F.sum(axis=0), rtol=0, atol=1e-9)
    arm = cs.rod.at(np.array([c.s_m for c in cs.contacts])) - cs.rod.p[0]
    np.testing.assert_allclose(cs.rod.m[0], np.cross(arm, F).sum(axis=0), rtol=0, atol=1e-9)
    np.testing.assert_allclose(cs.obstacle_forces_n[0], -F.sum(axis=0), rtol=0, atol=1e-12)
    for c in cs.contacts:
        fn = c.force_n @ c.normal
        assert fn > 0
        np.testing.assert_allclose(c.tangential_force_n @ c.normal, 0.0, atol=1e-12)
        assert np.linalg.norm(c.tangential_force_n) <= mu * fn * (1 + 1e-9)
    # the state the contacts were reported from: each stuck point sits where its tangential
    # force holds it (``P_t (p - anchor) = -c_t f_t``), each slipping one slides against its
    # friction from where it was held
    assert [a[0] for a in st.active] == [c.s_m for c in cs.contacts]
    pts = positions(cs.rod, np.array([a[0] for a in st.active]))
    slips = 0
    for j, c in enumerate(cs.contacts):
        n = st.normals[j]
        d = pts[j] - st.anchor[j]
        d -= (d @ n) * n
        if c.state == "stick":
            np.testing.assert_allclose(d, -prob.stick_c * st.ft[j], rtol=0, atol=prob.tol)
        else:
            assert c.state == "slip"
            ft = c.tangential_force_n
            assert np.linalg.norm(ft) == pytest.approx(mu * (c.force_n @ c.normal), rel=1e-9)
            if np.linalg.norm(d) > prob.tol:
                assert ft @ d < -0.99 * np.linalg.norm(ft) * np.linalg.norm(d)
                slips += 1
    return slips


def test_wrapped_stretch_with_vanishing_friction_is_the_frictionless_answer(fea1):
    spec = fea1.rod_spec()
    free = solve_contact_statics(spec, [WRAP_P], NO_G, [WRAP], tol_m=1e-9)
    tiny = solve_contact_statics(spec, [WRAP_P], NO_G, [WRAP], friction=1e-9, tol_m=1e-9)
    assert free.success and tiny.success, tiny.message
    np.testing.assert_allclose(
        tiny.contacts[-1].force_n, free.contacts[-1].force_n, rtol=0, atol=1e-6
    )
    s = np.linspace(0.0, spec.length_m, 101)
    np.testing.assert_allclose(tiny.rod.at(s), free.rod.at(s), rtol=0, atol=1e-8)


@pytest.mark.slow  # 1-4 s each
@pytest.mark.parametrize(
    ("case", "mu"), [("clip", 0.3), ("clip", 5.0), ("wrap", 0.3), ("wrap", 0.8)]
)
def test_friction_on_a_degenerate_touch_down(fea1, monkeypatch, case, mu):
    """The whole finger lies on its post at once: with the elastic stick the continuation goes
    through, the tip slides back along the post against its friction and a stretch at the clamp
    stays stuck."""
    spec = fea1.rod_spec()
    P, post, R = (P_CLIP, POST, R_CLIP) if case == "clip" else (WRAP_P, WRAP, WRAP_R)
    cs, st, prob = _solve_kept(monkeypatch, spec, P, post, mu)
    _assert_coulomb(cs, st, prob, mu)
    L = spec.length_m
    tip = cs.contacts[-1]
    assert tip.s_m == pytest.approx(L) and tip.state == "slip"
    touched = np.array([R * np.sin(L / R), R * (np.cos(L / R) - 1.0), 0.0])
    slid = cs.rod.p[-1] - touched  # from where the tip touched down (mu = 5: 1.5 um)
    assert np.linalg.norm(slid) > 10 * prob.tol
    assert tip.tangential_force_n @ slid < -0.99 * np.linalg.norm(slid) * mu * (
        tip.force_n @ tip.normal
    )
    assert cs.contacts[0].stick and cs.contacts[0].s_m < 0.05 * L
    np.testing.assert_allclose(cs.rod.p[:, 2], 0.0, atol=1e-12)  # planar


@pytest.mark.slow  # three C-clip solves, 3-5 s
def test_c_clip_friction_converges_in_the_stick_compliance(fea1, monkeypatch):
    """Halving or doubling the stick compliance moves the determinate answer (the slipping
    tip: its force and where it slid to) only within the solver's tolerance; how the stuck
    stretch shares its forces it does not decide (docs/contact.md, "Friction")."""
    spec = fea1.rod_spec()
    L = spec.length_m
    out = {}
    for k in (2.0, 1.0, 0.5):
        monkeypatch.setattr(
            _contact_newton, "STICK_COMPLIANCE", k * _contact_newton.STICK_COMPLIANCE
        )
        cs, st, prob = _solve_kept(monkeypatch, spec, P_CLIP, POST, 0.8)
        monkeypatch.undo()
        _assert_coulomb(cs, st, prob, 0.8)
        tip = cs.contacts[-1]
        assert tip.state == "slip"
        out[k] = (tip.force_n @ tip.normal, cs.rod.p[-1])
    fn0, p0 = out[1.0]
    assert fn0 == pytest.approx(1.86666, rel=5e-5)  # rigid stick (before): 1.86666
    for k in (2.0, 0.5):
        assert out[k][0] == pytest.approx(fn0, rel=5e-5)
        np.testing.assert_allclose(out[k][1], p0, rtol=0, atol=2e-6 * L)


@pytest.mark.parametrize("mu", [0.02, 0.05, 0.1, 0.2])
def test_fea2_tip_slipping_on_a_grasp_contour(fea2, mu):
    """fea-2 (30/30 kPa, its weight) against a 180-vertex elliptic contour 20 mm beyond its
    free tip (the contact benchmark). With little friction the tip touches down near x = 50 mm
    and slips back along the contour; with mu <= 0.15 its slip equilibria end in a fold near
    97-99 % of the load and it snaps to the far side (x ~ 18 mm, where the frictionless tip
    lies), stopping short of the frictionless tip by its friction; with mu = 0.2 it stays on
    the near side (docs/contact.md, "Friction", "A snap")."""
    spec, P = fea2.rod_spec(), [30e3, 30e3]
    g = tuple(fea2.gravity_m_s2)
    ld = Loads(gravity=g)
    tip = solve_statics(spec, P, ld).p[-1]
    bend = (tip - spec.base_position_m) * np.array([1.0, 1.0, 0.0])
    c = tip + 0.02 * bend / np.linalg.norm(bend)
    t = np.linspace(0.0, 2 * np.pi, 181)[:-1]
    contour = Prism(c[:2] + 0.03 * np.c_[np.cos(t), 0.8 * np.sin(t)])
    L = spec.length_m
    free = solve_contact_statics(spec, P, ld, [contour])
    cs = solve_contact_statics(spec, P, ld, [contour], friction=mu)
    assert free.success and cs.success, cs.message
    assert cs.max_penetration_m <= 1e-6 * L
    (ct,) = cs.contacts
    assert ct.s_m == pytest.approx(L)
    fn = ct.force_n @ ct.normal
    assert fn > 0
    np.testing.assert_allclose(ct.tangential_force_n @ ct.normal, 0.0, atol=1e-12)
    assert np.linalg.norm(ct.tangential_force_n) <= mu * fn * (1 + 1e-9)
    # balance: the plain rod with the contact force at its tip is the contact solution's rod
    rod = solve_statics(spec, P, Loads(gravity=g, tip_force=ct.force_n), tol_m=1e-11)
    np.testing.assert_allclose(rod.p[-1], cs.rod.p[-1], rtol=0, atol=1e-7 * L)
    np.testing.assert_allclose(cs.obstacle_forces_n[0], -ct.force_n, rtol=0, atol=1e-12)
    assert ct.state == "slip"
    assert np.linalg.norm(ct.tangential_force_n) == pytest.approx(mu * fn, rel=1e-9)
    d_free = free.rod.p[-1] - cs.rod.p[-1]  # the rest of the slide to the frictionless tip
    if mu < 0.2:  # snapped to the far side: slid from x ~ 45 mm towards x ~ 18 mm
        assert np.linalg.norm(d_free) < 0.01 * L  # (0.1 mm to 0.5 mm)
        assert ct.tangential_force_n[0] > 0.0  # against the slide (towards -x)
        assert "a contact snapped in the step to 100.0 %" in cs.message
    else:  # still slipping back on the near side (x ~ 45 mm)
        assert cs.rod.p[-1][0] - free.rod.p[-1][0] > 0.02
        assert "snapped" not in cs.message
    assert ct.tangential_force_n @ d_free < 0  # the friction opposes the slide
