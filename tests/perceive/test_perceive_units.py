"""Perception building blocks: corners and homography, annotators, image loading and bad inputs."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from deskorg.core.domain import Desk  # noqa: E402
from deskorg.perceive import (
    CornerError,
    ImageError,
    PerceptionError,
    check_corners,
    desk_view,
    find_desk_corners,
    load_image,
    parse_corners,
    perceive,
)
from deskorg.perceive import annotators as an  # noqa: E402
from deskorg.perceive.homography import order_corners  # noqa: E402
from deskorg.perceive.synth import synth_photo  # noqa: E402

GOOD = np.array([(100, 700), (900, 690), (800, 100), (200, 110)], float)


# --- corners -------------------------------------------------------------------------------------------

def test_parse_corners_reads_the_documented_order():
    c = parse_corners("100,700; 900,690;800,100;200,110")
    assert np.allclose(c, GOOD)


@pytest.mark.parametrize("text, words", [
    ("1,2;3,4;5,6", "3 points"),
    ("100,700;900,690;800,100;200", "far-left corner '200'"),
    ("100,700;900,690;x,100;200,110", "far-right corner 'x,100'"),
    # float() reads these as 690 and 800: a typo or a pasted digit would move a corner unseen
    ("100,700;900,6_90;800,100;200,110", "near-right corner '900,6_90'"),
    ("100,700;900,690;\u0668\u0660\u0660,100;200,110", "far-right corner"),
])
def test_parse_corners_errors_name_the_bad_part(text, words):
    with pytest.raises(CornerError, match=words):
        parse_corners(text)


def test_corners_not_convex_or_mirrored_or_outside_are_errors():
    bowtie = GOOD[[0, 2, 1, 3]]
    with pytest.raises(CornerError, match="not a convex quadrilateral"):
        check_corners(bowtie)
    dart = GOOD.copy()
    dart[3] = (500, 600)  # far-left pulled inside: concave
    with pytest.raises(CornerError, match="not a convex quadrilateral"):
        check_corners(dart)
    with pytest.raises(CornerError, match="not a convex quadrilateral"):
        check_corners([(0, 0), (1, 1), (2, 2), (3, 3)])
    with pytest.raises(CornerError, match="mirror"):
        check_corners(GOOD[::-1])
    with pytest.raises(CornerError, match=r"far-right corner \(700, 100\) is outside the 640x720 image"):
        check_corners([(100, 700), (600, 690), (700, 100), (200, 110)], (720, 640, 3))
    with pytest.raises(CornerError, match="4 finite"):
        check_corners([(0, 0), (1, 0), (1, np.nan), (0, 1)])


def _quads():
    jitter = st.floats(-60, 60, allow_nan=False)
    return st.tuples(*[st.tuples(jitter, jitter) for _ in range(4)]).map(
        lambda j: GOOD + np.array(j, float))


@settings(max_examples=40, deadline=None)
@given(_quads(), st.floats(0.5, 2.5), st.floats(0.4, 1.5))
def test_homography_maps_corners_to_the_desk_and_round_trips(quad, width, depth):
    desk = Desk(width, depth)
    v = desk_view(quad, desk, px_per_m=400)
    hw, hd = width / 2, depth / 2
    assert np.allclose(v.image_to_desk(quad), [(-hw, -hd), (hw, -hd), (hw, hd), (-hw, hd)], atol=1e-6)
    pts = np.array([(0.1, -0.05), (-0.2, 0.1), (0.0, 0.0)])
    assert np.allclose(v.image_to_desk(v.desk_to_image(pts)), pts, atol=1e-7)
    # the top-down view's pixels agree with the homography
    top_centre = (width * 400 / 2, depth * 400 / 2)
    assert v.size == (int(np.ceil(width * 400 - 1e-6)), int(np.ceil(depth * 400 - 1e-6)))
    assert np.allclose(v.top_to_desk([top_centre]), [(0, 0)], atol=1e-9)
    img_centre = v.desk_to_image([(0, 0)])
    assert np.allclose(cv2.perspectiveTransform(img_centre.reshape(1, 1, 2), v.to_top).ravel(), top_centre,
                       atol=1e-5)


@settings(max_examples=25, deadline=None)
@given(_quads())
def test_order_corners_recovers_the_order_from_any_permutation(quad):
    for perm in itertools.permutations(range(4)):
        assert np.allclose(order_corners(quad[list(perm)]), quad)


@pytest.mark.slow
def test_find_desk_corners_finds_the_desk():
    for seed in (1, 2):
        p = synth_photo(6, seed=seed)
        found = find_desk_corners(p.image)
        assert np.max(np.hypot(*(found - p.corners).T)) < 3.0, (found, p.corners)


@pytest.mark.slow
def test_a_desk_cut_off_by_the_frame_is_refused():
    p = synth_photo(4, seed=5)
    cropped = p.image[:660].copy()  # the near edge is out of the picture
    with pytest.raises(CornerError, match="cut.png: the desk's near-left corner .* is on the edge of the photo"):
        find_desk_corners(cropped, source="cut.png")


def test_no_desk_in_view_is_a_clear_error():
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 255, (300, 400, 3), dtype=np.uint8)
    with pytest.raises(CornerError, match="noise.png: found no desk.*--desk-corners"):
        find_desk_corners(noise, source="noise.png")


# --- annotators ----------------------------------------------------------------------------------------

def _lab(bgr):
    return cv2.cvtColor(np.array([[bgr]], np.float32) / 255, cv2.COLOR_BGR2LAB)[0]


@pytest.mark.parametrize("bgr, name", [
    ((40, 35, 200), "red"), ((190, 90, 30), "blue"), ((30, 30, 30), "black"), ((60, 160, 40), "green"),
    ((40, 210, 235), "yellow"), ((30, 130, 240), "other"), ((235, 235, 235), "other"), ((160, 50, 130), "other"),
])
def test_pixel_colours_are_stable_under_shading(bgr, name):
    for light in (0.5, 0.8, 1.0, 1.15):
        px = np.clip(np.array(bgr, float) * light, 0, 255)
        assert an.pixel_colours(_lab(px))[0] == name, (bgr, light)


def _disc(h=200, w=200, r=40, cx=100, cy=100):
    m = np.zeros((h, w), np.uint8)
    cv2.circle(m, (cx, cy), r, 1, -1)
    return m.astype(bool)


def _box(w, h, angle=0.0):
    m = np.zeros((300, 300), np.uint8)
    pts = cv2.boxPoints(((150, 150), (w, h), angle)).astype(np.int32)
    cv2.fillPoly(m, [pts], 1)
    return m.astype(bool)


def test_colour_of_a_shaded_object_with_a_highlight():
    img = np.full((200, 200, 3), (150, 160, 165), np.uint8)
    mask = _disc()
    yy, xx = np.mgrid[0:200, 0:200]
    ramp = (0.6 + 0.5 * xx / 200)[..., None]
    obj = np.clip(np.array((190, 90, 30)) * ramp, 0, 255)
    spot = np.exp(-((xx - 110) ** 2 + (yy - 95) ** 2) / 60.0)[..., None]
    obj = obj + (255 - obj) * 0.8 * spot
    img[mask] = obj[mask].astype(np.uint8)
    a = an.colour(img, mask, px_per_m=500)
    assert a.value == "blue" and a.confidence > 0.9 and not a.low


@pytest.mark.parametrize("mask, value", [
    (_disc(), "cylinder"), (_box(60, 60, 30), "cube"), (_box(40, 120, 17), "rectangle"),
    (_box(50, 52, 70), "cube"),
])
def test_shape_of_clear_cases_is_confident(mask, value):
    a = an.shape(mask)
    assert a.value == value and a.confidence >= 0.9, a


def test_shape_other_and_borderline_cases():
    tri = np.zeros((200, 200), np.uint8)
    cv2.fillPoly(tri, [np.array([(20, 180), (180, 180), (100, 40)], np.int32)], 1)
    assert an.shape(tri.astype(bool)).value == "other"
    ell = np.zeros((200, 200), np.uint8)
    cv2.ellipse(ell, (100, 100), (80, 38), 25, 0, 360, 1, -1)
    assert an.shape(ell.astype(bool)).value == "other"
    # a rectangle with aspect right at the cube/rectangle threshold is flagged low-confidence
    edge = an.shape(_box(65, 65 * an.SQUARE_ASPECT))
    assert edge.low and edge.value in ("cube", "rectangle")
    # a slightly oval disc: still a cylinder but less sure than a round one
    oval = np.zeros((200, 200), np.uint8)
    cv2.ellipse(oval, (100, 100), (60, 54), 0, 0, 360, 1, -1)
    a = an.shape(oval.astype(bool))
    assert a.value == "cylinder" and a.confidence < an.shape(_disc()).confidence


def test_size_threshold_and_confidence():
    assert an.size(0.01).value == "large" and an.size(0.003).value == "small"
    assert an.size(0.0061).low and not an.size(0.02).low
    assert an.size(0.004, threshold=0.003).value == "large"
    with pytest.raises(ValueError, match="threshold -1"):
        an.size(0.01, threshold=-1)


# --- images and bad inputs ------------------------------------------------------------------------------

def test_unreadable_images_are_clear_errors(tmp_path):
    with pytest.raises(ImageError, match="nothere.png: file not found"):
        load_image(tmp_path / "nothere.png")
    bad = tmp_path / "notes.png"
    bad.write_text("this is not a picture")
    with pytest.raises(ImageError, match="notes.png: not a readable image"):
        load_image(bad)
    with pytest.raises(ImageError, match="is a directory"):
        load_image(tmp_path)
    with pytest.raises(ImageError, match="shape"):
        load_image(np.zeros((4, 4, 3), np.uint8))


def test_load_image_grey_alpha_and_16_bit(tmp_path):
    grey = np.full((40, 50), 128, np.uint8)
    assert load_image(grey)[0].shape == (40, 50, 3)
    rgba = np.full((40, 50, 4), 200, np.uint8)
    assert load_image(rgba)[0].shape == (40, 50, 3)
    p = tmp_path / "deep.png"
    cv2.imwrite(str(p), np.full((40, 50, 3), 65535, np.uint16))
    img, name = load_image(p)
    assert img.dtype == np.uint8 and img.max() == 255 and name == str(p)


def test_perceive_checks_corners_against_the_photo_before_working():
    p = synth_photo(3, seed=3)
    with pytest.raises(CornerError, match="outside the 1000x750 image"):
        perceive(p.image, p.scene.desk, "0,740;1200,740;900,50;100,50")
    with pytest.raises(PerceptionError, match="size threshold 0"):
        perceive(p.image, p.scene.desk, p.corners, size_threshold=0)


@pytest.mark.slow
def test_an_empty_desk_is_an_error():
    p = synth_photo(1, seed=4)
    blank = synth_photo(1, seed=4).image.copy()
    v = desk_view(p.corners, p.scene.desk)
    # paint the only object over with the desk colour around it
    x, y = v.desk_to_image([(p.scene.objects[0].x, p.scene.objects[0].y)])[0]
    cv2.circle(blank, (int(x), int(y)), 70, tuple(int(c) for c in blank[int(y) + 80, int(x)]), -1)
    with pytest.raises(PerceptionError, match="found no objects"):
        perceive(blank, p.scene.desk, p.corners, source="empty.png")
