"""Photographs to contours and grasps: rendered photos with known outlines, real photos,
bad input, placement search."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from scipy.spatial import cKDTree

import softshape
from _support.photo_render import Ellipse, distance_to, paste_marker, render
from softshape.planning import ContourError
from softshape.planning.fairing import convex_envelope, estimate_noise_m, fair_contour
from softshape.planning.grasp import plan_grasp
from softshape.planning.photo import contour_from_photo, resolution_note
from softshape.planning.placement import search_grasp

PHOTOS = Path(__file__).resolve().parents[1] / "data" / "photos"


pytestmark = pytest.mark.usefixtures("quiet_curve_warnings")


# rendered photos: (shape, ellipse, blur, seed); objects 300-700 px across, tilts, JPEG 90
CASES = [
    ((480, 640), Ellipse(288.3, 225.8, 150, 110, 0.3), 0.7, 1),
    ((600, 800), Ellipse(360.3, 282.2, 200, 120, 0.7), 1.0, 6),
    # the large ones work at 1/2 of the resolution (the reader's working size)
    pytest.param(
        (900, 1200), Ellipse(540.3, 423.2, 300, 260, -0.4), 0.7, 3, marks=pytest.mark.slow
    ),
    pytest.param(
        (1200, 1600), Ellipse(720.3, 564.2, 350, 300, 0.2), 1.0, 7, marks=pytest.mark.slow
    ),
]


def _stretch_errors(shape, ell, blur, seed, *, starts):
    """Relative length errors of stretches of a third of the faired outline (``starts``
    start points) against the true ellipse's between the same ends, and the outline's RMS
    distance from the ellipse [px]."""
    img = render(shape, ell, seed=seed, blur_px=blur)
    pc = contour_from_photo(img, mm_per_px=0.25)
    rms = float(np.sqrt(np.mean(distance_to(ell, pc.outline_px) ** 2)))
    f = fair_contour(pc.contour)
    pts = np.asarray(f.points_m) / 0.25e-3
    xy = np.column_stack([pts[:, 0], (shape[0] - 1) - pts[:, 1]])
    true = ell.points(40000)
    tcum = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(true, axis=0), axis=1))])
    per = ell.perimeter()
    _, idx = cKDTree(true).query(xy)  # the same ends, projected onto the ellipse
    s_true = tcum[idx]
    s_fair = np.asarray(f.s_m) / 0.25e-3
    n = len(xy)
    out = []
    for k0 in range(0, n, n // starts):
        k1 = (k0 + n // 3) % n
        lf = (s_fair[k1] - s_fair[k0]) % (f.length_m / 0.25e-3)
        lt = (s_true[k0] - s_true[k1]) % per  # the image's y runs down: order reversed
        out.append(lf / lt - 1)
    return np.array(out), rms


@pytest.mark.parametrize(("shape", "ell", "blur", "seed"), CASES)
def test_rendered_photo_outline_and_lengths(shape, ell, blur, seed):
    err, rms = _stretch_errors(shape, ell, blur, seed, starts=7)
    assert rms < 0.5  # outline within 0.5 px RMS
    assert np.max(np.abs(err)) < 2e-3, err


# renders 1-18 (1-3 by default): the criterion must hold on renders nothing was tuned on
RENDERS = [(1, 2, 3), pytest.param(tuple(range(1, 19)), marks=pytest.mark.slow)]


@pytest.mark.parametrize("seeds", RENDERS)
@pytest.mark.parametrize(
    ("shape", "ell", "blur"),
    [
        ((240, 320), Ellipse(160.3, 120.2, 61.5, 46, 0.3), 0.7),  # 121 px across
        ((240, 320), Ellipse(160.3, 120.2, 75, 60, -0.5), 1.0),  # 144 px
        pytest.param(  # 294 px (one render of it in test_rendered_photo_outline_and_lengths)
            (480, 640), Ellipse(288.3, 225.8, 150, 110, 0.3), 0.7, marks=pytest.mark.slow
        ),
    ],
)
def test_rendered_objects_stretch_lengths_from_the_resolution_limit(shape, ell, blur, seeds):
    # objects from MIN_ACCURATE_PX (120 px) across: every stretch of a third of the outline
    # within 0.2 % of the true stretch, the mean within 0.1 % (renders 1-18: at most 0.11 %,
    # docs/grasp.md)
    err = np.concatenate([_stretch_errors(shape, ell, blur, seed, starts=20)[0] for seed in seeds])
    assert abs(np.mean(err)) < 1e-3
    assert np.max(np.abs(err)) < 2e-3, err


@pytest.mark.parametrize("seeds", [(1,), pytest.param(tuple(range(1, 19)), marks=pytest.mark.slow)])
@pytest.mark.parametrize(
    "ell",
    [Ellipse(160.3, 120.2, 30, 22.5, 0.3), Ellipse(160.3, 120.2, 40, 30, 0.3)],  # 59, 78 px
)
def test_small_rendered_objects_are_warned_about_and_within_the_warning(fea1, ell, seeds):
    # under 120 px the random error of the edge (texture, noise, JPEG) no longer averages
    # out over a stretch: 80 px gave up to 0.23 %, 60 px 0.30 % over renders 1-18; the
    # warning states the accuracy, which every stretch must meet
    pc = contour_from_photo(render((240, 320), ell, seed=1), mm_per_px=0.25)
    n_px = pc.contour.size_m / 0.25e-3
    warn = resolution_note(pc.contour)
    assert warn is not None and f"object is {n_px:.0f} px across" in warn
    assert "photograph it closer or at a higher resolution" in warn
    assert f"warning: {warn}" in pc.notes
    stated = float(warn.split("accurate to about ")[1].split(" %")[0]) * 1e-2
    err = np.concatenate(
        [_stretch_errors((240, 320), ell, 0.7, seed, starts=20)[0] for seed in seeds]
    )
    assert np.max(np.abs(err)) < stated, err
    # the plan says it too (at 1.2 mm/px the object is 94 mm across, for fea-1)
    big = contour_from_photo(render((240, 320), ell, seed=1), mm_per_px=1.2)
    assert warn.split(":")[0] in plan_grasp(big.contour, fea1).message
    # and not from the limit on, nor for contours not from photos
    assert resolution_note(fair_contour(pc.contour)) == warn
    assert resolution_note(softshape.planning.builtin_object("ball")) is None


def test_downscaled_small_object_is_traced_again_at_a_finer_resolution():
    # a 156 px object in a photo worked at 1/2 (max_side_px=320) would be 78 px across:
    # the reader traces it again round itself at full resolution, with no warning
    ell = Ellipse(320.3, 240.2, 80, 60, 0.3)
    img = render((480, 640), ell, seed=2, blur_px=1.0)
    pc = contour_from_photo(img, mm_per_px=0.25, max_side_px=320)
    assert pc.segmentation.factor == 1 and pc.contour.pixel_m == 0.25e-3
    assert any("traced again round itself at 1/1" in n for n in pc.notes), pc.notes
    assert resolution_note(pc.contour) is None
    assert np.sqrt(np.mean(distance_to(ell, pc.outline_px) ** 2)) < 0.5
    # one 147 px across at 1/2 is not traced again
    img = render((480, 640), Ellipse(288.3, 225.8, 150, 110, 0.3), seed=1)
    big = contour_from_photo(img, mm_per_px=0.25, max_side_px=320)
    assert big.segmentation.factor == 2 and not any("traced again" in n for n in big.notes)
    assert resolution_note(big.contour) is None


def test_noise_estimate_of_an_exact_outline_is_nil():
    # a smooth outline has no scatter: the coarse spline must follow it everywhere (it once
    # left out the knots next to the first vertex and saw 0.2 px of "noise" on this one)
    ell = Ellipse(0.0, 0.0, 40.0, 30.0, 0.3)
    c = softshape.planning.contour_from_points(ell.points(221) * 1e-3, units="m")
    spacing = float(np.median(c.segment_lengths_m))
    for every in (4, 8, 12):
        assert estimate_noise_m(c, knot_every=every) < 0.01 * spacing
    # so the faired outline is the outline itself
    f = fair_contour(c)
    assert abs(f.length_m / (ell.perimeter() * 1e-3) - 1) < 1e-4


@pytest.mark.parametrize("shadow", [False, True])
def test_rendered_disc_is_followed_through_the_rod_model(fea1, shadow):
    # the paper's ball (radius 45 mm) photographed at 0.15 mm/px: within fea-1's reach
    s = 0.15e-3
    ell = Ellipse(560.3, 420.2, 45e-3 / s, 45e-3 / s, 0.0)
    img = render((840, 1120), ell, seed=11, blur_px=0.8, shadow=shadow)
    pc = contour_from_photo(img, mm_per_px=0.15)
    plan = plan_grasp(pc.contour, fea1)
    L = fea1.length_m
    assert plan.success, plan.message
    centre = np.array([ell.cx * s, (840 - 1 - ell.cy) * s])
    for f in plan.fingers:
        assert f.sme_m <= 0.003 * L  # the rod model follows the desired shape
        d = np.asarray(f.desired_m)
        assert np.sum(np.linalg.norm(np.diff(d, axis=0), axis=1)) >= L * (1 - 1e-4)
        # and the predicted finger lies on the true disc
        r = np.linalg.norm(np.asarray(f.predicted_m)[:, :2] - centre, axis=1)
        assert np.mean(np.abs(r - 0.045)) <= 0.003 * L
        # the closed form of the one-chamber finger on a 45 mm ball: 32.0 kPa
        np.testing.assert_allclose(f.pressures_pa, [31999.0], rtol=0.03)


def test_fiducial_marker_gives_the_scale():
    pytest.importorskip("cv2")
    ell = Ellipse(420.3, 300.2, 150, 120, 0.2)
    img = render((600, 800), ell, seed=2, jpeg_quality=None)
    paste_marker(img, marker_id=3, side_px=120, x0=620, y0=420)
    pc = contour_from_photo(img, marker_mm=30.0)
    assert pc.marker is not None and pc.marker.marker_id == 3
    assert abs(pc.mm_per_px / 0.25 - 1) < 0.01
    assert "marker 3" in pc.scale_note
    # the marker is not taken for the object
    d = distance_to(ell, pc.outline_px)
    assert np.sqrt(np.mean(d**2)) < 0.5


def test_dent_is_bridged_and_reported(fea1):
    t = np.linspace(0, 2 * np.pi, 1500, endpoint=False)
    r = 0.045 - 0.002 * np.exp(-(((t - 2.4) / 0.08) ** 2))  # a 2 mm dent under finger +1
    pts = np.column_stack([r * np.cos(t), r * np.sin(t)])
    c = softshape.planning.contour_from_points(pts, units="m")
    _, bridges = convex_envelope(fair_contour(c))
    assert len(bridges) == 1 and 1.0e-3 < bridges[0].depth_m < 2.1e-3
    plan = plan_grasp(c, fea1, approach=0.0)
    text = plan.fingers[0].message + plan.fingers[1].message
    assert "concave stretch of" in text and "bridged" in text
    assert "inf" not in text and "radius 0.0" not in text


def test_bad_photos():
    ell = Ellipse(200.3, 150.2, 80, 60, 0.0)
    img = render((300, 400), ell, seed=4)
    with pytest.raises(ContourError, match="exactly one of mm_per_px"):
        contour_from_photo(img)
    with pytest.raises(ContourError, match="blurred over"):
        contour_from_photo(render((300, 400), ell, seed=4, blur_px=8.0), mm_per_px=0.5)
    cut = render((300, 400), Ellipse(30.3, 150.2, 80, 60, 0.0), seed=4)
    with pytest.raises(ContourError, match="cut by the image border"):
        contour_from_photo(cut, mm_per_px=0.5)
    two = np.minimum(
        render((300, 600), Ellipse(150.3, 150.2, 80, 60), seed=5, jpeg_quality=None),
        render((300, 600), Ellipse(440.3, 150.2, 78, 62), seed=5, jpeg_quality=None),
    )
    with pytest.raises(ContourError, match=r"2 objects of similar size.*--seed-px"):
        contour_from_photo(two, mm_per_px=0.5)
    one = contour_from_photo(two, mm_per_px=0.5, seed_px=(440, 150))
    assert abs(0.5 * (one.outline_px[:, 0].min() + one.outline_px[:, 0].max()) - 440.3) < 5
    with pytest.raises(ContourError, match="no object found"):
        contour_from_photo(np.full((200, 200, 3), 128, np.uint8), mm_per_px=0.5)
    with pytest.raises(ContourError, match="too small"):
        contour_from_photo(render((300, 400), Ellipse(200.3, 150.2, 5, 4), seed=4), mm_per_px=0.5)
    with pytest.raises(ContourError, match="roi"):
        contour_from_photo(img, mm_per_px=0.5, roi_px=(0, 0, 900, 10))


def test_gray_16bit_and_alpha_images():
    ell = Ellipse(200.3, 150.2, 80, 60, 0.3)
    # no cast shadow: a gray image has no chroma to tell a shadow from a dark object
    rgb = render((300, 400), ell, seed=8, jpeg_quality=None, shadow=False)
    gray16 = (rgb.astype(np.uint32).sum(axis=2) * (65535 // 765)).astype(np.uint16)
    pc = contour_from_photo(gray16, mm_per_px=0.5)
    assert np.sqrt(np.mean(distance_to(ell, pc.outline_px) ** 2)) < 0.5
    yy, xx = np.mgrid[0:300, 0:400]
    u, v = ell.local(xx, yy)
    alpha = np.where(u * u + v * v <= 1, 255, 0).astype(np.uint8)
    rgba = np.dstack([rgb, alpha])
    pa = contour_from_photo(rgba, mm_per_px=0.5)
    assert "alpha" in " ".join(pa.notes)
    assert np.sqrt(np.mean(distance_to(ell, pa.outline_px) ** 2)) < 1.0


# real photographs (tests/data/photos/README.md): the outline's box, read off the photo with
# the outline drawn over it and checked by eye, or the error the reader gives
REAL = {
    "apple.jpg": (None, (82, 118, 332, 312)),
    "guava.jpg": ((190, 100), (183, 36, 326, 189)),
    "persimmon.jpg": ((190, 260), (146, 168, 319, 306)),
    "coins.png": (None, "11 objects of similar size"),
    "coins.png-seed": ((331, 45), (306, 15, 360, 72)),
    "mango.jpg": ((150, 200), "cut by the image border"),
}


@pytest.mark.parametrize("key", sorted(REAL))
def test_real_photographs(key):
    seed, want = REAL[key]
    name = key.removesuffix("-seed")
    if isinstance(want, str):
        with pytest.raises(ContourError, match=want):
            contour_from_photo(PHOTOS / name, mm_per_px=0.3, seed_px=seed)
        return
    pc = contour_from_photo(PHOTOS / name, mm_per_px=0.3, seed_px=seed)
    o = pc.outline_px
    got = (o[:, 0].min(), o[:, 1].min(), o[:, 0].max(), o[:, 1].max())
    np.testing.assert_allclose(got, want, atol=6)


def test_folds_of_the_refined_outline_are_cut_out():
    pc = contour_from_photo(PHOTOS / "guava.jpg", mm_per_px=0.3, seed_px=(190, 100))
    assert any("fold(s) of the refined outline cut out" in n for n in pc.notes), pc.notes
    # the apple's refined outline loops over 15 points: the threshold's iso-line is kept
    pa = contour_from_photo(PHOTOS / "apple.jpg", mm_per_px=0.32)
    assert any("iso-line is kept" in n for n in pa.notes), pa.notes


def test_real_apple_plan_says_why_the_rule_fails_and_the_search_succeeds(fea1):
    # the apple 80 mm wide (0.32 mm/px): on the principal axis a finger meets its rounded
    # corners (radius about 12 mm), beyond fea-1's reach (radius 27.5 mm at full pressure)
    pc = contour_from_photo(PHOTOS / "apple.jpg", mm_per_px=0.32)
    plan = plan_grasp(pc.contour, fea1)
    assert not plan.success and plan.status == softshape._status.GraspStatus.UNREACHABLE
    assert "beyond the finger's reach" in plan.message
    assert "inf" not in plan.message and "radius 0.0" not in plan.message
    # the search: both fingers within 1 % L (0.75 and 0.83 mm; a hand-picked placement
    # gave 2.4 mm, the best of a 10-degree x 6-width grid 0.99 mm)
    best, _ = search_grasp(pc.contour, fea1)
    assert best.success, best.message
    assert max(f.sme_m for f in best.fingers) < 0.01 * fea1.length_m


def test_placement_search_beats_the_default_rule_on_the_mango(fea2):
    rule = plan_grasp("mango", fea2)
    best, ranked = search_grasp("mango", fea2)
    worst = max(f.sme_m for f in best.fingers)
    assert worst <= max(f.sme_m for f in rule.fingers)
    assert worst < 0.5 * max(f.sme_m for f in rule.fingers)  # 1.8 mm against 10.0 mm
    assert ranked and ranked[0].score <= ranked[-1].score


def test_cli_photo_to_grasp(tmp_path, capsys):
    from softshape.cli.main import main

    png = tmp_path / "g.png"
    args = ["grasp", "--image", str(PHOTOS / "apple.jpg"), "--mm-per-px", "0.32"]
    rule = [*args, "--robot", "fea-1", "--placement", "rule", "--plot", str(png)]
    assert main(rule) == 1  # the principal axis puts a finger on a corner beyond its reach
    out = capsys.readouterr().out
    assert "scale 0.32 mm/px (given)" in out and "curvature beyond reach" in out
    assert png.stat().st_size > 10_000
    assert main(["grasp", "--image", str(PHOTOS / "coins.png"), "--mm-per-px", "0.1"]) == 2
    err = capsys.readouterr().err
    assert "objects of similar size" in err and "--seed-px" in err and "Traceback" not in err
    # a scale ten times too large: an apple 0.8 m wide
    assert main([*args[:-1], "3.2", "--robot", "fea-1"]) == 2
    assert "too large for this gripper" in capsys.readouterr().err
    assert main(["grasp", "--image", str(PHOTOS / "apple.jpg")]) == 2
    assert "--marker-mm" in capsys.readouterr().err
    assert main([*args, "--seed-px", "12"]) == 2
    assert "expected 2 numbers X,Y" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_photo_to_grasp_searches_by_default(capsys):
    from softshape.cli.main import main

    args = ["grasp", "--image", str(PHOTOS / "apple.jpg"), "--mm-per-px", "0.32"]
    # the placement search (the default) finds where both fingers reach
    assert main([*args, "--robot", "fea-1"]) == 0
    assert "placement search: approach" in capsys.readouterr().out


def test_cli_bad_photo_input_and_the_small_object_warning(tmp_path, capsys):
    from softshape.cli.main import main

    scale = ["--mm-per-px", "0.32"]
    assert main(["grasp", "--image", str(tmp_path), *scale]) == 2
    assert "is a directory, expected an image file" in capsys.readouterr().err
    cut = tmp_path / "cut.jpg"
    cut.write_bytes((PHOTOS / "apple.jpg").read_bytes()[:8000])  # a truncated JPEG
    assert main(["grasp", "--image", str(cut), *scale]) == 2
    err = capsys.readouterr().err
    assert "cannot read as an image" in err and "Traceback" not in err
    # a seed on the table: the nearest object pixel is named (the seed's own colour, tried
    # next, takes the table, which the border cuts)
    assert main(["grasp", "--image", str(PHOTOS / "apple.jpg"), *scale, "--seed-px", "5,5"]) == 2
    err = capsys.readouterr().err
    assert "is not on an object" in err and "nearest object pixel is (82, 83) px" in err
    # a 78 px object: planned, with the warning
    png = tmp_path / "small.png"
    iio.imwrite(png, render((240, 320), Ellipse(160.3, 120.2, 40, 30, 0.3), seed=1))
    main(["grasp", "--image", str(png), "--mm-per-px", "1.2", "--robot", "fea-1", "--json"])
    out = capsys.readouterr().out
    assert "object is 78 px across: stretch lengths are accurate to about 0.38 %" in out
    main(["grasp", "--image", str(png), "--mm-per-px", "1.2", "--robot", "fea-1"])
    out = " ".join(capsys.readouterr().out.split())
    assert "warning: object is 78 px across" in out and "photograph it closer" in out
