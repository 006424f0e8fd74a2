"""Explanations: an MLN's strongest formulas as sentences, a forest's most used features."""

import numpy as np
import pytest

from deskorg import load_study
from deskorg.models.explanations import explain, formula_sentence, split_shares
from deskorg.models.mln import MLNOrganizer


@pytest.fixture(scope="module")
def person():
    return [s for s in load_study() if s.person == "p05"]


def test_sentences_for_the_desk_formulas():
    assert formula_sentence("utility(?o1,5) ^ utility(?o2,3) ^ dir(?o1,?o2,NW)", 3.2) == \
        "an object rated 5 for utility tends to sit north-west of one rated 3 (weight 3.20)"
    assert formula_sentence("color(?o,red) ^ quad(?o,1)", 1.25) == \
        "a red object tends to sit in quadrant 1 (back right) (weight 1.25)"
    assert formula_sentence("shape(?o1,cylinder) ^ shape(?o2,other) ^ dir(?o1,?o2,IN)", -0.5) == \
        "a cylinder tends not to sit inside one of another shape (weight -0.50)"
    assert formula_sentence("weight(?o,heavy) ^ quad(?o,3)", 0.1).startswith("a heavy object tends to sit in quadrant 3")
    # not a desk pattern: a generic sentence, never a crash
    assert "holds more often" in formula_sentence("quad(?o,1) v quad(?o,2)", 1.0)
    assert "holds less often" in formula_sentence("not a formula ^^", -1.0)


def test_mln_explanations_are_the_largest_weights(person):
    m = MLNOrganizer(modalities="UV").fit(person[:15])
    ex = explain(m, top=5)
    assert len(ex) == 5
    weights = sorted((w for w, _ in m.weighted_formulas()), reverse=True)[:5]
    assert [e.weight for e in ex] == weights
    for e in ex:
        assert f"(weight {e.weight:.2f})" in e.sentence
        assert dict((t, w) for w, t in m.weighted_formulas())[e.formula] == e.weight


def test_weights_are_centred_per_group_so_people_compare(person):
    # the Gaussian prior leaves every group of formulas differing only in the quadrant summing to zero
    m = MLNOrganizer(modalities="U").fit(person)
    quad = m.weights_[:7 * 4].reshape(7, 4)
    seen = {o.utility for s in person for o in s.objects}
    for u in seen:
        assert abs(quad[u - 1].sum()) < 1e-3


def test_forest_importances(person):
    from deskorg.models.forest import ForestOrganizer

    f = ForestOrganizer(modalities="HUV", n_estimators=5).fit(person[:10])
    ex = explain(f, top=4)
    assert len(ex) == 4
    assert all(0 < e.weight <= 1 for e in ex) and ex[0].weight >= ex[-1].weight
    assert "forest splits on" in ex[0].sentence
    names = set(f.feature_names_) | set(f.rel_feature_names_)
    assert all(e.formula in names for e in ex)


def test_split_shares():
    assert np.allclose(split_shares(np.array([0, 2, -1, 2, -2]), 3), [1 / 3, 0, 2 / 3])
    assert (split_shares(np.array([-1]), 2) == 0).all()


def test_bad_requests():
    with pytest.raises(ValueError, match="top 0"):
        explain(MLNOrganizer(), top=0)
    with pytest.raises(ValueError, match="cannot explain a str"):
        explain("model")
