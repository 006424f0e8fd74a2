"""The fusion of detector boxes with the segmenter's segments (deskorg.perceive.fuse), on hand-made masks and boxes."""

from __future__ import annotations

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from deskorg.errors import InputError  # noqa: E402
from deskorg.perceive.fuse import DESK_NAMES, NOT_ON_DESK, FuseParams, ViewBox, box_in_view, fuse  # noqa: E402
from deskorg.perceive.segment import segmentation  # noqa: E402

PX = 1000.0  # pixels per metre: 1 mm per pixel
SHAPE = (400, 600)


def rect(x0, y0, x1, y1, shape=SHAPE) -> np.ndarray:
    m = np.zeros(shape, bool)
    m[y0:y1, x0:x1] = True
    return m


def box(x0, y0, x1, y1, score=0.6, label="cup") -> ViewBox:
    return ViewBox(np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], float), score, label)


def bbox(m):
    ys, xs = np.nonzero(m)
    return xs.min(), ys.min(), xs.max() + 1, ys.max() + 1


def test_a_box_splits_a_merged_blob():
    # a mug pressed against a notebook of its colour: one segment; the detector boxes the mug
    blob = rect(100, 100, 300, 200) | rect(300, 130, 340, 170)
    out = fuse([(blob, 0.9)], [box(298, 128, 342, 172, label="cup")], blob, PX)
    assert len(out) == 2
    mug = next(o for o in out if o.name == "mug")
    assert mug.how == "split" and abs(int(mug.mask.sum()) - 40 * 40) < 300
    rest = next(o for o in out if o is not mug)
    assert rest.name is None and bbox(rest.mask)[2] <= 302  # the notebook keeps its own outline
    # without the detection the blob stays one object
    assert len(fuse([(blob, 0.9)], [], blob, PX)) == 1


def test_a_box_trims_a_segment_a_little_larger_than_it():
    # a cube with a pen pressed against it: one segment whose box is too loose to match the cube's (IoU 0.4),
    # though the cube's box holds most of it; the box's part is the cube, the pen stays an object
    cube, pen = rect(100, 100, 140, 140), rect(140, 115, 200, 125)
    out = fuse([(cube | pen, 0.9)], [box(100, 100, 140, 140, label="cup")], cube | pen, PX)
    assert len(out) == 2
    mug = next(o for o in out if o.name == "mug")
    assert mug.how == "split" and np.allclose(bbox(mug.mask), (100, 100, 140, 140), atol=1)
    rest = next(o for o in out if o is not mug)
    assert rest.name is None and bbox(rest.mask)[0] >= 140 and abs(int(rest.mask.sum()) - int(pen.sum())) < 100
    # a stub too thin and small to be an object (a cable's end) is cut off the cube
    stub = rect(140, 118, 200, 122)
    (mug,) = fuse([(cube | stub, 0.9)], [box(100, 100, 140, 140, label="cup")], cube | stub, PX)
    assert mug.name == "mug" and np.allclose(bbox(mug.mask), (100, 100, 140, 140), atol=1)
    # a box the segment matches (IoU 0.5 or more) names it and leaves its outline as it is
    nub = rect(140, 115, 160, 125)
    (mug,) = fuse([(cube | nub, 0.9)], [box(100, 100, 140, 140, label="cup")], cube | nub, PX)
    assert mug.how == "matched" and mug.mask.sum() == (cube | nub).sum()


def test_a_second_box_over_a_found_objects_open_inside_adds_nothing():
    # glasses' frame (a ring) found and matched; a second, looser box over one lens holds mostly the desk seen
    # through the ring: the inside of an object already found, not an object of its own
    ring = rect(100, 100, 200, 200) & ~rect(108, 108, 192, 192)
    boxes = [box(100, 100, 200, 200, score=0.6, label="kite"), box(120, 120, 215, 215, score=0.5, label="scissors")]
    (glasses,) = fuse([(ring, 0.9)], boxes, ring, PX)
    assert glasses.how == "matched" and glasses.mask.sum() == ring.sum()
    # without the rule (interior 1: off) the second box adds the lens as an object
    assert len(fuse([(ring, 0.9)], boxes, ring, PX, FuseParams(interior=1.0))) == 2
    # a box beside the ring, outside its outline, still adds its object
    out = fuse([(ring, 0.9)], boxes[:1] + [box(260, 100, 330, 170, score=0.5, label="cell phone")], ring, PX)
    assert sorted(o.how for o in out) == ["added", "matched"]


