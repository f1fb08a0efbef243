"""Calibration from marker shapes: synthetic recovery, identifiability, bad input, output file.

The synthetic data are made here, directly with the rod solver (``solve_statics``) of a robot
whose parameters are perturbed by +-30 %, plus isotropic Gaussian marker noise of
``SIGMA = 0.35 mm`` *per axis* (the paper's OptiTrack accuracy read as a per-axis standard
deviation). The noise floor of the shape matching error (mean marker distance) is then the
mean of a Maxwell distribution, ``SIGMA * sqrt(8 / pi)`` (about 0.559 mm): what a perfect model
scores on such data.
"""

from __future__ import annotations

import math
import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

import softshape
from softshape import SoftshapeError
from softshape._status import CalibrationStatus
from softshape.calibration import (
    CalibrationWarning,
    Experiment,
    calibrate,
    calibrate_from_folder,
    dumps_toml,
    model_marker_positions,
    noise_floor_m,
    plot_calibration,
    robot_data,
    write_calibrated_robot,
    write_experiments,
)
from softshape.mechanics import solve_statics
from softshape.models.robot import robot_from_dict

SIGMA = 0.35e-3  # marker noise, standard deviation per axis [m]
FLOOR = SIGMA * math.sqrt(8.0 / math.pi)  # mean 3D distance of that noise [m]


def perturbed(
    name: str,
    *,
    e: float = 1.0,
    psi: tuple[float, ...] = (1.0, 1.0),
    gravity: bool = True,
    stiffening: bool | None = None,
):
    """The robot ``name`` with E scaled by ``e`` and the psi of section k by ``psi[k]``."""
    d = robot_data(softshape.load_robot(name))
    for s in d["section"]:
        s["youngs_modulus_pa"] *= e
        if stiffening is not None:
            s["pressure_stiffening"] = stiffening
    for c in d["chamber"]:
        c["psi_m3"] *= psi[c["section"] - 1]
    if not gravity:
        d["base"]["gravity_m_s2"] = [0.0, 0.0, 0.0]
    return robot_from_dict(d, source=f"{name} (perturbed for a test)")


def synthesize(true_robot, pressures, payloads, s_m, rng, sigma=SIGMA):
    """Experiments measured on ``true_robot`` by the rod model, with marker noise."""
    spec = true_robot.rod_spec()
    out = []
    for i, (p, m) in enumerate(zip(pressures, payloads, strict=True)):
        sol = solve_statics(spec, p, true_robot.loads(payload_kg=m), tol_m=1e-10)
        assert sol.success
        x = sol.at(s_m) + rng.normal(0.0, sigma, (len(s_m), 3))
        out.append(
            Experiment(
                id=f"run{i:02d}", pressures_pa=p, payload_kg=m, marker_s_m=s_m, marker_positions_m=x
            )
        )
    return out


def fea2_design(n, rng):
    p = rng.uniform(0.0, 55e3, (n, 2))
    pay = [(0.0, 0.02, 0.05, 0.1)[i % 4] for i in range(n)]
    return p, pay


def cbha_design(n, rng):
    p = np.zeros((n, 6))
    for i in range(n):  # one chamber per section, at 20 ... 100 % of 150 kPa
        p[i, rng.integers(0, 3)] = rng.uniform(0.2, 1.0) * 150e3
        p[i, 3 + rng.integers(0, 3)] = rng.uniform(0.2, 1.0) * 150e3
    pay = [(0.0, 0.2, 0.5)[i % 3] for i in range(n)]
    return p, pay


@pytest.fixture(scope="module")
def fea2_case():
    """fea-2 with E x1.3, psi_1 x0.7, psi_2 x1.3: 20 experiments, 8 markers, calibrated."""
    rng = np.random.default_rng(7)
    truth = perturbed("fea-2", e=1.3, psi=(0.7, 1.3))
    robot = softshape.load_robot("fea-2")
    s_m = np.linspace(robot.length_m / 8, robot.length_m, 8)
    p, pay = fea2_design(20, rng)
    exps = synthesize(truth, p, pay, s_m, rng)
    res = calibrate(
        robot, exps, params=("E", "psi"), per_section=("psi",), holdout=0.25, seed=3, noise_m=SIGMA
    )
    return robot, truth, exps, res


