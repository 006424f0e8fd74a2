"""The overlay's labels: placed so that they do not hide each other (issue 32)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deskorg.perceive.labels import place_labels


def _overlaps(a, b) -> bool:
    return min(a[2], b[2]) > max(a[0], b[0]) and min(a[3], b[3]) > max(a[1], b[1])


def test_a_label_with_room_stays_on_its_anchor():
    (box,) = place_labels([(100, 80)], [(60, 20)], 400, 300)
    assert box == (70, 70, 130, 90)


def test_crowded_labels_move_apart_and_stay_in_the_picture():
    # twelve objects within a few pixels of each other: every label would sit on the same spot
    anchors = [(200 + 3 * (i % 4), 150 + 3 * (i // 4)) for i in range(12)]
    boxes = place_labels(anchors, [(70, 24)] * 12, 640, 480)
    assert len(boxes) == 12
    for a, b in itertools.combinations(boxes, 2):
        assert not _overlaps(a, b), (a, b)
    assert all(0 <= x0 and 0 <= y0 and x1 <= 640 and y1 <= 480 for x0, y0, x1, y1 in boxes)


def test_a_label_at_the_picture_edge_is_pulled_inside():
    (box,) = place_labels([(2, 2)], [(50, 20)], 300, 200)
    assert box[0] >= 0 and box[1] >= 0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(100, 900), st.floats(100, 650)), min_size=1, max_size=15),
       st.floats(20, 90), st.floats(10, 30))
def test_labels_never_overlap_while_the_picture_has_room(anchors, w, h):
    boxes = place_labels(anchors, [(w, h)] * len(anchors), 1000, 750)
    for a, b in itertools.combinations(boxes, 2):
        assert not _overlaps(a, b), (a, b)


def test_mismatched_lengths_are_a_bug_not_a_silent_truncation():
    with pytest.raises(ValueError):
        place_labels([(1, 1), (2, 2)], [(5, 5)], 100, 100)


def test_the_overlay_of_a_crowded_desk_draws_every_label_apart():
    cv2 = pytest.importorskip("cv2")
    from deskorg.core.domain import Desk, DeskObject, Scene
    from deskorg.perceive import overlay

    img = np.full((450, 800, 3), 180, np.uint8)
    corners = [[0, 449], [799, 449], [799, 0], [0, 0]]
    # eight small objects 2 cm apart in a row: their labels (~10 cm wide at this scale) cannot stay on them
    objs = tuple(DeskObject(id=f"o{i}", name=f"object {i}", color="red", shape="cube", size="small",
                            x=-0.08 + 0.02 * i, y=0.0, w=0.01, d=0.01,
                            polygon=((-0.085 + 0.02 * i, -0.005), (-0.075 + 0.02 * i, -0.005),
                                     (-0.075 + 0.02 * i, 0.005), (-0.085 + 0.02 * i, 0.005)))
                 for i in range(8))
    scene = Scene(scene="crowd", objects=objs, desk=Desk(1.6, 0.9),
                  extra={"perception": {"corners": corners, "px_per_m": 500.0}})
    out = overlay(img, scene)
    # label boxes are white: count the separate white boxes drawn
    white = np.all(out == 255, axis=2).astype(np.uint8)
    n, _, stats, _ = cv2.connectedComponentsWithStats(white)
    boxes = [s for s in stats[1:] if s[4] > 200]
    assert len(boxes) == 8, [tuple(s) for s in boxes]


def test_a_label_avoids_covering_another_object_where_it_can():
    # label 0's own spot covers object 1 (whose extent is given); its own object is no obstacle
    anchors = [(100, 100), (100, 100)]
    extents = [(95, 95, 105, 105), (60, 85, 140, 115)]
    boxes = place_labels(anchors[:1], [(60, 20)], 400, 300, obstacles=extents[:1])
    assert boxes[0] == (70, 90, 130, 110)  # no other object: it stays on its anchor
    (box, _) = place_labels(anchors, [(60, 20), (10, 10)], 400, 300, obstacles=extents)
    x0, y0, x1, y1 = box
    assert not (min(x1, 140) > max(x0, 60) and min(y1, 115) > max(y0, 85)), box