def test_a_faint_segment_no_detection_touched_is_dropped():
    # mostly within the desk's own colour spread (score 0.3) and confirmed by no box: a sheen, not an object
    faint, clear = rect(100, 100, 160, 160), rect(300, 100, 360, 160)
    out = fuse([(faint, 0.3), (clear, 0.9)], [], faint | clear, PX)
    assert [bbox(o.mask) for o in out] == [bbox(clear)]
    # a detection that matches it keeps it, named
    (mouse, _) = sorted(fuse([(faint, 0.3), (clear, 0.9)], [box(100, 100, 160, 160, label="mouse")], faint | clear,
                             PX), key=lambda o: bbox(o.mask))
    assert mouse.name == "mouse" and mouse.how == "matched"
    # keep_score 0 keeps every segment the segmenter reported
    assert len(fuse([(faint, 0.3), (clear, 0.9)], [], faint | clear, PX, FuseParams(keep_score=0.0))) == 2


def test_a_box_adds_an_object_the_segmenter_did_not_report():
    fg = rect(50, 50, 150, 120) | rect(400, 200, 460, 260)  # the second piece was not reported (a large piece...)
    seg = [(rect(50, 50, 150, 120), 0.9)]
    out = fuse(seg, [box(395, 195, 465, 265, score=0.5, label="cell phone")], fg, PX)
    assert len(out) == 2
    phone = next(o for o in out if o.how == "added")
    assert phone.name == "phone" and bbox(phone.mask) == (395, 195, 466, 266)  # a desk class: its box
    # a box with too few edges in it to stand for an object by itself places it from the foreground
    plain = np.zeros(SHAPE, bool)
    out = fuse(seg, [box(395, 195, 465, 265, score=0.5, label="kite")], fg, PX, edges=plain)
    (added,) = [o for o in out if o.how == "added"]
    assert added.name is None and bbox(added.mask) == (400, 200, 460, 260)
    # ... where the foreground fills enough of the box
    thin = rect(50, 50, 150, 120) | rect(400, 200, 420, 210)
    assert len(fuse(seg, [box(395, 195, 465, 265, score=0.5, label="kite")], thin, PX, edges=plain)) == 1


def test_a_confident_box_with_edges_in_it_becomes_an_object_by_itself():
    # a white keyboard on a white desk: no foreground at all where the detector sees it, but its keys' edges
    fg = np.zeros(SHAPE, bool)
    keys = np.zeros(SHAPE, bool)
    keys[100:220:10, 100:400] = True  # one edge row in ten: 10% of the box
    keys[100:220, 100:400:10] = True
    out = fuse([], [box(100, 100, 400, 220, score=0.45, label="keyboard")], fg, PX, edges=keys)
    assert len(out) == 1 and out[0].name == "keyboard" and bbox(out[0].mask) == (100, 100, 401, 221)
    assert out[0].how == "added" and out[0].extra["box"] is True
    # over plain desk (no edges), or below box_score, nothing is made from nothing
    assert fuse([], [box(100, 100, 400, 220, score=0.45, label="keyboard")], fg, PX, edges=fg) == []
    assert fuse([], [box(100, 100, 400, 220, score=0.45, label="keyboard")], fg, PX, FuseParams(box_score=0.5),
                edges=keys) == []
    # a class that names no desk object places it all the same, unnamed
    (kite,) = fuse([], [box(100, 100, 400, 220, score=0.45, label="kite")], fg, PX, edges=keys)
    assert kite.name is None
    # a round class's footprint is the disc its box holds
    (cup,) = fuse([], [box(100, 100, 180, 180, score=0.45, label="cup")], fg, PX)
    assert abs(int(cup.mask.sum()) - np.pi * 40 ** 2) < 150
    # a white mug's coffee, the one segment inside its box, grows to the mug; a segment filling most of a loose
    # box stays as it is
    coffee = rect(120, 120, 160, 160)
    (mug,) = fuse([(coffee, 0.9)], [box(100, 100, 180, 180, score=0.45, label="cup")], coffee, PX)
    assert mug.how == "grown" and mug.mask.sum() > 3 * coffee.sum()
    block = rect(105, 105, 175, 170)
    (same,) = fuse([(block, 0.9)], [box(100, 100, 200, 220, score=0.45, label="kite")], block, PX)
    assert same.how == "segment" and same.mask.sum() == block.sum()


