"""The real-photo benchmark's data and scoring (benchmarks/bench_perceive_real.py): what its figures rest on."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
DATA = BENCH / "data" / "real-desks"


@pytest.fixture(scope="module")
def bench():
    sys.path.insert(0, str(BENCH))
    try:
        import bench_perceive_real
    finally:
        sys.path.remove(str(BENCH))
    return bench_perceive_real


def test_the_annotations_are_coco_with_a_source_and_a_split_for_every_photo():
    ann = json.loads((DATA / "annotations.json").read_text())
    sources = (DATA / "SOURCES.md").read_text()
    cats = {c["id"] for c in ann["categories"]}
    assert len(ann["images"]) >= 10
    splits = {im["split"] for im in ann["images"]}
    assert splits == {"train", "test"}
    for im in ann["images"]:
        assert f"| {im['file_name']} |" in sources, im["file_name"]  # repository, path, commit, licence
        w, d = im["desk_size_m"]
        assert 0.05 < w < 3 and 0.05 < d < 3
    ids = {im["id"]: im for im in ann["images"]}
    for a in ann["annotations"]:
        im = ids[a["image_id"]]
        x, y, bw, bh = a["bbox"]
        assert a["category_id"] in cats
        assert 0 <= x and 0 <= y and bw > 0 and bh > 0
        assert x + bw <= im["width"] and y + bh <= im["height"], a
        assert a.get("flag") in (None, "ignore", "cable")
    # every photo has at least one object to find
    assert all(any(a["image_id"] == i and "flag" not in a for a in ann["annotations"]) for i in ids)


def test_iou_and_inside(bench):
    assert bench.iou([0, 0, 10, 10], [0, 0, 10, 10]) == 1.0
    assert bench.iou([0, 0, 10, 10], [5, 0, 10, 10]) == pytest.approx(50 / 150)
    assert bench.iou([0, 0, 10, 10], [20, 20, 5, 5]) == 0.0
    assert bench.inside([2, 2, 4, 4], [0, 0, 10, 10]) == 1.0
    assert bench.inside([8, 0, 4, 4], [0, 0, 10, 10]) == pytest.approx(0.5)


def test_score_counts_found_missed_false_cables_and_ignores(bench):
    truth = [{"bbox": [0, 0, 10, 10]}, {"bbox": [50, 50, 10, 10]},
             {"bbox": [100, 0, 40, 5], "flag": "cable"}, {"bbox": [0, 100, 30, 30], "flag": "ignore"}]
    reported = [([1, 1, 10, 10], None),      # finds the first object
                ([0, 0, 10, 10], None),      # a second box on it: matched only once, so false
                ([105, 0, 20, 4], None),     # inside the cable: false, and a cable reported
                ([5, 105, 10, 10], None)]    # inside the ignored hand: neither found nor false
    found, missed, false, cable, matched = bench.score(reported, truth)
    assert (found, missed, false, cable) == (1, 1, 2, 1)
    assert matched[0][1] is truth[0]


def test_unmatched_verdict_false_unless_on_an_ignored_box_and_always_on_a_cable(bench):
    truth = [{"bbox": [100, 0, 40, 5], "flag": "cable"}, {"bbox": [0, 100, 30, 30], "flag": "ignore"},
             {"bbox": [100, 100, 30, 30], "flag": "ignore"}, {"bbox": [110, 100, 30, 5], "flag": "cable"}]
    assert bench.unmatched_verdict([105, 0, 20, 4], truth) == (True, True)
    assert bench.unmatched_verdict([5, 105, 10, 10], truth) == (False, False)
    assert bench.unmatched_verdict([300, 300, 10, 10], truth) == (True, False)
    assert bench.unmatched_verdict([112, 100, 20, 4], truth) == (True, True)  # a cable over an ignored thing


def test_calibration_table_bins_and_shares(bench):
    table = bench.calibration_table([(0.1, False), (0.5, True), (0.8, True), (0.95, True), (1.0, False)])
    lines = table.splitlines()
    assert len(lines) == 3
    assert "2 answers, 50% right" in lines[0] and "1 answers, 100% right" in lines[1]
    assert "2 answers, 50% right" in lines[2]


def test_the_quick_run_times_a_train_photo_and_the_full_run_the_cluttered_desk(bench):
    images = json.loads((DATA / "annotations.json").read_text())["images"]
    quick = bench.timing_photo(images, quick=True)
    assert quick["split"] == "train" and quick["desk_corners"] is None  # the desk is found, as users' photos
    full = bench.timing_photo(images, quick=False)
    assert full["file_name"] == "vigitia_desk_top.jpg" and full["desk_corners"]


def test_the_stability_readings_are_the_same_desk_read_other_ways(bench, tmp_path):
    cv2 = pytest.importorskip("cv2")
    import numpy as np

    rng = np.random.default_rng(0)
    img = np.clip(rng.normal(120, 30, (60, 100, 3)), 0, 255).astype(np.uint8)
    file = tmp_path / "desk.jpg"
    cv2.imwrite(str(file), img)
    assert bench.read_as(file, "bytes") == (str(file), 1.0)  # the photo as fetched, read by perceive itself
    again, f = bench.read_as(file, "q75")
    assert f == 1.0 and again.shape == img.shape and not np.array_equal(again, cv2.imread(str(file)))
    small, f = bench.read_as(file, "s80")
    assert f == 0.8 and small.shape == (48, 80, 3)  # the annotated boxes scale with it
    assert set(bench.READINGS) == {"bytes", "q75", "q85", "q95", "s80"}