# ---------------------------------------------------------------------------------------------
# noise floor
# ---------------------------------------------------------------------------------------------
def test_noise_floor_is_the_mean_3d_gaussian_distance():
    rng = np.random.default_rng(0)
    d = np.linalg.norm(rng.normal(0.0, SIGMA, (400_000, 3)), axis=1)
    # Monte Carlo mean to 0.3 % (its standard error is ~0.07 %)
    assert noise_floor_m(SIGMA) == pytest.approx(d.mean(), rel=3e-3)
    assert noise_floor_m(SIGMA) == pytest.approx(FLOOR, rel=1e-15)


# ---------------------------------------------------------------------------------------------
# synthetic recovery
# ---------------------------------------------------------------------------------------------
def test_fea2_recovery_within_3_percent(fea2_case):
    robot, truth, _, res = fea2_case
    assert res.success, res.message
    assert res.status is CalibrationStatus.CONVERGED and res.status == 0
    assert res.params == ("E", "psi_1", "psi_2")
    true_vals = np.array(
        [truth.sections[0].youngs_modulus_pa, truth.chambers[0].psi_m3, truth.chambers[1].psi_m3]
    )
    rel = res.values / true_vals - 1.0
    assert np.all(np.abs(rel) < 0.03), rel
    # the reported standard errors are consistent with the actual errors
    assert np.all(np.abs(res.values - true_vals) < 4 * res.std_errors)
    assert np.all(res.std_errors / res.values < 0.0075)  # 3 % is beyond 4 standard errors
    assert np.all(res.identifiable)
    # the start was far off; the held-out SME comes down to the noise floor
    assert res.initial_holdout_sme_m > 10 * FLOOR
    assert res.holdout_sme_m < 1.2 * FLOOR
    assert res.train_sme_m < 1.2 * FLOOR
    assert np.count_nonzero(res.holdout_mask) == 5
    np.testing.assert_allclose(res.initial_values, [4e5, 4.8e-6, 4.8e-6])
    np.testing.assert_allclose(res.scales, res.values / res.initial_values, rtol=1e-12)
    assert robot.sections[0].youngs_modulus_pa == 4e5  # the input robot is untouched


def test_cbha_recovery_within_3_percent():
    rng = np.random.default_rng(11)
    truth = perturbed("cbha", e=0.7, psi=(1.3, 0.7))
    robot = softshape.load_robot("cbha")
    s_m = np.linspace(robot.length_m / 8, robot.length_m, 8)
    p, pay = cbha_design(20, rng)
    exps = synthesize(truth, p, pay, s_m, rng)
    res = calibrate(
        robot, exps, params="E,psi", per_section=["psi"], holdout=0.25, seed=1, noise_m=SIGMA
    )
    assert res.success, res.message
    true_vals = np.array(
        [truth.sections[0].youngs_modulus_pa, truth.chambers[0].psi_m3, truth.chambers[3].psi_m3]
    )
    assert res.params == ("E", "psi_1", "psi_2")
    rel = res.values / true_vals - 1.0
    assert np.all(np.abs(rel) < 0.03), rel
    assert np.all(np.abs(res.values - true_vals) < 4 * res.std_errors)
    assert np.all(res.identifiable)
    assert res.holdout_sme_m < 1.2 * FLOOR
    assert res.initial_holdout_sme_m > 10 * FLOOR
    # every chamber of a section got the section's factor
    cal = res.robot
    for j, c in enumerate(cal.chambers):
        np.testing.assert_allclose(
            c.psi_m3, robot.chambers[j].psi_m3 * res.scales[1 + c.section], rtol=1e-12
        )