def test_classes_not_on_a_desk_change_nothing():
    seg = [(rect(100, 100, 200, 200), 0.9), (rect(300, 100, 360, 300), 0.8)]
    fg = seg[0][0] | seg[1][0] | rect(450, 50, 550, 350)  # an arm reaching in
    for label in ("person", "dining table", "chair", "tv"):
        assert label in NOT_ON_DESK
        out = fuse(seg, [box(440, 40, 560, 360, score=0.9, label=label), box(0, 0, 600, 400, score=0.9, label=label)],
                   fg, PX)
        assert [(o.how, o.name) for o in out] == [("segment", None)] * 2
    assert "person" not in DESK_NAMES


def test_a_cable_stays_out_of_a_box_over_it():
    # a drawn desk with a mouse and its cable: the segmenter's foreground has no cable, and the cable's own
    # edges are no evidence, so a box the detector draws over the cable makes no object of it
    from deskorg.perceive.fuse import edge_map

    top = np.full((400, 600, 3), (150, 170, 190), np.uint8)
    cv2.rectangle(top, (80, 150), (140, 250), (40, 40, 40), cv2.FILLED)  # the mouse
    cv2.line(top, (140, 200), (590, 120), (30, 30, 30), 3)  # its cable, 3 mm wide, running off the desk
    seg = segmentation(top, PX)
    assert len(seg.objects) == 1 and not seg.foreground[100:140, 300:560].any() and seg.thin[100:180, 300:560].any()
    edges = edge_map(top, PX)
    cable_box = box(300, 120, 480, 180, score=0.8, label="tie")
    assert edges[120:180, 300:480].mean() > 0.1  # its edges alone would pass for an object's
    out = fuse(seg.objects, [cable_box], seg.foreground, PX, edges=edges, thin=seg.thin)
    assert len(out) == 1 and out[0].how == "segment"
    # the mouse's own box names it
    out = fuse(seg.objects, [box(78, 148, 142, 252, score=0.8, label="mouse")], seg.foreground, PX, edges=edges,
               thin=seg.thin)
    assert [(o.how, o.name) for o in out] == [("matched", "mouse")]


def test_a_confident_box_joins_the_pieces_of_one_object():
    # a laptop seen as its dark keyboard and its screen's frame, a gap of desk colour between them
    a, b = rect(100, 100, 400, 180), rect(100, 190, 400, 300)
    seg = [(a, 0.9), (b, 0.9)]
    on = FuseParams(merge_score=0.4)
    out = fuse(seg, [box(98, 98, 402, 302, score=0.5, label="laptop")], a | b, PX, on)
    assert len(out) == 1 and out[0].name == "laptop" and out[0].how == "merged"
    assert bbox(out[0].mask) == (98, 98, 403, 303)
    # under merge_score (by default 1: off) the pieces stay apart, the better one named
    out = fuse(seg, [box(98, 98, 402, 302, score=0.5, label="laptop")], a | b, PX)
    assert sorted((o.how, o.name) for o in out) == [("matched", "laptop"), ("segment", None)]
    assert len(fuse(seg, [box(98, 98, 402, 302, score=0.3, label="laptop")], a | b, PX, on)) == 2
    # a small thing inside a box (a pen on a keyboard) is not part of it
    pen = rect(120, 110, 260, 118)
    out = fuse([(pen, 0.9)], [box(100, 100, 400, 300, score=0.5, label="keyboard")], pen, PX)
    assert sorted(o.how for o in out) == ["added", "segment"]  # the keyboard (its box), the pen
    assert next(o for o in out if o.how == "segment").mask.sum() == pen.sum()


