"""The desk among other surfaces (deskorg.perceive.region): a wall, a floor or a chair beside a desk that
fills only part of the frame is not taken for the desk, and is not searched for objects."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from deskorg.core.domain import Desk  # noqa: E402
from deskorg.errors import InputError  # noqa: E402
from deskorg.perceive import perceive  # noqa: E402
from deskorg.perceive.region import desk_region, object_regions  # noqa: E402
from deskorg.perceive.segment import desk_model, lab_float  # noqa: E402
from deskorg.perceive.synth import synth_photo, synth_room_photo  # noqa: E402


def _hand_drawn(wall_share: float = 0.65, seed: int = 0) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Drawn here, not by the generator: a plain light wall over the top ``wall_share`` of the frame (larger
    than the desk), a grained dark desk below it with four discs and bars on it, a black chair at the
    bottom-left.  Returns the image and the objects' centres."""
    rng = np.random.default_rng(seed)
    h, w = 600, 800
    img = np.empty((h, w, 3), np.float32)
    top = int(wall_share * h)
    img[:top] = (215, 220, 222)
    yy = np.arange(h - top, dtype=np.float32)[:, None]
    grain = 1 + 0.06 * np.sin(yy / 4.0 + 3 * np.sin(np.arange(w)[None, :] / 70.0))
    img[top:] = np.array((60, 90, 130), np.float32) * grain[..., None]
    centres = [(150, top + 60), (330, top + 120), (520, top + 70), (680, top + 130)]
    colours = [(40, 40, 200), (200, 120, 40), (40, 200, 230), (60, 170, 40)]
    for (x, y), c in zip(centres[:2], colours[:2]):
        cv2.circle(img, (x, y), 28, c, -1, cv2.LINE_AA)
    for (x, y), c in zip(centres[2:], colours[2:]):
        cv2.rectangle(img, (x - 50, y - 16), (x + 50, y + 16), c, -1, cv2.LINE_AA)
    cv2.ellipse(img, (90, h + 20), (90, 60), 0, 0, 360, (30, 30, 32), -1, cv2.LINE_AA)
    img += rng.normal(0, 2.5, img.shape)
    return np.clip(cv2.GaussianBlur(img, (0, 0), 1.0), 0, 255).astype(np.uint8), centres


def test_a_desk_smaller_than_the_wall_above_it_is_chosen():
    img, centres = _hand_drawn(0.65)
    r = desk_region(img)
    assert r is not None
    # the desk covers the bottom 35%: its hull lies there, and holds every object
    ys = np.nonzero(r.hull.any(axis=1))[0]
    assert ys.min() > 0.6 * img.shape[0]
    assert all(r.hull[y, x] for x, y in centres)
    assert 0.25 < r.share < 0.4
    assert not r.surface[: int(0.6 * img.shape[0])].any()


def _sheet_on_shaded_desk(seed: int = 0) -> np.ndarray:
    """Drawn here: a dark grey desk filling the frame, lit from the top right (its lightness falls off
    smoothly, with no edge, to the left and the bottom), a white sheet printed with bars, discs and lines from
    its middle down past the bottom edge, and a sticky note, a pen and a mug on the desk beside the sheet."""
    rng = np.random.default_rng(seed)
    h, w = 600, 900
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    light = 0.45 + 1.1 * (xx / w + (1 - yy / h)) / 2
    img = np.array((80, 78, 76), np.float32) * light[..., None]
    x0, x1, y0 = 280, 620, 110
    img[y0:, x0:x1] = (238, 240, 240)
    for i, c in enumerate([(200, 120, 40), (40, 60, 210), (40, 190, 220), (60, 170, 60)]):
        cx = x0 + 50 + 80 * i
        cv2.rectangle(img, (cx - 15, y0 + 60), (cx + 15, y0 + 160), c, -1, cv2.LINE_AA)
        cv2.circle(img, (cx, y0 + 250), 28, c, -1, cv2.LINE_AA)
    for i in range(8):
        cv2.line(img, (x0 + 30, y0 + 330 + 18 * i), (x1 - 30, y0 + 330 + 18 * i), (90, 90, 90), 2, cv2.LINE_AA)
    cv2.rectangle(img, (700, 110), (820, 230), (150, 235, 240), -1, cv2.LINE_AA)  # a sticky note
    cv2.rectangle(img, (660, 410), (800, 428), (190, 70, 30), -1, cv2.LINE_AA)  # a pen
    cv2.circle(img, (150, 180), 45, (40, 40, 190), -1, cv2.LINE_AA)  # a mug
    img += rng.normal(0, 2.5, img.shape)
    return np.clip(cv2.GaussianBlur(img, (0, 0), 1.0), 0, 255).astype(np.uint8)


