"""COCO instance masks as detectors write them: RLE (compressed and counts), polygons, dataset files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra.numpy import arrays  # noqa: E402

from deskorg.perceive import desk_view, load_detections, perceive  # noqa: E402
from deskorg.perceive.coco import (
    DetectionError,
    decode_rle,
    encode_rle,
    mask_to_counts,
    rle_decode_counts,
    rle_encode_counts,
)
from deskorg.perceive.synth import synth_photo  # noqa: E402

# --- the RLE codec ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("lo, hi, counts", [
    # reference strings written by pycocotools.mask.encode for a 25x25 mask with [lo:hi, lo:hi] set
    (0, 5, "05d00000000d?"), (5, 10, "R45d00000000b;"), (20, 25, "X`05d00000000"),
])
def test_rle_matches_pycocotools_reference_strings(lo, hi, counts):
    m = np.zeros((25, 25), bool)
    m[lo:hi, lo:hi] = True
    assert encode_rle(m) == {"size": [25, 25], "counts": counts}
    assert np.array_equal(decode_rle({"size": [25, 25], "counts": counts}), m)


def test_uncompressed_counts_are_column_major_zeros_first():
    m = np.array([[0, 1], [1, 1]], bool)  # column-major: 0, 1, 1, 1
    assert mask_to_counts(m) == [1, 3]
    assert mask_to_counts(np.ones((2, 2), bool)) == [0, 4]
    assert np.array_equal(decode_rle({"size": [2, 2], "counts": [1, 3]}), m)
    assert rle_encode_counts([5, 2, 2, 2, 5]) == "52203"


@settings(max_examples=60, deadline=None)
@given(arrays(np.bool_, st.tuples(st.integers(1, 30), st.integers(1, 30))))
def test_rle_round_trips_any_mask(m):
    for compressed in (True, False):
        rle = json.loads(json.dumps(encode_rle(m, compressed)))  # through JSON, as a file would carry it
        assert np.array_equal(decode_rle(rle), m)
    assert rle_decode_counts(rle_encode_counts(mask_to_counts(m))) == mask_to_counts(m)


def test_bad_rle_is_an_error():
    with pytest.raises(ValueError, match="sum to 5, expected height x width = 2 x 3 = 6"):
        decode_rle({"size": [2, 3], "counts": [2, 3]})
    with pytest.raises(ValueError, match="character"):
        rle_decode_counts("05\x7f")


# --- detections files as detectors write them -------------------------------------------------------------


@pytest.fixture(scope="module")
def photo():
    p = synth_photo(8, seed=21)
    view = desk_view(p.corners, p.scene.desk)
    h, w = p.image.shape[:2]
    masks = []
    for o in p.scene.objects:
        pts = view.desk_to_image(o.polygon)
        m = np.zeros((h, w), np.uint8)
        cv2.fillPoly(m, [np.round(pts * 16).astype(np.int32)], 1, cv2.LINE_8, shift=4)
        masks.append(m.astype(bool))
    return p, masks


def _bbox(m):
    ys, xs = np.nonzero(m)
    return [float(xs.min()), float(ys.min()), float(xs.max() - xs.min() + 1), float(ys.max() - ys.min() + 1)]


def _polygon(m):
    cs, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return [[round(float(v), 2) for v in c.reshape(-1)] for c in cs if len(c) >= 3]


def _check(p, scene, names=None):
    assert scene.k == p.scene.k
    for t, o in zip(p.scene.objects, scene.objects):  # detections keep the file's order
        assert math.hypot(o.x - t.x, o.y - t.y) < 0.01
        assert (o.color, o.shape) == (t.color, t.shape), (t.name, o.extra)
        assert o.name == (names[t.id] if names else f"object {o.id[1:]}")


def test_detectron2_results_with_compressed_rle(photo, tmp_path):
    p, masks = photo
    res = [{"image_id": 0, "category_id": i + 1, "bbox": _bbox(m), "score": 0.99 - 0.01 * i,
            "segmentation": encode_rle(np.asfortranarray(m))} for i, m in enumerate(masks)]
    res.append({"image_id": 0, "category_id": 1, "bbox": [0, 0, 5, 5], "score": 0.2,  # below --min-score
                "segmentation": encode_rle(np.pad(np.ones((5, 5), bool), ((0, 745), (0, 995))))})
    f = tmp_path / "coco_instances_results.json"
    f.write_text(json.dumps(res))
    cats = {i + 1: o.name for i, o in enumerate(p.scene.objects)}
    scene = perceive(p.image, p.scene.desk, p.corners, detections=f, categories=cats)
    _check(p, scene, {o.id: o.name for o in p.scene.objects})
    assert scene.extra["perception"]["detector"] == "coco"
    assert scene.objects[0].extra["score"] == 0.99 and scene.objects[0].extra["category_id"] == 1


def test_yolo_style_polygons(photo, tmp_path):
    p, masks = photo
    res = [{"image_id": "photo", "category_id": 0, "score": 0.9, "segmentation": _polygon(m)} for m in masks]
    f = tmp_path / "predictions.json"
    f.write_text(json.dumps(res))
    _check(p, perceive(p.image, p.scene.desk, p.corners, detections=str(f)))


def test_dataset_file_with_uncompressed_counts_several_images_and_an_off_desk_mask(photo, tmp_path):
    p, masks = photo
    anns = [{"id": i, "image_id": 7, "category_id": 3, "iscrowd": 1,
             "segmentation": {"size": list(m.shape), "counts": mask_to_counts(m)}} for i, m in enumerate(masks)]
    floor = np.zeros(masks[0].shape, bool)
    floor[5:40, 5:40] = True  # on the floor, outside the desk
    anns.append({"id": 99, "image_id": 7, "category_id": 3, "segmentation": encode_rle(floor)})
    anns.append({"id": 100, "image_id": 8, "category_id": 3, "segmentation": encode_rle(masks[0])})
    data = {"images": [{"id": 7, "file_name": "imgs/desk.png"}, {"id": 8, "file_name": "other.png"}],
            "categories": [{"id": 3, "name": "thing"}], "annotations": anns}
    f = tmp_path / "instances.json"
    f.write_text(json.dumps(data))
    scene = perceive(p.image, p.scene.desk, p.corners, detections=f, source="desk.png")  # the file name picks image 7
    assert scene.k == p.scene.k and all(o.name == "thing" for o in scene.objects)
    assert scene.extra["perception"]["skipped"] == [{"detection": len(masks), "reason": "not on the desk"}]
    assert perceive(p.image, p.scene.desk, p.corners, detections=f, image_id=8).k == 1
    with pytest.raises(DetectionError, match=r"detections for 2 images \(image_id 7, 8\); choose one"):
        perceive(p.image, p.scene.desk, p.corners, detections=f)
    with pytest.raises(DetectionError, match="no detection has image_id 9"):
        perceive(p.image, p.scene.desk, p.corners, detections=f, image_id=9)


def test_bad_detections_name_the_file_the_detection_and_the_value(tmp_path):
    hw = (750, 1000)
    ok = encode_rle(np.pad(np.ones((10, 10), bool), ((100, 640), (100, 890))))
    bad = [
        {"image_id": 1, "segmentation": ok},
        {"image_id": 1, "segmentation": {"size": [480, 640], "counts": "05d00"}},
        {"image_id": 1, "segmentation": [[10, 10, 1200.5, 40, 30, 60]]},
        {"image_id": 1, "score": "high", "segmentation": ok},
        {"image_id": 1},
        {"image_id": 1, "segmentation": {"size": [750, 1000], "counts": [5, 5]}},
        {"image_id": 1, "segmentation": [[1, 2, 3]]},
    ]
    f = tmp_path / "dets.json"
    f.write_text(json.dumps(bad))
    with pytest.raises(DetectionError) as e:
        load_detections(f, hw)
    msg = str(e.value)
    assert "6 problems" in msg
    assert f"{f}: detection 1: segmentation RLE size [480, 640] (height, width) does not match" in msg
    assert "outside the image" in msg
    assert "detection 2: segmentation polygon point (1200.5, 40) is outside the 1000x750 photo" in msg
    assert "detection 3: score \"high\" is not a number" in msg
    assert "detection 4: segmentation is missing" in msg
    assert "detection 5: segmentation RLE run lengths sum to 10" in msg
    assert "detection 6: segmentation polygon [1, 2, 3] is not a flat list" in msg
    (tmp_path / "broken.json").write_text('[{"image_id": 1,\n "segmentation": ]')
    with pytest.raises(DetectionError, match=r"broken.json:2: not valid JSON"):
        load_detections(tmp_path / "broken.json", hw)
    with pytest.raises(DetectionError, match="missing.json: file not found"):
        load_detections(tmp_path / "missing.json", hw)
    with pytest.raises(DetectionError, match="without an 'annotations' list"):
        load_detections({"predictions": []}, hw)


def test_every_problem_of_every_detection_comes_in_one_error():
    hw = (750, 1000)
    ok = encode_rle(np.pad(np.ones((10, 10), bool), ((100, 640), (100, 890))))
    dets = [
        {"image_id": 1, "score": "high", "category_id": [3],
         "segmentation": [[10, 10, 1200.5, 40, 30, 60], [1, 2, 3], [5, 5, 6, 6, 7, 900]]},
        {"image_id": 1, "score": None, "segmentation": {"size": [480, 640], "counts": 7}},
        {"image_id": 1, "score": 0.9, "segmentation": ok},
    ]
    with pytest.raises(DetectionError) as e:
        load_detections(dets, hw)
    assert e.value.problems == [
        '<detections>: detection 0: score "high" is not a number, expected a confidence such as 0.9',
        "<detections>: detection 0: category_id [3] is not an integer or string id",
        "<detections>: detection 0: segmentation polygon point (1200.5, 40) is outside the 1000x750 photo",
        "<detections>: detection 0: segmentation polygon [1, 2, 3] is not a flat list of at least 3 x, y pairs",
        "<detections>: detection 0: segmentation polygon point (7, 900) is outside the 1000x750 photo",
        "<detections>: detection 1: segmentation RLE size [480, 640] (height, width) does not match the photo's "
        "[750, 1000]: the mask lies outside the image",
        "<detections>: detection 1: segmentation RLE counts is neither a compressed string nor a list of run lengths",
    ]
    # the good detection alone loads
    assert [d.index for d in load_detections(dets[2:], hw)] == [0]


def test_non_object_detections_are_reported_with_the_image_choice_problem():
    dets = [5, {"image_id": 7, "segmentation": [[1, 1, 5, 1, 5, 5]]}, {"image_id": 8}]
    with pytest.raises(DetectionError) as e:
        load_detections(dets, (10, 10))
    assert len(e.value.problems) == 2
    assert "detection 0 is 5, expected a JSON object" in e.value.problems[0]
    assert "detections for 2 images" in e.value.problems[1]