def test_names_follow_the_score_and_the_footprint():
    pen = rect(100, 200, 300, 212)  # a straight, convex stroke
    out = fuse([(pen, 0.9)], [box(98, 198, 302, 214, score=0.6, label="scissors")], pen, PX)
    assert [(o.how, o.name) for o in out] == [("matched", None)]  # an overhead pen, often seen as scissors
    scissors = rect(100, 100, 200, 112) | rect(100, 100, 112, 200)  # open: not convex
    out = fuse([(scissors, 0.9)], [box(98, 98, 202, 202, score=0.6, label="scissors")], scissors, PX)
    assert out[0].name == "scissors"
    mug = rect(300, 100, 360, 160)
    assert fuse([(mug, 0.9)], [box(298, 98, 362, 162, score=0.35, label="cup")], mug, PX)[0].name is None
    assert fuse([(mug, 0.9)], [box(298, 98, 362, 162, score=0.45, label="cup")], mug, PX)[0].name == "mug"
    assert fuse([(mug, 0.9)], [box(298, 98, 362, 162, score=0.2, label="cup")], mug, PX)[0].how == "segment"


def test_segments_no_box_touches_are_kept_and_sizes_are_checked():
    seg = [(rect(10, 10, 60, 60), 0.7), (rect(100, 100, 300, 120), 0.95)]
    out = fuse(seg, [], seg[0][0] | seg[1][0], PX)
    assert [o.extra["score"] for o in out] == [0.95, 0.7]  # largest first
    with pytest.raises(InputError, match="segment 0: mask of shape"):
        fuse([(np.zeros((10, 10), bool), 0.5)], [], np.zeros(SHAPE, bool), PX)
    with pytest.raises(InputError, match="FuseParams.min_score"):
        FuseParams(min_score=1.5)


def test_box_in_view_maps_the_four_corners():
    h = np.array([[2.0, 0, 10], [0, 2.0, 20], [0, 0, 1]])
    q = box_in_view((1, 2, 3, 4), h)
    assert np.allclose(q, [(12, 24), (16, 24), (16, 28), (12, 28)])


def test_a_box_at_the_frame_mostly_off_the_desk_region_changes_nothing():
    # a chair cut by the photo's bottom edge, outside the desk's region, seen as a "bowl"
    region = rect(0, 0, 600, 300)
    chair = box(0, 320, 150, 400, score=0.6, label="bowl")
    edges = np.ones(SHAPE, bool)
    assert fuse([], [chair], np.zeros(SHAPE, bool), PX, edges=edges, within=region) == []
    # the same box away from the frame is an object (the region may have missed a sheet of paper on the desk)
    inner = box(200, 310, 300, 380, score=0.6, label="bowl")
    assert len(fuse([], [inner], np.zeros(SHAPE, bool), PX, edges=edges, within=region)) == 1
    # and a box mostly inside the region, cut by the frame, too (a laptop the photo cuts off)
    laptop = box(0, 100, 200, 300, score=0.6, label="laptop")
    (o,) = fuse([], [laptop], np.zeros(SHAPE, bool), PX, edges=edges, within=region)
    assert o.name == "laptop"


def test_perceive_refuses_an_unknown_detector():
    from deskorg.errors import PerceptionError
    from deskorg.perceive import perceive
    from deskorg.perceive.synth import synth_photo

    p = synth_photo(2, seed=1)
    with pytest.raises(PerceptionError, match="detector 'yolo': expected one of auto, nanodet, builtin"):
        perceive(p.image, p.scene.desk, p.corners, detector="yolo")