def test_a_printed_sheet_on_a_shaded_desk_is_not_the_desk():
    # the shading cuts the desk into a lighter and a darker region, each smaller than the sheet, whose print
    # counts as objects; the two meet without an edge, so they are one surface, which fills the frame (before
    # that merge the sheet was chosen and nothing beside it was searched: pexels_669615, issue 33)
    assert desk_region(_sheet_on_shaded_desk()) is None


def _sheet_at_the_centre() -> np.ndarray:
    """Drawn here: a dark desk filling the frame and a white sheet over most of its centre, three discs
    printed on the sheet."""
    rng = np.random.default_rng(0)
    img = np.full((600, 900, 3), (60, 58, 56), np.float32)
    img[90:560, 220:680] = (238, 240, 240)
    for i, c in enumerate([(200, 120, 40), (40, 60, 210), (40, 190, 220)]):
        cv2.circle(img, (300 + 150 * i, 300), 40, c, -1, cv2.LINE_AA)
    img += rng.normal(0, 2.5, img.shape)
    return np.clip(cv2.GaussianBlur(img, (0, 0), 1.0), 0, 255).astype(np.uint8)


def test_a_sheet_a_detector_boxed_is_not_where_the_desk_colour_is_learnt():
    img = _sheet_at_the_centre()
    # the sheet fills the view's centre, whose samples count most: alone, the desk's model is the sheet's white
    lab = lab_float(img)
    assert desk_model(lab)[20, 20, 0] > 80
    # a detector's box round the sheet (a "book") makes its region an object's
    inside = object_regions(img, [(210, 80, 690, 570)])
    assert inside is not None and inside[95, 225] and inside[300, 250] and not inside[20, 20]
    assert 0.35 < inside.mean() < 0.45
    assert desk_model(lab, surface=~inside)[20, 20, 0] < 35  # learnt outside it: the dark desk
    # no box, or a box where no large region lies (a mug on the desk), changes nothing
    assert object_regions(img, []) is None
    assert object_regions(img, [(700, 50, 880, 200)]) is None
    # a box over most of the frame is no object's (the table itself)
    assert object_regions(img, [(0, 0, 900, 600)]) is None


def test_shades_merge_though_the_lighter_one_rings_bright_cards_on_the_darker():
    from deskorg.perceive.region import _shading_merged

    # small-copy units: a dark desk whose lightness ramps 28 -> 42 with no edge (k-means cut it at x = 85), and
    # four white cards on the darker shade, each ringed (2 px) with in-between colour of the lighter shade's
    # cluster, as the blur leaves it: most of the two shades' border is the cards' edge
    h, w = 120, 160
    light = (28 + 14 * np.clip((np.arange(w) - 70) / 30.0, 0, 1))[None, :].repeat(h, 0).astype(np.float32)
    ids = (np.arange(w)[None, :] >= 85).repeat(h, 0).astype(np.uint8)
    for y0 in (10, 65):
        for x0 in (8, 38):
            light[y0 - 2:y0 + 47, x0 - 2:x0 + 22], ids[y0 - 2:y0 + 47, x0 - 2:x0 + 22] = 42, 1
            light[y0:y0 + 45, x0:x0 + 20], ids[y0:y0 + 45, x0:x0 + 20] = 92, 2
    lab = cv2.GaussianBlur(np.stack([light, np.zeros_like(light), np.zeros_like(light)], axis=2), (0, 0), 1.0)
    out = _shading_merged(ids, lab)
    assert out[60, 5] == out[60, 150] and out[30, 15] != out[60, 5]  # one desk; the cards stay apart
    # a real edge between the two (a darker desk on a lighter floor) keeps them apart
    step = np.where(np.arange(w)[None, :] >= 85, 42.0, 28.0).repeat(h, 0).astype(np.float32)
    lab2 = cv2.GaussianBlur(np.stack([step, np.zeros_like(step), np.zeros_like(step)], axis=2), (0, 0), 1.0)
    flat = (np.arange(w)[None, :] >= 85).repeat(h, 0).astype(np.uint8)
    assert len(np.unique(_shading_merged(flat, lab2))) == 2


