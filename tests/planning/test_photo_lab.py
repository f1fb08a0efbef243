"""Real photographs of objects on a table or a plain background (OpenCV's sample pictures,
tests/data/photos/README.md): the traced outline against a reference mask, and the plan.

The reference masks are simple colour rules, each drawn over its photo and checked by eye
(the chroma of the green candy and of the lighter's pink body, the darkness of the tool on
its light table, the brightness of the white box's lit top): independent of the reader's
colour-distance segmentation.
"""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from scipy import ndimage
from scipy.spatial import cKDTree

import softshape
from _support.photo_render import Ellipse, distance_to, render
from softshape.planning import ContourError
from softshape.planning.grasp import GraspError, plan_grasp
from softshape.planning.photo import contour_from_photo
from softshape.planning.placement import search_grasp

skimage = pytest.importorskip("skimage")

PHOTOS = Path(__file__).resolve().parents[1] / "data" / "photos"


pytestmark = pytest.mark.usefixtures("quiet_curve_warnings")


def _component(m: np.ndarray, seed: tuple[int, int]) -> np.ndarray:
    lab, _ = ndimage.label(m)
    return ndimage.binary_fill_holes(lab == lab[seed[1], seed[0]])


def _channels(img: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return tuple(img[..., k].astype(int) for k in range(3))


def green_candy(img):
    r, g, b = _channels(img)
    return _component((g - r > 60) & (g - b > 20), (268, 117))


def lighter_body(img):
    r, g, _ = _channels(img)
    return _component(r - g > 25, (335, 400))


def dark_tool(img):
    return _component(img[..., :3].mean(axis=2) < 90, (190, 300))


def white_box(img):
    return _component(img[..., :3].mean(axis=2) > 200, (395, 185))


# (file, reference mask, reader options, RMS [px], IoU): the RMS distance of the traced
# outline from the mask's boundary and the overlap, measured 0.21-1.7 px and 0.92-0.998
LAB = {
    "candy": ("smarties.png", green_candy, {"seed_px": (268, 117)}, 0.7, 0.96),
    # the lighter's right side carries a shadow, which the reader takes in by 1.5 px; its
    # refined outline folds at three places, which are cut out (1.57 px; the iso-line of the
    # threshold, kept before whenever the refinement folded, 1.89 px)
    "lighter": ("stuff.jpg", lighter_body, {"seed_px": (335, 400)}, 1.75, 0.9),
    "tool": (
        "pca_test1.jpg",
        dark_tool,
        {"seed_px": (190, 300), "roi_px": (120, 30, 640, 530)},
        0.4,
        0.99,
    ),
    # the box's shaded lower rim is ambiguous in the photo (mask and reader differ by 2.5 px)
    "box": ("stuff.jpg", white_box, {}, 1.2, 0.96),
}


@pytest.mark.parametrize("key", sorted(LAB))
def test_lab_photo_outline_matches_the_reference_mask(key):
    name, rule, kw, rms_px, iou_min = LAB[key]
    img = iio.imread(PHOTOS / name)[..., :3]
    ref_mask = rule(img)
    ref = max(skimage.measure.find_contours(ref_mask.astype(float), 0.5), key=len)[:, ::-1]
    pc = contour_from_photo(PHOTOS / name, mm_per_px=0.5, **kw)
    o = pc.outline_px
    d, _ = cKDTree(ref).query(o)
    assert np.sqrt(np.mean(d**2)) < rms_px
    rr, cc = skimage.draw.polygon(o[:, 1], o[:, 0], ref_mask.shape)
    traced = np.zeros_like(ref_mask)
    traced[rr, cc] = True
    assert (traced & ref_mask).sum() / (traced | ref_mask).sum() > iou_min


def test_white_box_on_the_table_is_grasped_by_fea1(fea1):
    # stuff.jpg at 0.55 mm/px (the lighter then 24 x 62 mm, the coin 22 mm): the white box
    # is 64 mm across; lightness is its only cue against the gray table
    pc = contour_from_photo(PHOTOS / "stuff.jpg", mm_per_px=0.55)
    assert any("lightness only" in n for n in pc.notes)
    assert 0.062 < pc.contour.size_m < 0.066
    plan, ranked = search_grasp(pc.contour, fea1)
    L = fea1.length_m
    assert plan.success, plan.message
    for f in plan.fingers:
        assert f.sme_m < 0.01 * L and f.max_error_m < 0.03 * L
    # the default rule (principal axis, 60 % width) leaves one finger 2.7 mm off on average
    rule = plan_grasp(pc.contour, fea1)
    assert max(f.sme_m for f in plan.fingers) < max(f.sme_m for f in rule.fingers)
    assert ranked
    # the two-phalanx finger is longer than half the box's outline
    with pytest.raises(GraspError, match="exceeds half the contour length"):
        plan_grasp(pc.contour, "fea-2")


@pytest.mark.parametrize(
    ("name", "kw", "robot"),
    [
        ("stuff.jpg", {"seed_px": (335, 400), "mm_per_px": 0.55}, "fea-1"),  # the lighter
        ("smarties.png", {"seed_px": (268, 117), "mm_per_px": 0.27}, "fea-1"),  # a 14 mm candy
    ],
)
def test_small_objects_at_their_real_size_are_refused(name, kw, robot):
    pc = contour_from_photo(PHOTOS / name, **kw)
    with pytest.raises(GraspError, match="exceeds half the contour length"):
        plan_grasp(pc.contour, robot)


def test_tool_on_the_light_table(fea1):
    roi = (120, 30, 640, 530)
    with pytest.raises(ContourError, match=r"6 objects of similar size.*--seed-px"):
        contour_from_photo(PHOTOS / "pca_test1.jpg", mm_per_px=0.3, roi_px=roi)
    pc = contour_from_photo(PHOTOS / "pca_test1.jpg", mm_per_px=0.3, roi_px=roi, seed_px=(190, 300))
    # a bar 17 mm wide and 107 mm long: its ends are far sharper than fea-1 bends
    plan = plan_grasp(pc.contour, fea1)
    assert not plan.success
    assert all(f.status == softshape._status.GraspStatus.UNREACHABLE for f in plan.fingers)
    assert "beyond the finger's reach" in plan.message


def test_touching_objects_are_split_and_named():
    # two candies touching each other (red and brown, one component of the foreground)
    with pytest.raises(ContourError, match=r"10 objects of similar size.*--seed-px"):
        contour_from_photo(PHOTOS / "smarties.png", mm_per_px=0.27)
    for seed, x_range in (((100, 258), (72, 127)), ((152, 270), (125, 177))):
        pc = contour_from_photo(PHOTOS / "smarties.png", mm_per_px=0.27, seed_px=seed)
        o = pc.outline_px
        np.testing.assert_allclose((o[:, 0].min(), o[:, 0].max()), x_range, atol=3)
        assert any("split from it" in n for n in pc.notes)
    alone = contour_from_photo(PHOTOS / "smarties.png", mm_per_px=0.27, seed_px=(268, 117))
    assert not any("split" in n for n in alone.notes)


def test_touching_rendered_objects_of_one_colour_are_split():
    e1, e2 = Ellipse(230.3, 150.2, 80, 60), Ellipse(387.3, 152.2, 78, 62)  # 3 px overlap
    two = np.minimum(
        render((300, 620), e1, seed=5, jpeg_quality=None, shadow=False),
        render((300, 620), e2, seed=6, jpeg_quality=None, shadow=False),
    )
    with pytest.raises(ContourError, match=r"2 objects of similar size.*\(387, 152\) px"):
        contour_from_photo(two, mm_per_px=0.5)
    o = contour_from_photo(two, mm_per_px=0.5, seed_px=(230, 150)).outline_px
    away = o[:, 0] < 290  # the outline away from the cut between the two
    assert np.sqrt(np.mean(distance_to(e1, o[away]) ** 2)) < 0.5
    assert abs(o[:, 0].max() - 310.3) < 2.0  # the cut near where they touch
