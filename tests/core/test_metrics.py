import math

import pytest

from deskorg.core.domain import Relations
from deskorg.core.metrics import Tally, count_correct, score_scenes


def rel(quad, pairs):
    d = {}
    for (a, b), r in pairs.items():
        d[(a, b)] = r
    return Relations(quad=quad, dir=d)


def test_combined_accuracy_weighs_quads_k_and_pairs_k_choose_2():
    ids = ("a", "b", "c")
    truth = rel({"a": 1, "b": 1, "c": 2}, {("a", "b"): "E", ("b", "a"): "W", ("a", "c"): "NONE",
                                           ("c", "a"): "NONE", ("b", "c"): "NONE", ("c", "b"): "NONE"})
    pred = rel({"a": 1, "b": 2, "c": 2}, {("a", "b"): "NONE", ("b", "a"): "NONE", ("a", "c"): "NONE",
                                          ("c", "a"): "NONE", ("b", "c"): "E", ("c", "b"): "W"})
    t = count_correct(ids, truth, pred)
    assert (t.quad_correct, t.quad_total, t.rel_correct, t.rel_total) == (2, 3, 1, 3)
    assert math.isclose(t.accuracy, (3 * 2 / 3 + 3 * 1 / 3) / 6)
    assert t.exact == 0
    assert count_correct(ids, truth, truth).exact == 1 and count_correct(ids, truth, truth).accuracy == 1.0


def test_tallies_pool_by_counts():
    a, b = Tally(1, 2, 3, 4, 0, 1), Tally(2, 2, 1, 4, 1, 1)
    s = a + b
    assert s.astuple() == (3, 4, 4, 8, 1, 2)
    assert s.accuracy == 7 / 12 and s.exact_accuracy == 0.5
    assert math.isnan(Tally().accuracy)


def test_missing_prediction_is_named():
    truth = rel({"a": 1, "b": 1}, {("a", "b"): "E", ("b", "a"): "W"})
    with pytest.raises(KeyError, match="'b'"):
        count_correct(("a", "b"), truth, rel({"a": 1}, {}))


def test_score_scenes_needs_annotated_truth(three_scene):
    with pytest.raises(ValueError, match="annotate"):
        score_scenes([three_scene], [rel({}, {})])
