import numpy as np

from deskorg.core.annotation import annotate_relations
from deskorg.core.domain import (
    QUADRANTS,
    RELATIONS,
    RelationProbs,
    modality_attributes,
    opposite,
    parse_modalities,
)


def test_parse_modalities_normalises_and_names_bad_letters():
    assert parse_modalities("vh") == "HV"
    assert parse_modalities(" uvh ") == "HUV"
    for bad in ("", "HX"):
        try:
            parse_modalities(bad)
        except ValueError as e:
            assert ("'X'" in str(e)) if bad else "non-empty" in str(e)
        else:
            raise AssertionError(bad)
    assert modality_attributes("HV") == ("color", "shape", "size", "weight", "rigidity")


def test_opposite_directions():
    assert opposite("NE") == "SW" and opposite("E") == "W" and opposite("S") == "N"
    try:
        opposite("IN")
    except ValueError:
        pass
    else:
        raise AssertionError("IN has no opposite")


def test_relation_probs_from_relations_is_one_hot(three_scene):
    r = annotate_relations(three_scene)
    p = RelationProbs.from_relations(three_scene.ids, r)
    assert p.quad.shape == (3, len(QUADRANTS)) and p.dir.shape == (3, 3, len(RELATIONS))
    assert np.allclose(p.quad.sum(axis=1), 1) and p.dir[0, 0].sum() == 0
    for i, a in enumerate(three_scene.ids):
        assert QUADRANTS[p.quad[i].argmax()] == r.quad[a]
        for j, b in enumerate(three_scene.ids):
            if i != j:
                assert RELATIONS[p.dir[i, j].argmax()] == r.dir[(a, b)]


def test_relation_probs_checks_shapes():
    try:
        RelationProbs(("a",), np.zeros((2, 4)), np.zeros((1, 1, 10)))
    except ValueError as e:
        assert "shape" in str(e)
    else:
        raise AssertionError("bad shape accepted")