def test_per_section_E_and_psi_errors_match_their_standard_errors():
    """fea-2 with all four of E_1, E_2, psi_1, psi_2: the distal section's E and psi are
    strongly correlated (its loads are small); whatever their precision, the errors must
    stay within the reported standard errors."""
    rng = np.random.default_rng(5)
    d = robot_data(softshape.load_robot("fea-2"))
    for k, (fe, fp) in enumerate(((1.25, 0.75), (0.8, 1.2))):
        d["section"][k]["youngs_modulus_pa"] *= fe
        d["chamber"][k]["psi_m3"] *= fp
    truth = robot_from_dict(d)
    robot = softshape.load_robot("fea-2")
    s_m = np.linspace(robot.length_m / 8, robot.length_m, 8)
    p, pay = fea2_design(16, rng)
    res = calibrate(
        robot, synthesize(truth, p, pay, s_m, rng), params="E,psi", holdout=0.25, noise_m=SIGMA
    )
    assert res.params == ("E_1", "E_2", "psi_1", "psi_2")
    true_vals = np.array(
        [
            truth.sections[0].youngs_modulus_pa,
            truth.sections[1].youngs_modulus_pa,
            truth.chambers[0].psi_m3,
            truth.chambers[1].psi_m3,
        ]
    )
    assert np.all(np.abs(res.values - true_vals) < 4 * res.std_errors)
    assert abs(res.correlation[1, 3]) > 0.9  # E_2 and psi_2
    assert res.holdout_sme_m < 1.2 * FLOOR


def test_missing_parameter_is_reported_as_a_misfit(fea2_case):
    """Fitting psi alone while E is 30 % off cannot explain the data: with the marker noise
    given, the residuals exceed it and the message says so (the standard errors would
    otherwise look confident)."""
    robot, _, exps, res = fea2_case
    assert "MISFIT" not in res.message
    assert res.residual_noise_m == pytest.approx(SIGMA, rel=0.1)
    with pytest.warns(CalibrationWarning, match="MODEL MISFIT"):
        bad = calibrate(robot, exps, params="psi", holdout=0.25, seed=3, noise_m=SIGMA)
    assert bad.residual_noise_m > 1.25 * SIGMA
    assert bad.holdout_sme_m > 1.2 * FLOOR


def test_calibrated_robot_reproduces_the_fitted_residuals(fea2_case):
    _, _, exps, res = fea2_case
    for i in (0, 7, 13):
        e = exps[i]
        d = np.linalg.norm(model_marker_positions(res.robot, e) - e.marker_positions_m, axis=1)
        assert d.mean() == pytest.approx(res.per_experiment_residual_m[i], rel=1e-6, abs=1e-9)
        d0 = np.linalg.norm(
            model_marker_positions(res.initial_robot, e) - e.marker_positions_m, axis=1
        )
        assert d0.mean() == pytest.approx(res.initial_per_experiment_residual_m[i], rel=1e-6)
    hold = res.holdout_mask
    per = res.per_experiment_residual_m
    n_vis = np.array([e.n_visible for e in exps])
    # pooled mean over markers (every experiment has all its markers here)
    assert res.holdout_sme_m == pytest.approx(
        np.sum(per[hold] * n_vis[hold]) / n_vis[hold].sum(), rel=1e-12
    )
    assert res.train_sme_m == pytest.approx(
        np.sum(per[~hold] * n_vis[~hold]) / n_vis[~hold].sum(), rel=1e-12
    )


def test_holdout_split_is_seeded(fea2_case):
    robot, _, exps, _ = fea2_case
    sub = exps[:8]
    a = calibrate(robot, sub, params="psi", per_section=False, holdout=0.25, seed=4)
    b = calibrate(robot, sub, params="psi", per_section=False, holdout=0.25, seed=4)
    c = calibrate(robot, sub, params="psi", per_section=False, holdout=0.25, seed=5)
    np.testing.assert_array_equal(a.holdout_mask, b.holdout_mask)
    assert a.values[0] == b.values[0]
    assert np.count_nonzero(a.holdout_mask) == 2
    assert not np.array_equal(a.holdout_mask, c.holdout_mask)
    n = calibrate(robot, sub, params="psi", per_section=False, holdout=0.0)
    assert not np.any(n.holdout_mask) and math.isnan(n.holdout_sme_m)


