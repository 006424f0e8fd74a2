"""Explanations: an MLN's strongest formulas as sentences, a forest's most used features."""

import numpy as np
import pytest

from deskorg import load_study
from deskorg.models.explanations import explain, formula_sentence, mirror_formula, split_shares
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
    # the largest weights, each mirror pair (the same pair seen from the other object) once
    listed = {e.formula for e in ex}
    assert not any(mirror_formula(f) in listed for f in listed if mirror_formula(f) != f)
    strongest = [w for w, f in sorted(m.weighted_formulas(), reverse=True)
                 if not (mirror_formula(f) in listed and f not in listed)][:5]
    assert [e.weight for e in ex] == strongest
    for e in ex:
        assert f"(weight {e.weight:.2f})" in e.sentence
        assert dict((t, w) for w, t in m.weighted_formulas())[e.formula] == e.weight


def test_a_mirror_image_formula_is_listed_once_with_its_weight():
    assert mirror_formula("color(?o1,red) ^ color(?o2,blue) ^ dir(?o1,?o2,NE)") == \
        "color(?o1,blue) ^ color(?o2,red) ^ dir(?o1,?o2,SW)"
    assert mirror_formula("color(?o1,red) ^ color(?o2,blue) ^ dir(?o1,?o2,IN)") is None  # inside: no mirror
    assert mirror_formula("color(?o,red) ^ quad(?o,1)") is None
    m = MLNOrganizer(modalities="H").fit([s for s in load_study() if s.person == "p01"])
    ex = explain(m, top=5)
    mirrored = [e for e in ex if mirror_formula(e.formula) not in (None, e.formula)]
    assert mirrored, [e.formula for e in ex]  # the study's pair formulas come in mirror pairs
    for e in mirrored:
        assert "the same seen from the other object: weight" in e.sentence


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
    assert "more often" in ex[0].sentence and "of the quadrant forest's split nodes" in ex[0].sentence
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


def test_forest_explanations_say_the_direction(make_box):
    # heavy objects always in quadrant 3 (front left), light ones in quadrant 1 (back right)
    from deskorg.core.annotation import annotate
    from deskorg.core.domain import Scene
    from deskorg.models.forest import ForestOrganizer

    rng = np.random.default_rng(0)
    scenes = []
    for n in range(20):
        heavy = rng.permutation(4) < 2
        objs = [make_box(f"o{i}", (-0.4 if h else 0.4) + 0.15 * (i % 2), (-0.2 if h else 0.2) + 0.05 * i,
                         weight="heavy" if h else "light", color=["red", "blue", "green", "black"][i])
                for i, h in enumerate(heavy)]
        scenes.append(annotate(Scene(scene=f"s{n}", person="p", objects=tuple(objs))))
    ex = {e.formula: e.sentence for e in explain(ForestOrganizer(modalities="HV", n_estimators=10).fit(scenes), 50)}
    heavy = ex.get("self:weight=heavy") or ex["self:weight=light"]
    if "self:weight=heavy" in ex:
        assert heavy.startswith("heavy objects go to quadrant 3 (front left) more often ("), heavy
    else:
        assert heavy.startswith("light objects go to quadrant 1 (back right) more often ("), heavy


def test_a_name_embedding_column_is_named_not_left_blank():
    from deskorg.models.explanations import _feature_subject

    # S columns carry no '=value': the sentence names the column instead of an empty value ('is , the first')
    assert _feature_subject("b:S2", True) == "when the second object is high on b:S2, the first"
    assert _feature_subject("self:S1", False) == "objects scoring high on self:S1"
    assert _feature_subject("a:color=red", True) == "when the first object is red, it"