def test_a_desk_filling_the_frame_has_no_region():
    p = synth_photo(6, seed=3)
    h, w = p.image.shape[:2]
    assert desk_region(p.image[int(0.15 * h):int(0.9 * h), int(0.12 * w):int(0.88 * w)]) is None


def test_a_table_the_detector_sees_filling_the_photo_stops_the_region_search():
    from deskorg.perceive.detector import BoxDetection
    from deskorg.perceive.photo import TABLE_FILLS, TABLE_SCORE, _desk_and_view, _table_fills

    img, _ = _hand_drawn(0.6, seed=2)
    h, w = img.shape[:2]
    table = BoxDetection((0.0, 0.0, w - 1.0, h - 1.0), TABLE_SCORE, "dining table", 60)
    assert _table_fills([table], (h, w))
    assert not _table_fills([BoxDetection(table.box, TABLE_SCORE - 0.01, "dining table", 60)], (h, w))
    assert not _table_fills([BoxDetection(table.box, 0.9, "laptop", 63)], (h, w))
    small = (0.0, 0.0, w * (TABLE_FILLS ** 0.5) * 0.95, h * (TABLE_FILLS ** 0.5) * 0.95)
    assert not _table_fills([BoxDetection(small, 0.9, "dining table", 60)], (h, w))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        how, _, _, _, _, region = _desk_and_view(img, Desk(1.6, 1.2), None, "x", None)
        assert how == "region" and region is not None  # the wall is found beside the desk ...
        how, _, _, _, _, region = _desk_and_view(img, Desk(1.6, 1.2), None, "x", None, boxes=[table])
    assert how in ("frame", "bounded") and region is None  # ... unless a table fills the photo


def test_perceive_reads_only_the_desk_beside_a_wall():
    img, centres = _hand_drawn(0.6, seed=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = perceive(img, Desk(1.6, 1.2))
    info = s.extra["perception"]
    assert info["desk"] == "region"
    assert s.k == len(centres)
    assert sorted(o.color for o in s.objects) == ["blue", "green", "red", "yellow"]


@pytest.mark.parametrize("seed", [0, 1, 3, 5])
def test_drawn_room_photos_are_read_on_the_desk(seed):
    r = synth_room_photo(6, seed=seed)
    assert 0.2 < r.desk_share < 0.65
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = perceive(r.image, r.scene.desk)
    assert s.extra["perception"]["desk"] == "region"
    # every reported object lies on the desk: its centre, drawn back, inside the desk's true outline
    from deskorg.perceive import desk_view

    info = s.extra["perception"]
    view = desk_view(np.asarray(info["corners"], float), s.desk, info["px_per_m"])
    quad = np.round(r.corners).astype(np.float32)
    for o in s.objects:
        x, y = view.desk_to_image([(o.x, o.y)])[0]
        assert cv2.pointPolygonTest(quad, (float(x), float(y)), False) >= 0
    assert s.k >= len(r.boxes)


def test_room_photos_are_reproducible_and_checked():
    a, b = synth_room_photo(4, seed=5), synth_room_photo(4, seed=5)
    assert np.array_equal(a.image, b.image) and a.boxes == b.boxes
    assert not np.array_equal(a.image, synth_room_photo(4, seed=6).image)
    with pytest.raises(InputError, match="desk_share"):
        synth_room_photo(4, desk_share=0.95)


def test_the_cli_says_the_desk_was_chosen_as_a_region(tmp_path):
    from click.testing import CliRunner

    from deskorg.cli import main
    from deskorg.core.scenefile import read_scenes

    img, centres = _hand_drawn(0.6, seed=2)
    cv2.imwrite(str(tmp_path / "room.png"), img)
    r = CliRunner().invoke(main, ["perceive", str(tmp_path / "room.png"), "--desk-size", "1.6x1.2", "-o",
                                  str(tmp_path / "s.jsonl")])
    assert r.exit_code == 0, r.output
    assert "region among other surfaces" in r.output and "the desk was taken to be the region" in r.output
    (scene,) = read_scenes(tmp_path / "s.jsonl")
    assert scene.extra["perception"]["desk"] == "region" and scene.k == len(centres)
