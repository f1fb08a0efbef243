"""Grasps with contact: fingers pressed onto the object, grip-force pressures, hold or slip."""

from __future__ import annotations

import json
import math

import matplotlib
import numpy as np
import pytest

from softshape import ContactGraspStatus
from softshape.cli.main import main
from softshape.mechanics.contact import Contact
from softshape.planning.contact_grasp import FingerContact, hold_check, press_grasp
from softshape.planning.grasp import GraspError, plan_grasp
from softshape.planning.objects import builtin_object

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def ball_plan(fea2):
    return plan_grasp("ball", fea2)


def _finger(contacts):
    return FingerContact(
        side=1,
        pressures_pa=np.zeros(2),
        contacts=tuple(contacts),
        force_on_object_n=-sum(c.force_n for c in contacts),
        grip_force_n=0.0,
        shape_m=np.zeros((2, 3)),
        max_penetration_m=0.0,
        success=True,
        message="",
        solution=None,
    )


def _contact(x, y, normal, force):
    n = np.array([*normal, 0.0])
    return Contact(
        s_m=0.1,
        position_m=np.array([x, y, 0.0]),
        normal=n,
        force_n=force * n,
        obstacle=0,
        gap_m=0.0,
    )


def test_hold_check_of_a_symmetric_squeeze_matches_the_closed_form():
    """Two opposite contacts squeezing with N each: friction 2 mu N against the weight."""
    N, mass = 0.8, 0.05
    ball = builtin_object("ball")  # only its centroid is used: the origin
    c = ball.centroid_m
    fingers = (
        _finger([_contact(c[0] - 0.02, c[1], (-1.0, 0.0), N)]),
        _finger([_contact(c[0] + 0.02, c[1], (1.0, 0.0), N)]),
    )
    W = mass * 9.81
    free = hold_check(fingers, ball, object_mass_kg=mass)
    assert free.holds and free.friction is None
    assert free.mu_needed == pytest.approx(W / (2 * N), rel=1e-3)
    held = hold_check(fingers, ball, object_mass_kg=mass, friction=0.5)
    assert held.holds and held.margin_n == pytest.approx(2 * 0.5 * N - W, rel=1e-6)
    assert "holds with margin" in held.message
    slip = hold_check(fingers, ball, object_mass_kg=mass, friction=0.2)
    assert not slip.holds and slip.margin_n < 0
    assert f"needs mu >= {W / (2 * N):.3g}" in slip.message
    # one finger alone cannot balance its own push: no friction helps
    lone = hold_check(fingers[:1], ball, object_mass_kg=mass, friction=1.0)
    assert not lone.holds and math.isinf(lone.mu_needed)
    assert "pushed out of the grasp" in lone.message


def test_fingers_pressed_at_the_plan_pressures_touch_without_penetrating(ball_plan, fea2):
    pressed = press_grasp(ball_plan, fea2)
    assert pressed.success and pressed.status == ContactGraspStatus.HOLDS
    for f in pressed.fingers:
        assert f.success and f.contacts
        assert f.max_penetration_m <= 1e-6 * fea2.length_m
        for c in f.contacts:
            assert c.force_n @ c.normal >= 0.0  # compressive: the object pushes back
        # the plan matches the ball within micrometres: it barely presses
        assert f.grip_force_n < 0.01


@pytest.mark.slow  # a root search of contact solves per finger
def test_requested_grip_force_is_reached_with_higher_pressures(ball_plan, fea2):
    pressed = press_grasp(ball_plan, fea2, grip_force_n=0.3, object_mass_kg=0.02, friction=0.8)
    assert pressed.success, pressed.message
    for f, planned in zip(pressed.fingers, ball_plan.fingers, strict=True):
        assert f.grip_force_n == pytest.approx(0.3, rel=2e-3)
        assert np.all(f.pressures_pa > planned.pressures_pa)
        assert np.all(f.pressures_pa <= 55e3)
    assert pressed.hold.holds and pressed.hold.margin_n > 0
    # the two mirror-image fingers push the ball symmetrically: no net moment
    assert abs(pressed.net_moment_nm) < 1e-6


@pytest.mark.slow  # contact solves up to the chambers' maximum pressures
def test_grip_beyond_the_pressure_bounds_is_reported(ball_plan, fea2):
    pressed = press_grasp(ball_plan, fea2, grip_force_n=50.0)
    assert not pressed.success
    assert pressed.status == ContactGraspStatus.GRIP_UNREACHABLE
    assert "beyond reach" in pressed.message and "maximum pressures" in pressed.message


def test_plan_grasp_with_contact_adds_contacts_to_the_json(fea2):
    plan = plan_grasp("ball", fea2, contact=True, object_mass_kg=0.02)
    d = json.loads(json.dumps(plan.to_dict()))
    assert d["holds"] is False  # at the shape-matching pressures the grip is negligible
    assert "contact" in d and d["contact"]["hold"]["object_mass_kg"] == 0.02
    for f in d["fingers"]:
        assert f["contacts"] and f["grip_force_n"] >= 0
        assert {"s_m", "position_m", "normal", "force_n"} <= set(f["contacts"][0])
    with pytest.raises(GraspError, match="need contact=True"):
        plan_grasp("ball", fea2, object_mass_kg=0.02)


def test_grasp_cli_with_contact_prints_forces_and_draws_arrows(capsys, tmp_path):
    out = tmp_path / "grasp.png"
    code = main(["grasp", "--object", "ball", "--robot", "fea-2", "--contact", "--plot", str(out)])
    text = capsys.readouterr().out
    assert code == 0
    assert "pressed onto the object" in text and "grip force [N]" in text
    assert out.stat().st_size > 10_000


def test_contact_figure_has_pressed_fingers_and_force_arrows(ball_plan, fea2):
    from matplotlib.quiver import Quiver

    from softshape.plotting.grasp import plot_grasp

    plan = plan_grasp("ball", fea2, contact=True)
    fig = plot_grasp(plan)
    ax = fig.axes[0]
    labels = [line.get_label() for line in ax.get_lines()]
    assert sum("pressed on the object" in lab for lab in labels) == 2
    assert any(isinstance(c, Quiver) for c in ax.collections)
    texts = " ".join(t.get_text() for t in ax.texts)
    assert "grip" in texts and "contacts" in texts
    matplotlib.pyplot.close(fig)


def test_contact_options_need_contact(capsys):
    assert main(["grasp", "--object", "ball", "--grip-force-n", "1"]) == 2
    assert "need --contact" in capsys.readouterr().err


def test_contour_as_obstacle_is_the_outline_extruded(fea1):
    ball = builtin_object("ball")
    prism = ball.as_obstacle()
    d, _n = prism.signed_distance(np.c_[ball.points_m, np.zeros(ball.n_points)])
    np.testing.assert_allclose(d, 0.0, atol=1e-15)
    centre = np.array([*ball.centroid_m, 0.3])  # any height: a prism along z
    assert prism.signed_distance(centre[None])[0][0] < 0


@pytest.mark.slow  # two grip-force searches
@pytest.mark.parametrize(
    ("friction", "code", "words"),
    [("0.8", 0, "holds with margin"), ("0.1", 1, "slips: needs mu >=")],
)
def test_documented_contact_grasp_commands(capsys, friction, code, words):
    args = [
        "grasp",
        "--object",
        "ball",
        "--robot",
        "fea-2",
        "--contact",
        "--grip-force-n",
        "0.3",
        "--object-mass-kg",
        "0.02",
        "--friction",
        friction,
    ]
    assert main(args) == code
    assert words in capsys.readouterr().out
