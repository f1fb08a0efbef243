"""Sweep specifications: grid syntax, random designs, chunking, bad input."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from softshape import load_robot
from softshape.robots.robot import RobotFileError
from softshape.sweeps.spec import (
    RANDOM_BLOCK,
    SweepSpec,
    SweepSpecError,
    grid_spec,
    parse_cli_options,
    parse_grid,
    parse_models,
    parse_payloads,
    parse_ranges,
    random_spec,
)

CBHA = ("P1", "P2", "P3", "P4", "P5", "P6")


# ---------------------------------------------------------------------------------------------
# grid syntax
# ---------------------------------------------------------------------------------------------
def test_grid_names_case_insensitive_and_inclusive_linspace():
    axes = parse_grid("p1=0:150kPa:16,P4=0:150kPa:16", CBHA)
    assert [a.chamber for a in axes] == [0, 3]
    for a in axes:
        assert len(a.values_pa) == 16
        assert a.values_pa[0] == 0.0
        assert a.values_pa[-1] == 150e3
        np.testing.assert_array_equal(a.values_pa, np.linspace(0.0, 150e3, 16))


def test_grid_index_units_and_fixed_values():
    axes = parse_grid("2=10kPa:0.05MPa:5, p3 = 20000Pa:30000Pa:3 ,6=75kPa", CBHA)
    assert [a.chamber for a in axes] == [1, 2, 5]
    np.testing.assert_array_equal(axes[0].values_pa, np.linspace(10e3, 50e3, 5))
    np.testing.assert_array_equal(axes[1].values_pa, [20000.0, 25000.0, 30000.0])
    assert axes[2].values_pa == (75e3,)


@pytest.mark.parametrize("grid", ["p1=0:150:4", "p1=20:150:4", "p1=50", "p1=0:150:4,p2=0:1kPa:2"])
def test_unitless_grid_value_is_refused_with_a_unit_hint(grid):
    # every other option speaks kPa: a bare number must not silently be read as Pa
    with pytest.raises(SweepSpecError) as info:
        parse_grid(grid, CBHA)
    msg = str(info.value)
    assert "has no unit" in msg and "kPa" in msg and "Pa" in msg, msg


def test_unitless_zero_and_start_taking_the_unit_of_stop_are_accepted():
    (a, b) = parse_grid("p1=0:150kPa:4,p2=0", CBHA)
    np.testing.assert_array_equal(a.values_pa, np.linspace(0.0, 150e3, 4))
    assert b.values_pa == (0.0,)
    (r,) = parse_ranges("p1=0:100kPa", CBHA)
    assert (r.low_pa, r.high_pa) == (0.0, 100e3)
    with pytest.raises(SweepSpecError, match="has no unit"):
        parse_ranges("p1=0:100", CBHA)


def test_unit_of_stop_applies_to_start_unless_start_has_its_own():
    (a,) = parse_grid("p1=10:20kPa:2", CBHA)
    assert a.values_pa == (10e3, 20e3)
    (b,) = parse_grid("p1=500Pa:20kPa:2", CBHA)
    assert b.values_pa == (500.0, 20e3)
    (c,) = parse_grid("p1=0.01mpa:0.02MPA:2", CBHA)  # units case-insensitive
    assert c.values_pa == (10e3, 20e3)


def test_custom_chamber_names_are_matched():
    axes = parse_grid("LEFT=0:1kPa:2,right=5Pa", ("left", "Right"))
    assert [a.chamber for a in axes] == [0, 1]


@pytest.mark.parametrize(
    ("grid", "fragment"),
    [
        ("", "empty item"),
        ("p1=0:150kPa:16,", "empty item"),
        ("p1", "expected CHAMBER=START:STOP:COUNT"),
        ("p1=0:150kPa:16=3", "expected CHAMBER=START:STOP:COUNT"),
        ("p9=0:150kPa:4", "unknown chamber 'p9'"),
        ("x=0:150kPa:4", "unknown chamber 'x'"),
        ("7=0:150kPa:4", "chamber index 7 out of range"),
        ("0=0:150kPa:4", "chamber index 0 out of range"),
        ("p1=0:150psi:4", "unknown pressure unit 'psi'"),
        ("p1=a:150kPa:4", "is not a pressure"),
        ("p1=0:150kPa:0", "count '0' is not a positive integer"),
        ("p1=0:150kPa:2.5", "count '2.5' is not a positive integer"),
        ("p1=0:150kPa:1", "count 1 with start != stop"),
        ("p1=0:150kPa", "missing count"),
        ("p1=100kPa:50kPa:3", "stop 50 kPa is below start 100 kPa"),
        ("p1=0:1:2:3", "expected START:STOP:COUNT"),
        ("p1=0:100kPa:3,P1=0:100kPa:2", "chamber P1 already given"),
        ("p1=0:100kPa:3,1=5kPa", "chamber P1 already given"),
        ("p1=nan:1kPa:2", "is not a pressure"),
        ("p1=1e999kPa:1e999kPa:2", "not finite"),
    ],
)
def test_malformed_grids(grid, fragment):
    with pytest.raises(SweepSpecError, match=None) as info:
        parse_grid(grid, CBHA)
    assert fragment in str(info.value), str(info.value)


def test_out_of_bounds_pressure_names_chamber_value_and_range():
    with pytest.raises(SweepSpecError) as info:
        grid_spec("cbha", "p1=0:150kPa:4,p4=0:200kPa:5")
    msg = str(info.value)
    assert "P4" in msg and "200 kPa" in msg and "[0, 150] kPa" in msg
    with pytest.raises(SweepSpecError, match=r"-5 kPa for chamber P1.*\[0, 55\] kPa"):
        grid_spec("fea-1", "p1=-5kPa")


# ---------------------------------------------------------------------------------------------
# grid samples and chunks
# ---------------------------------------------------------------------------------------------
def test_grid_samples_follow_documented_order_and_unspecified_chambers_are_zero():
    spec = grid_spec(
        "cbha", "p4=0:150kPa:3,p1=0:100kPa:2,p6=40kPa", payloads_kg="0,0.1,0.2", chunk_size=5
    )
    assert spec.grid_shape == (3, 2, 1)
    assert spec.n_samples == 3 * 2 * 3
    P, m = spec.samples(0, spec.n_samples)
    expected = list(
        itertools.product(np.linspace(0, 150e3, 3), [0.0, 100e3], [40e3], [0.0, 0.1, 0.2])
    )
    got = [(p[3], p[0], p[5], mm) for p, mm in zip(P, m, strict=True)]
    assert got == expected
    np.testing.assert_array_equal(P[:, [1, 2, 4]], 0.0)


def test_chunks_cover_samples_once_with_stable_ids():
    spec = grid_spec("fea-2", "p1=0:55kPa:7,p2=0:55kPa:3", payloads_kg="0,0.05", chunk_size=8)
    n = spec.n_samples
    assert n == 42
    assert spec.n_chunks == 6
    chunks = list(spec.chunks())
    assert [c.chunk_id for c in chunks] == list(range(6))
    assert [c.n_samples for c in chunks] == [8, 8, 8, 8, 8, 2]
    P, m = spec.samples(0, n)
    np.testing.assert_array_equal(np.concatenate([c.pressures_pa for c in chunks]), P)
    np.testing.assert_array_equal(np.concatenate([c.payload_kg for c in chunks]), m)
    np.testing.assert_array_equal(np.concatenate([c.sample_index for c in chunks]), np.arange(n))
    # a chunk rebuilt later (another process) is the same
    again = spec.chunk(3)
    np.testing.assert_array_equal(again.pressures_pa, chunks[3].pressures_pa)
    assert not again.pressures_pa.flags.writeable
    with pytest.raises(SweepSpecError, match="chunk_id = 6"):
        spec.chunk(6)


# ---------------------------------------------------------------------------------------------
# random designs
# ---------------------------------------------------------------------------------------------
def test_random_design_within_bounds_reproducible_and_chunking_independent():
    a = random_spec("cbha", 3000, seed=7, chunk_size=97)
    b = random_spec("cbha", 3000, seed=7, chunk_size=1000)
    Pa = np.concatenate([c.pressures_pa for c in a.chunks()])
    Pb = np.concatenate([c.pressures_pa for c in b.chunks()])
    np.testing.assert_array_equal(Pa, Pb)
    assert Pa.shape == (3000, 6)
    assert np.all(Pa >= 0.0) and np.all(Pa < 150e3)
    # chunks computed in any order give the same samples
    rev = {c: a.chunk(c).pressures_pa for c in reversed(range(a.n_chunks))}
    np.testing.assert_array_equal(np.concatenate([rev[c] for c in range(a.n_chunks)]), Pa)
    # a different seed differs
    c = random_spec("cbha", 3000, seed=8)
    assert not np.any(np.all(c.samples(0, 3000)[0] == Pa, axis=1))


def test_random_design_is_uniform_and_blocks_independent():
    n = 4 * RANDOM_BLOCK
    spec = random_spec("fea-2", n, seed=1)
    P, _ = spec.samples(0, n)
    u = P / 55e3
    # mean and variance of U(0, 1): 1/2 and 1/12; 6-sigma bounds on the sample means
    se_mean = np.sqrt(1 / 12 / n)
    assert np.all(np.abs(u.mean(axis=0) - 0.5) < 6 * se_mean)
    assert np.all(np.abs((u**2).mean(axis=0) - 1 / 3) < 6 * np.sqrt(4 / 45 / n))
    # neighbouring blocks are not copies of each other, and the two chambers are not equal
    assert not np.allclose(P[:RANDOM_BLOCK], P[RANDOM_BLOCK : 2 * RANDOM_BLOCK])
    assert abs(np.corrcoef(P[:, 0], P[:, 1])[0, 1]) < 6 / np.sqrt(n)
    # a window straddling a block boundary is the same slice of the whole design
    lo, hi = RANDOM_BLOCK - 5, RANDOM_BLOCK + 17
    np.testing.assert_array_equal(spec.samples(lo, hi)[0], P[lo:hi])


def test_random_ranges_and_payloads():
    spec = random_spec("cbha", 500, seed=3, ranges="p2=10kPa:20kPa,p5=30kPa", payloads_kg="0,0.2")
    P, m = spec.samples(0, spec.n_samples)
    assert spec.n_samples == 1000
    assert np.all((P[:, 1] >= 10e3) & (P[:, 1] < 20e3))
    np.testing.assert_array_equal(P[:, 4], 30e3)
    np.testing.assert_array_equal(P[:, [0, 2, 3, 5]], 0.0)
    # each pressure vector at every payload (payload fastest)
    np.testing.assert_array_equal(P[0::2], P[1::2])
    np.testing.assert_array_equal(m, np.tile([0.0, 0.2], 500))
    with pytest.raises(SweepSpecError, match="without a count"):
        random_spec("cbha", 10, ranges="p1=0:10kPa:3")
    with pytest.raises(SweepSpecError, match=r"160 kPa for chamber P1.*\[0, 150\] kPa"):
        random_spec("cbha", 10, ranges="p1=0:160kPa")


def test_random_bad_counts_and_seeds():
    with pytest.raises(SweepSpecError, match="random = 0"):
        random_spec("fea-1", 0)
    with pytest.raises(SweepSpecError, match="seed = -1"):
        random_spec("fea-1", 10, seed=-1)


# ---------------------------------------------------------------------------------------------
# payloads, models, CLI helper, robots
# ---------------------------------------------------------------------------------------------
def test_payloads_and_models():
    assert parse_payloads("0,0.1, 0.2") == (0.0, 0.1, 0.2)
    assert parse_payloads(None) == (0.0,)
    for bad, frag in (
        ("0,,1", "comma-separated"),
        ("0,-0.1", "finite mass >= 0"),
        ("0,abc", "'abc' is not a mass"),
        ("0.1,0.1", "repeated"),
        ("inf", "finite mass"),
    ):
        with pytest.raises(SweepSpecError, match=frag):
            parse_payloads(bad)
    assert parse_models("rod, PH-EB") == ("rod", "ph-eb")
    with pytest.raises(SweepSpecError, match="unknown model 'fem'"):
        parse_models("rod,fem", known=("rod", "ph-eb"))
    with pytest.raises(SweepSpecError, match="repeated"):
        parse_models("rod,rod")


def test_parse_cli_options():
    g = parse_cli_options(
        "cbha", grid="p1=0:150kPa:16,p4=0:150kPa:16", payload_kg="0,0.1,0.2", models="rod,ph-eb"
    )
    assert g.design == "grid" and g.n_samples == 16 * 16 * 3
    assert g.models == ("rod", "ph-eb")
    r = parse_cli_options("cbha", random=100, seed=5)
    assert r.design == "random" and r.n_samples == 100 and r.seed == 5 and not r.ranges
    rr = parse_cli_options("cbha", grid="p1=0:150kPa", random=100)
    assert [x.chamber for x in rr.ranges] == [0]
    with pytest.raises(SweepSpecError, match="no design"):
        parse_cli_options("cbha")
    with pytest.raises(SweepSpecError, match="unknown model 'fem'"):
        parse_cli_options("cbha", grid="p1=0:1kPa:2", models="fem")


def test_unknown_robot_and_robot_files(tmp_path: Path):
    with pytest.raises(RobotFileError, match="no robot named 'nope'"):
        grid_spec("nope", "p1=0:1kPa:2")
    text = Path(__file__).parents[2].joinpath("src/softshape/robots/data/fea-2.toml").read_text()
    # a robot whose second chamber cannot be at 0 Pa
    f = tmp_path / "finger.toml"
    f.write_text(
        text.replace(
            "max_pressure_pa = 55e3", "min_pressure_pa = 5e3\nmax_pressure_pa = 55e3", 1
        ).replace('name = "fea-2"', 'name = "my-finger"')
    )
    spec = grid_spec(f, "p1=5kPa:55kPa:3,p2=5kPa")
    assert spec.robot_name == str(f)
    assert spec.robot().name == "my-finger"
    with pytest.raises(SweepSpecError, match=r"chamber P1 is not in the sweep .*\[5, 55\] kPa"):
        grid_spec(f, "p2=5kPa:55kPa:3")


def test_robot_objects_are_accepted_and_described_in_the_spec():
    """A Robot object (here a stiffer copy) is stored as its description: workers rebuild it."""
    nominal = load_robot("fea-2")
    stiff = nominal.scaled(E=1.5, psi=0.9)
    spec = grid_spec(stiff, "p1=0:55kPa:4,p2=10kPa", models="rod")
    assert spec.robot_name == "fea-2" and spec.n_samples == 4
    rebuilt = SweepSpec.from_dict(spec.to_dict()).robot()
    for a, b in zip(stiff.sections, rebuilt.sections, strict=True):
        assert b.youngs_modulus_pa == pytest.approx(a.youngs_modulus_pa, rel=1e-15)
        assert b.second_moment_m4 == pytest.approx(a.second_moment_m4, rel=1e-15)
    for a, b in zip(stiff.chambers, rebuilt.chambers, strict=True):
        assert b.psi_m3 == pytest.approx(a.psi_m3, rel=1e-15)
    assert rebuilt.sections[0].youngs_modulus_pa == pytest.approx(
        1.5 * nominal.sections[0].youngs_modulus_pa
    )
    # the same robot as an object or by name: the same samples and the same bounds
    by_name = random_spec("fea-2", 7, seed=3)
    by_object = random_spec(nominal, 7, seed=3)
    np.testing.assert_array_equal(by_name.samples(0, 7)[0], by_object.samples(0, 7)[0])
    assert by_name.bounds_pa == by_object.bounds_pa
    with pytest.raises(SweepSpecError, match="expected a built-in robot name"):
        grid_spec(3.0, "p1=0:1kPa:2")


def test_serialisation_and_hash():
    spec = grid_spec(
        "fea-2",
        "p1=0:55kPa:4,p2=0:55kPa:3",
        payloads_kg="0,0.1",
        models="rod,ph-eb",
        n_points=11,
        chunk_size=5,
    )
    again = SweepSpec.from_dict(spec.to_dict())
    assert again.to_dict() == spec.to_dict()
    assert again.spec_hash() == spec.spec_hash()
    h = spec.spec_hash()
    variants = [
        grid_spec(
            "fea-2",
            "p1=0:55kPa:4,p2=0:55kPa:4",
            payloads_kg="0,0.1",
            models="rod,ph-eb",
            n_points=11,
            chunk_size=5,
        ),
        grid_spec(
            "fea-2",
            "p1=0:55kPa:4,p2=0:55kPa:3",
            payloads_kg="0,0.2",
            models="rod,ph-eb",
            n_points=11,
            chunk_size=5,
        ),
        grid_spec(
            "fea-2",
            "p1=0:55kPa:4,p2=0:55kPa:3",
            payloads_kg="0,0.1",
            models="rod",
            n_points=11,
            chunk_size=5,
        ),
        grid_spec(
            "fea-2",
            "p1=0:55kPa:4,p2=0:55kPa:3",
            payloads_kg="0,0.1",
            models="rod,ph-eb",
            n_points=12,
            chunk_size=5,
        ),
        grid_spec(
            "fea-2",
            "p1=0:55kPa:4,p2=0:55kPa:3",
            payloads_kg="0,0.1",
            models="rod,ph-eb",
            n_points=11,
            chunk_size=6,
        ),
        grid_spec(
            "fea-2",
            "p2=0:55kPa:3,p1=0:55kPa:4",
            payloads_kg="0,0.1",
            models="rod,ph-eb",
            n_points=11,
            chunk_size=5,
        ),
    ]
    hashes = {v.spec_hash() for v in variants}
    assert h not in hashes and len(hashes) == len(variants)
    assert spec.spec_hash({"evaluator": "a"}) != spec.spec_hash({"evaluator": "b"})
    assert "fea-2" in spec.describe() and "24 samples" in spec.describe()