# ---------------------------------------------------------------------------------------------
# identifiability
# ---------------------------------------------------------------------------------------------
def test_single_pressure_level_without_gravity_gives_only_the_ratio():
    """fea-1 without weight and stiffening, all experiments at 30 kPa: the shape is an arc of
    curvature psi P / (E I), so only psi / E is determined."""
    truth = perturbed("fea-1", e=1.2, psi=(0.9,), gravity=False, stiffening=False)
    robot = perturbed("fea-1", gravity=False, stiffening=False)
    rng = np.random.default_rng(2)
    s_m = np.linspace(0.02, robot.length_m, 5)
    exps = synthesize(truth, [[30e3]] * 8, [0.0] * 8, s_m, rng)
    with pytest.warns(CalibrationWarning, match="NOT IDENTIFIABLE"):
        res = calibrate(robot, exps, params=("E", "psi"), noise_m=SIGMA)
    assert res.params == ("E", "psi")
    assert not np.any(res.identifiable)
    assert np.all(np.isinf(res.std_errors))
    assert "ratio E/psi" in res.message
    assert res.condition_number > 1e5
    # the ratio itself is recovered, and the shapes fit
    ratio = (res.values[1] / res.values[0]) / (
        truth.chambers[0].psi_m3 / truth.sections[0].youngs_modulus_pa
    )
    assert ratio == pytest.approx(1.0, abs=0.01)
    assert res.holdout_sme_m < 1.2 * FLOOR
    # the written file says so too
    table = res.robot.calibration["parameters"]
    assert table["E"]["identifiable"] is False and math.isinf(table["E"]["std_error"])


def test_single_pressure_level_with_gravity_is_flagged_by_its_uncertainty():
    """With its weight the finger separates E from psi in principle, but at one pressure level
    far too weakly: reported as not identifiable (large standard errors), not as numbers."""
    truth = perturbed("fea-1", e=1.2, psi=(0.9,))
    robot = softshape.load_robot("fea-1")
    rng = np.random.default_rng(3)
    s_m = np.linspace(0.02, robot.length_m, 5)
    exps = synthesize(truth, [[30e3]] * 8, [0.0] * 8, s_m, rng)
    with pytest.warns(CalibrationWarning):
        res = calibrate(robot, exps, params=("E", "psi"), noise_m=SIGMA)
    assert not np.any(res.identifiable)
    assert np.all(res.std_errors / res.values > 0.1)
    assert abs(res.correlation[0, 1]) > 0.999
    assert "relative standard error" in res.message


def test_chamber_never_pressurised_is_not_identifiable():
    """fea-2 with only chamber 1 ever pressurised: psi_2 has no effect at all."""
    truth = perturbed("fea-2", e=1.0, psi=(0.8, 1.2))
    robot = softshape.load_robot("fea-2")
    rng = np.random.default_rng(4)
    s_m = np.linspace(0.015, robot.length_m, 8)
    p = np.column_stack([np.linspace(5e3, 55e3, 10), np.zeros(10)])
    exps = synthesize(truth, p, [0.0] * 10, s_m, rng)
    with pytest.warns(CalibrationWarning, match="psi_2 has no effect"):
        res = calibrate(robot, exps, params="psi", noise_m=SIGMA, holdout=0.2)
    assert res.params == ("psi_1", "psi_2")
    assert list(res.identifiable) == [True, False]
    assert math.isinf(res.std_errors[1]) and math.isfinite(res.std_errors[0])
    assert res.values[0] == pytest.approx(truth.chambers[0].psi_m3, rel=0.03)
    assert res.scales[1] == 1.0  # untouched: no information
    assert res.success and res.status is CalibrationStatus.CONVERGED


