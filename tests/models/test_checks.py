"""Warnings on valid but probably mistaken inputs: pressures in kPa given as Pa, payloads."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from softshape.mechanics.loads import Loads, PointLoad
from softshape.models.checks import (
    LIFT_FACTOR,
    InputWarning,
    PressureUnitsWarning,
    collect_input_warnings,
    lift_ratio,
)

NO_G = Loads(gravity=(0.0, 0.0, 0.0))


def _no_input_warning(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        return fn(*args, **kw)


def test_pressures_that_look_like_kpa_are_warned_about(fea2):
    with pytest.warns(PressureUnitsWarning, match=r"\[20, 45\] Pa.*look like kPa") as rec:
        fea2.forward([20, 45], loads=NO_G)
    assert issubclass(rec[0].category, UserWarning)
    assert rec[0].filename == __file__  # attributed to the caller, not to softshape


@pytest.mark.parametrize(
    "p",
    [
        [0.0, 0.0],  # the rest pose
        [20e3, 45e3],  # real Pa
        [20.1234, 45.5678],  # computed (an inverse's answer near rest), not typed by hand
        [2000.0, 0.0],  # above 1 kPa
        [1e-26, 5e-27],  # round-off of a computed rest pose (an inverse of a straight target)
    ],
)
def test_pressures_in_pa_are_not_warned_about(fea2, p):
    _no_input_warning(fea2.forward, p, loads=NO_G)


def test_inverse_of_a_straight_target_warns_nothing(cbha):
    # cbha's PH-EB inverse of its own rest shape gives pressures of order 1e-26 Pa, which the
    # evaluation's forward call took for kPa typed by hand
    rest = cbha.forward(np.zeros(cbha.n_chambers), loads=NO_G, model="ph-eb").curve
    res = _no_input_warning(cbha.inverse, rest, loads=NO_G)
    assert res.success and np.abs(res.pressures_pa).max() < 1e-20


def test_kpa_lookalike_needs_bounds_well_above_one_kpa(fea1):
    # a chamber of 2 kPa range: 500 Pa is a plausible pressure (and 500 kPa is out of range)
    ch = tuple(dataclasses.replace(c, max_pressure_pa=2e3) for c in fea1.chambers)
    small = dataclasses.replace(fea1, chambers=ch)
    _no_input_warning(small.forward, [500.0], loads=NO_G)


def test_payload_far_beyond_the_chambers_is_warned_about(fea2):
    with pytest.warns(InputWarning, match=r"981 N \(100 kg\).*far more than the robot can lift"):
        fea2.forward([0.0, 0.0], loads=fea2.loads(payload_kg=100.0))
    tgt = fea2.forward([20e3, 20e3], loads=NO_G).points(100)
    with pytest.warns(InputWarning, match="far more than the robot can lift"):
        fea2.inverse(tgt, loads=fea2.loads(payload_kg=100.0), evaluate=False)


def test_lift_ratio_threshold(fea2, cbha):
    # fea-2: Psi P_max = 4.8e-6 m^3 * 55 kPa = 0.264 N m against m g L at the 120 mm tip
    m_lift = 4.8e-6 * 55e3 / (9.81 * 0.12)
    r, k = lift_ratio(fea2, fea2.loads(payload_kg=m_lift))
    assert k == 0 and r == pytest.approx(1.0, rel=1e-3)
    assert lift_ratio(fea2, fea2.default_loads()) == (0.0, -1)  # own weight not counted
    # just below / above the threshold
    _no_input_warning(
        fea2.forward, [0.0, 0.0], loads=fea2.loads(payload_kg=0.99 * LIFT_FACTOR * m_lift)
    )
    with pytest.warns(InputWarning):
        fea2.forward([0.0, 0.0], loads=fea2.loads(payload_kg=1.01 * LIFT_FACTOR * m_lift))
    # the payloads the robots are built for are far below it
    assert lift_ratio(cbha, cbha.loads(scenario="payload-200g"))[0] < 0.2
    _no_input_warning(cbha.forward, np.zeros(6), loads=cbha.loads(scenario="payload-200g"))
    # a point load is counted with its own lever arm; a load on the clamp with none
    pl = Loads(gravity=(0, 0, 0), point_loads=(PointLoad(0.06, force=(0, -100.0, 0)),))
    r2, _ = lift_ratio(fea2, pl)
    assert r2 == pytest.approx(100.0 * 0.06 / (4.8e-6 * 55e3), rel=1e-3)
    clamp = Loads(gravity=(0, 0, 0), point_loads=(PointLoad(0.0, force=(0, -1e3, 0)),))
    assert lift_ratio(fea2, clamp)[0] == 0.0


def test_collect_input_warnings_keeps_each_message_once_and_passes_others(fea2):
    with pytest.warns(RuntimeWarning, match="other"):
        with collect_input_warnings() as notes:
            fea2.forward([20, 45], loads=NO_G)
            fea2.forward([20, 45], loads=NO_G)
            warnings.warn("other", RuntimeWarning, stacklevel=1)
    assert len(notes) == 1 and "look like kPa" in notes[0]
    with collect_input_warnings(ignore=(PressureUnitsWarning,)) as notes:
        fea2.forward([20, 45], loads=NO_G)
    assert notes == []
