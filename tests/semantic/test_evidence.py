"""Per person, the explanation the examples support, and rules that are what decides (deskorg.semantic.evidence)."""

from __future__ import annotations

import pytest

from deskorg.semantic.evidence import ExplainedPlacer, apply_rules, loo_accuracy

COLOUR = (["red stapler", "red notebook", "blue stapler", "blue mug", "red mug", "blue notebook"],
          ["red tray", "red tray", "blue tray", "blue tray", "red tray", "blue tray"])
STATE = (["muddy jeans", "clean shirt", "sweaty socks", "clean socks", "folded pants", "dirty towel"],
         ["hamper", "dresser", "hamper", "dresser", "dresser", "hamper"])
KIND = (["banana", "apple", "toy car", "teddy bear", "grapes", "doll"], ["bowl", "bowl", "box", "box", "bowl", "box"])
MATERIAL = (["stainless steel fork", "plastic cup", "metal spoon", "plastic plate", "steel knife", "plastic bowl"],
            ["sink", "cabinet", "sink", "cabinet", "sink", "cabinet"])


@pytest.mark.parametrize("scene, explanation, objects, expected", [
    (COLOUR, "sorts by colour", ["blue pen", "red pen", "navy folder"], ["blue tray", "red tray", "blue tray"]),
    (STATE, "sorts by state", ["dirty shirt", "clean towel"], ["hamper", "dresser"]),
    (KIND, "sorts by kind", ["pear", "stuffed rabbit"], ["bowl", "box"]),
    (MATERIAL, "sorts by material", ["steel ladle", "plastic spoon"], ["sink", "cabinet"]),
])
def test_the_explanation_its_examples_support(encoder, scene, explanation, objects, expected):
    X, y = scene
    est = ExplainedPlacer(encoder=encoder).fit(X, y, unlabeled=objects)
    assert est.explanation_.startswith(explanation), est.explanation_
    assert list(est.predict(objects)) == expected
    # the colour of a blue pen decides, though a pen is nearer a stapler than a mug in meaning
    if scene is COLOUR:
        assert est.describe()["blue tray"].startswith("blue things")


@pytest.mark.parametrize("scene", [COLOUR, STATE, KIND, MATERIAL])
def test_each_printed_rule_alone_reproduces_its_seen_placements(encoder, scene):
    X, y = scene
    est = ExplainedPlacer(encoder=encoder).fit(X, y, unlabeled=["pear", "blue pen"])
    assert apply_rules(est.rules_, X, encoder=encoder) == y
    # and each rule's text names what it applies: its values, in the examples' words, and its examples
    for r in est.rules_:
        assert all(v in r.text for v in r.values) and all(e in r.text for e in r.examples[:4])


def test_the_rules_do_not_change_with_the_objects_being_placed(encoder):
    X, y = KIND
    a = ExplainedPlacer(encoder=encoder).fit(X, y, unlabeled=["pear", "doll"]).describe()
    b = ExplainedPlacer(encoder=encoder).fit(X, y, unlabeled=["lawn mower", "violin", "kale"]).describe()
    assert a == b


def test_a_receptacle_with_no_example_is_reachable_by_its_name_at_lower_confidence(encoder):
    X, y = KIND
    est = ExplainedPlacer(encoder=encoder).fit(X, y, unlabeled=["novel", "pear"],
                                                places=["bowl", "box", "bookshelf"])
    assert list(est.classes_) == ["bowl", "box", "bookshelf"]
    p = est.predict_proba(["novel", "pear"])
    assert est.classes_[p[0].argmax()] == "bookshelf" and est.classes_[p[1].argmax()] == "bowl"
    assert p[0].max() < p[1].max()
    assert "no example" in est.describe()["bookshelf"]
    # without the empty place's name it cannot be reached at all
    assert ExplainedPlacer(encoder=encoder, empty_scale=0.0).fit(X, y, places=["bowl", "box", "bookshelf"]) \
        .predict(["novel"])[0] != "bookshelf"


def test_a_place_named_for_a_value_takes_it_even_from_one_example(encoder):
    X = ["red stapler", "blue stapler", "red mug", "blue mug"]
    y = ["red tray", "blue tray", "red tray", "blue tray"]
    est = ExplainedPlacer(encoder=encoder).fit(X, y, places=["red tray", "blue tray", "green tray"])
    assert est.predict(["green pen"])[0] == "green tray"


def test_the_study_attributes_an_object_carries_are_evidence(encoder):
    # no name says a colour: the study's attribute does
    X = [{"name": "mug", "color": "red"}, {"name": "stapler", "color": "red"},
         {"name": "mug", "color": "blue"}, {"name": "stapler", "color": "blue"}]
    y = ["left", "left", "right", "right"]
    est = ExplainedPlacer(encoder=encoder).fit(X, y)
    assert est.key_ == "color"
    assert list(est.predict([{"name": "pen", "color": "blue"}, {"name": "pen", "color": "red"}])) == ["right", "left"]


def test_nested_leave_one_out_scores_only_the_examples(encoder):
    X, y = COLOUR
    hits, total, chosen = loo_accuracy([(X, y, ["blue pen"], None)], ExplainedPlacer(encoder=encoder))
    assert total == len(X) and 0 <= hits <= total and sum(chosen.values()) == total
    assert hits == total  # each example by the colour of the others


def test_the_neighbours_option_fills_knowledge_the_table_lacks(encoder):
    from deskorg.semantic.attributes import known

    assert known("kitchen shears") == {}
    est = ExplainedPlacer(encoder=encoder, neighbours=0.3, knowledge=("hazard",))
    est.fit(["scissors", "pencil"], ["high shelf", "desk"], unlabeled=["kitchen shears"])
    assert est.ctx_.A[0]["hazard"] == "sharp"
    from deskorg.semantic.evidence import _fill_from_neighbours

    A = [{}]
    _fill_from_neighbours(A, ["kitchen shears"], est)
    assert A[0].get("hazard") == "sharp"  # the nearest entry is a sharp one (scissors, a knife ...)