def test_status_codes_of_the_optimiser_outcomes():
    """scipy's codes (-1 error, 0 budget, 1-4 converged) and the outcomes without a fit."""
    from softshape.calibration.fit import _Fit, _status

    def fit(n_active, ls_status):
        return _Fit(np.zeros(1), n_active, ls_status, "", 0, 0)

    assert [_status(fit(1, k), []) for k in (1, 2, 3, 4)] == [CalibrationStatus.CONVERGED] * 4
    assert _status(fit(1, 0), []) is CalibrationStatus.EVALUATION_LIMIT
    assert _status(fit(1, -1), []) is CalibrationStatus.OPTIMIZER_FAILED
    assert _status(fit(0, 0), []) is CalibrationStatus.NO_EFFECT
    assert _status(fit(1, 1), [3]) is CalibrationStatus.ROD_SOLVE_FAILED


def test_evaluation_budget_spent_is_not_success(fea2_case):
    robot, _, exps, _ = fea2_case
    with warnings.catch_warnings():  # two parameters from one step: not identifiable
        warnings.simplefilter("ignore", CalibrationWarning)
        res = calibrate(robot, exps[:6], params="E,psi", per_section=False, holdout=0.0, max_nfev=1)
    assert res.status is CalibrationStatus.EVALUATION_LIMIT and not res.success
    assert res.nfev == 1 and "optimiser: " in res.message


# ---------------------------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------------------------
def test_occluded_markers_are_skipped_exactly(fea2_case):
    robot, _, exps, _ = fea2_case
    sub = exps[:10]
    hidden = {1: [2], 4: [0, 7], 6: [5]}
    occluded, removed = [], []
    for i, e in enumerate(sub):
        x = np.array(e.marker_positions_m)
        keep = np.ones(e.n_markers, dtype=bool)
        keep[hidden.get(i, [])] = False
        x[~keep] = np.nan
        occluded.append(
            Experiment(
                id=e.id,
                pressures_pa=e.pressures_pa,
                payload_kg=e.payload_kg,
                marker_s_m=e.marker_s_m,
                marker_positions_m=x,
            )
        )
        removed.append(
            Experiment(
                id=e.id,
                pressures_pa=e.pressures_pa,
                payload_kg=e.payload_kg,
                marker_s_m=e.marker_s_m[keep],
                marker_positions_m=e.marker_positions_m[keep],
            )
        )
    with pytest.warns(CalibrationWarning, match="4 occluded marker"):
        a = calibrate(robot, occluded, params="E,psi", per_section=("psi",), holdout=0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b = calibrate(robot, removed, params="E,psi", per_section=("psi",), holdout=0.2)
    assert a.n_occluded == 4 and b.n_occluded == 0
    assert a.n_markers_used == b.n_markers_used
    np.testing.assert_allclose(a.values, b.values, rtol=1e-10)
    np.testing.assert_allclose(a.per_experiment_residual_m, b.per_experiment_residual_m, rtol=1e-9)
    assert a.robot.calibration["n_occluded"] == 4


def test_pressures_outside_bounds(fea2_case):
    robot, _, exps, _ = fea2_case
    bad = Experiment(
        id="too-high",
        pressures_pa=[70e3, 10e3],
        marker_s_m=exps[0].marker_s_m,
        marker_positions_m=exps[0].marker_positions_m,
    )
    data = [*exps[:9], bad]
    with pytest.raises(SoftshapeError, match=r"experiment 'too-high'.*70\.000 kPa.*P1"):
        calibrate(robot, data, params="psi")
    with pytest.warns(CalibrationWarning, match="too-high"):
        res = calibrate(robot, data, params="psi", skip_invalid=True)
    assert "too-high" not in res.experiment_ids and len(res.experiment_ids) == 9
    assert len(res.rejected) == 1 and "too-high" in res.rejected[0]
    assert res.robot.calibration["rejected"] == list(res.rejected)


def test_all_markers_occluded_is_rejected(fea2_case):
    robot, _, exps, _ = fea2_case
    blind = Experiment(
        id="blind",
        pressures_pa=[1e3, 1e3],
        marker_s_m=[0.05, 0.1],
        marker_positions_m=np.full((2, 3), np.nan),
    )
    with pytest.raises(SoftshapeError, match=r"'blind'.*no visible marker"):
        calibrate(robot, [*exps[:5], blind], params="psi")


def test_marker_beyond_the_tip_is_rejected(fea2_case):
    robot, _, exps, _ = fea2_case
    e = Experiment(
        id="long",
        pressures_pa=[1e3, 1e3],
        marker_s_m=[0.05, 0.13],
        marker_positions_m=np.zeros((2, 3)),
    )
    with pytest.raises(SoftshapeError, match=r"'long'.*beyond the tip.*120 mm"):
        calibrate(robot, [*exps[:5], e], params="psi")


def test_fewer_experiments_than_parameters(fea2_case):
    robot, _, exps, _ = fea2_case
    with pytest.raises(SoftshapeError, match=r"3 training experiment\(s\) for 4 parameter"):
        calibrate(robot, exps[:4], params="E,psi", holdout=0.25)
    with pytest.raises(SoftshapeError, match="no valid experiment"):
        calibrate(robot, [], params="psi")
    one = Experiment(
        id="one", pressures_pa=[1e3, 1e3], marker_s_m=[0.1], marker_positions_m=[[0.1, 0.0, 0.0]]
    )
    with pytest.raises(SoftshapeError, match=r"1 training experiment\(s\) for 2 parameter"):
        calibrate(robot, [one], params="E,psi", per_section=False, holdout=0.0)


def test_bad_arguments(fea2_case):
    robot, _, exps, _ = fea2_case
    with pytest.raises(SoftshapeError, match="unknown parameter 'G'"):
        calibrate(robot, exps, params="E,G")
    with pytest.raises(SoftshapeError, match="holdout"):
        calibrate(robot, exps, params="E", holdout=1.0)
    with pytest.raises(SoftshapeError, match="bounds"):
        calibrate(robot, exps, params="E", bounds=(1.5, 3.0))
    with pytest.raises(SoftshapeError, match=r"bounds = \(0\.5,\): expected \(low, high\)"):
        calibrate(robot, exps, params="E", bounds=(0.5,))
    with pytest.raises(SoftshapeError, match=r"max_nfev = 2\.5: expected an integer >= 1"):
        calibrate(robot, exps, params="E", max_nfev=2.5)
    with pytest.raises(SoftshapeError, match="given twice"):
        calibrate(robot, exps, params=("psi", "psi_chamber"))
    with pytest.raises(SoftshapeError, match="per_section: unknown"):
        calibrate(robot, exps, params="E", per_section=("X",))
    with pytest.raises(SoftshapeError, match="appears more than once"):
        calibrate(robot, [exps[0], exps[0]], params="E")
    d = robot_data(robot)
    for s in d["section"]:
        s["linear_density_kg_m"] = 0.0
    with pytest.raises(SoftshapeError, match="weightless"):
        calibrate(robot_from_dict(d), exps, params="mu")


def test_experiment_validation():
    with pytest.raises(SoftshapeError, match=r"experiment 'a'.*shape \(2, 2\).*\(2, 3\)"):
        Experiment(
            id="a", pressures_pa=[0.0], marker_s_m=[0.1, 0.2], marker_positions_m=np.zeros((2, 2))
        )
    with pytest.raises(SoftshapeError, match="negative"):
        Experiment(
            id="a", pressures_pa=[0.0], marker_s_m=[-0.1], marker_positions_m=np.zeros((1, 3))
        )
    with pytest.raises(SoftshapeError, match="payload_kg"):
        Experiment(
            id="a",
            pressures_pa=[0.0],
            marker_s_m=[0.1],
            marker_positions_m=np.zeros((1, 3)),
            payload_kg=-1.0,
        )
    e = Experiment(
        id=3,
        pressures_pa=[0.0],
        marker_s_m=[0.1, 0.2],
        marker_positions_m=[[1.0, np.nan, 0.0], [1.0, 2.0, 3.0]],
    )
    assert e.id == "3" and e.n_visible == 1 and e.marker_names == ("M1", "M2")
    assert np.all(np.isnan(e.marker_positions_m[0]))  # a partly blank marker is occluded
    assert not e.marker_positions_m.flags.writeable


# ---------------------------------------------------------------------------------------------
# output robot file
# ---------------------------------------------------------------------------------------------
def test_written_robot_loads_back_with_the_fitted_values(fea2_case, tmp_path):
    robot, _, _, res = fea2_case
    path = write_calibrated_robot(res, tmp_path / "out" / "fea-2-calibrated.toml")
    back = softshape.load_robot(path)
    for k in range(2):
        assert back.sections[k].youngs_modulus_pa == res.value("E")
        assert back.chambers[k].psi_m3 == res.value(f"psi_{k + 1}")
        # untouched quantities
        assert back.sections[k].second_moment_m4 == robot.sections[k].second_moment_m4
        assert back.sections[k].linear_density_kg_m == robot.sections[k].linear_density_kg_m
        assert back.chambers[k].max_pressure_pa == robot.chambers[k].max_pressure_pa
    assert back.name == robot.name and back.is_planar
    cal = back.calibration
    assert cal["n_experiments"] == 20 and cal["n_holdout"] == 5
    assert cal["n_markers"] == 160 and cal["n_markers_used"] == 15 * 8
    assert cal["softshape_version"] == softshape.__version__
    assert cal["holdout_sme_m"] == res.holdout_sme_m and cal["train_sme_m"] == res.train_sme_m
    for name, v, se in zip(res.params, res.values, res.std_errors, strict=True):
        assert cal["parameters"][name]["value"] == v
        assert cal["parameters"][name]["std_error"] == se
        assert cal["parameters"][name]["identifiable"] is True
    assert cal["date"][:4].isdigit()
    # the same robot as the result's
    ra, rb = back.rod_spec(), res.robot.rod_spec()
    for sa, sb in zip(ra.sections, rb.sections, strict=True):
        assert sa == sb
    # written text is plain TOML
    assert tomllib.loads(path.read_text())["calibration"]["seed"] == 3


def test_radius_and_area_files_are_rewritten_consistently(tmp_path):
    """A robot given by radius/density and chamber geometry: calibrating I, mu and psi
    replaces those keys by explicit values that keep every other quantity."""
    text = (Path(__file__).resolve().parents[1] / "data" / "robots" / "tube.toml").read_text()
    src = tmp_path / "tube.toml"
    src.write_text(text)
    robot = softshape.load_robot(src)
    d = robot_data(robot)
    assert "radius_m" in d["section"][0]  # re-read from the file, not rebuilt
    truth_d = robot_data(robot)
    truth_d["section"][0]["radius_m"] *= 1.05
    truth_d["section"][0]["density_kg_m3"] /= 1.05**2  # same mu
    truth = robot_from_dict(truth_d)
    rng = np.random.default_rng(8)
    s_m = np.linspace(0.02, 0.1, 5)
    p = rng.uniform(0, 60e3, (8, 1))
    exps = synthesize(truth, p, [0.0, 0.01] * 4, s_m, rng, sigma=1e-5)
    res = calibrate(robot, exps, params="I,mu,psi", holdout=0.0)
    out = write_calibrated_robot(res, tmp_path / "tube-cal.toml")
    back = softshape.load_robot(out)
    sec = back.sections[0]
    i0 = robot.sections[0].second_moment_m4[0]
    assert sec.second_moment_m4[0] == pytest.approx(i0 * res.scales[0], rel=1e-12)
    assert sec.linear_density_kg_m == pytest.approx(
        robot.sections[0].linear_density_kg_m * res.scales[1], rel=1e-12
    )
    assert back.chambers[0].psi_m3 == pytest.approx(6e-8 * res.scales[2], rel=1e-12)
    # the truth's second moment is (1.05)^4 times the file's
    assert res.scales[0] == pytest.approx(1.05**4, rel=0.02)
    data = tomllib.loads(out.read_text())
    assert "radius_m" not in data["section"][0] and "area_m2" not in data["chamber"][0]


def test_dumps_toml_round_trip():
    data = {
        "name": 'a "quoted" name\twith tab and ü',
        "n": 3,
        "x": 0.1,
        "flags": [True, False],
        "nan": float("nan"),
        "inf": float("-inf"),
        "empty": {},
        "nested": {"deep": {"v": [1.5, 2.5], "s": "x"}, "k": 1},
        "items": [{"a": 1}, {"a": 2, "sub": {"b": "c"}}],
        "weird key": np.float64(2.0),
    }
    back = tomllib.loads(dumps_toml(data, header="line one\nline two"))
    assert math.isnan(back.pop("nan"))
    expect = dict(data)
    expect.pop("nan")
    assert back == expect


# ---------------------------------------------------------------------------------------------
# end to end from a folder, report figure
# ---------------------------------------------------------------------------------------------
def test_calibrate_from_folder_and_report(fea2_case, tmp_path):
    _, _, exps, _ = fea2_case
    data = list(exps[:12])
    x = np.array(data[2].marker_positions_m)
    x[3] = np.nan
    data[2] = Experiment(
        id=data[2].id,
        pressures_pa=data[2].pressures_pa,
        payload_kg=data[2].payload_kg,
        marker_s_m=data[2].marker_s_m,
        marker_positions_m=x,
    )
    data.append(
        Experiment(
            id="over",
            pressures_pa=[80e3, 0.0],
            marker_s_m=data[0].marker_s_m,
            marker_positions_m=data[0].marker_positions_m,
        )
    )
    folder = write_experiments(tmp_path / "runs", data)
    with pytest.warns(CalibrationWarning):
        res = calibrate_from_folder(
            "fea-2",
            folder,
            params="E,psi",
            holdout=0.25,
            seed=0,
            per_section=("psi",),
            noise_m=SIGMA,
        )
    assert res.success
    assert len(res.experiment_ids) == 12 and res.n_occluded == 1
    assert len(res.rejected) == 1 and "'over'" in res.rejected[0]
    assert res.robot.calibration["data"] == str(folder)
    assert res.holdout_sme_m < 1.3 * FLOOR
    out = write_calibrated_robot(res, tmp_path / "cal.toml")
    assert softshape.load_robot(out).calibration["n_experiments"] == 12
    fig = plot_calibration(res, tmp_path / "report.png", max_shapes=5)
    assert (tmp_path / "report.png").stat().st_size > 10_000
    assert len(fig.axes) == 2
    bars = [p for p in fig.axes[1].patches]
    assert len(bars) == 2 * 12  # before and after, per experiment
    heights = np.array([b.get_height() for b in bars[12:]])
    np.testing.assert_allclose(heights, res.per_experiment_residual_m * 1e3)


def test_report_3d(tmp_path):
    rng = np.random.default_rng(9)
    truth = perturbed("cbha", e=1.1, psi=(0.9, 1.1))
    robot = softshape.load_robot("cbha")
    s_m = np.linspace(0.05, robot.length_m, 4)
    p, pay = cbha_design(6, rng)
    res = calibrate(
        robot, synthesize(truth, p, pay, s_m, rng), params="psi", per_section=False, holdout=0.0
    )
    fig = plot_calibration(res, tmp_path / "r.pdf", reconstruct=False)
    assert fig.axes[0].name == "3d"
    assert (tmp_path / "r.pdf").stat().st_size > 1000


def test_import_is_light():
    code = (
        "import sys, softshape.calibration; "
        "print(any(m in sys.modules for m in ('matplotlib', 'scipy.optimize', 'numba')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
