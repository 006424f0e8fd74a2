"""What a name states and what the world knowledge says where it is silent (deskorg.semantic.attributes)."""

from __future__ import annotations

import pytest

from deskorg.semantic.attributes import KEYS, KNOWN_KEYS, attributes, describe_key, known, stated


@pytest.mark.parametrize("name, expected", [
    ("blue pen", {"color": "blue"}),
    ("navy folder", {"color": "blue", "tone": "dark"}),
    ("light yellow tank top", {"color": "yellow", "tone": "light"}),
    ("dark teal blazer", {"color": "blue", "tone": "dark"}),
    ("white t-shirt", {"color": "white", "tone": "light"}),
    ("stainless steel fork", {"material": "metal"}),
    ("porcelain bowl", {"material": "ceramic"}),
    ("wooden spoon", {"material": "wood"}),
    ("large bag of flour", {"size": "large", "packaging": "bag"}),
    ("mini stapler", {"size": "small"}),
    ("used pipette tips", {"state": "used"}),
    ("muddy shorts", {"state": "dirty"}),
    ("clean pants", {"state": "clean"}),
    ("spare batteries", {"state": "spare"}),
    ("empty bottle", {"state": "empty"}),
    ("broken lamp", {"state": "broken"}),
    ("canned pears", {"packaging": "can"}),
    ("frozen peas", {"temperature": "frozen"}),
    ("Tom's soccer cleats", {"owner": "tom"}),
    ("Tom\u2019s hat", {"owner": "tom"}),
    ("mom's scarf", {"owner": "mom"}),
    ("kids' crayons", {"owner": "kids"}),
])
def test_what_a_name_states(name, expected):
    got = stated(name)
    assert {k: got.get(k) for k in expected} == expected, got


@pytest.mark.parametrize("name", ["pen", "banana", "toy car", "stapler", "light bulb", "dark chocolate",
                                  "chef's knife", "orange juice"])
def test_a_name_states_no_colour_tone_or_owner_it_does_not_say(name):
    got = stated(name)
    # "light bulb" is not a light colour, "dark chocolate" not a dark one, a chef's knife has no owner
    assert "tone" not in got or name == "orange juice"
    assert "owner" not in got
    if name in ("pen", "banana", "toy car", "stapler"):
        assert got == {}


def test_world_knowledge_by_the_longest_tail_singular_or_plural():
    assert known("stainless steel pot")["material"] == "metal"
    assert known("bleach")["hazard"] == "chemical"
    assert known("scissor") == {} or known("scissors")["hazard"] == "sharp"
    assert known("toothbrushes")["frequency"] == "daily"   # plural of the table's "toothbrush"
    assert known("ice cream")["temperature"] == "frozen"
    assert known("plastic fork 2")["material"] == "metal"  # the table's typical fork; a number is not a noun
    assert known("Tom's soccer cleats")["size"] == "large"
    assert known("zorblax") == {}
    assert set(known("knife")) <= set(KNOWN_KEYS)


def test_what_the_name_states_wins_over_knowledge_and_given_attributes_over_both():
    a = attributes("plastic fork")
    assert a["material"] == "plastic"  # stated, though the table's fork is metal
    a = attributes({"name": "blue pen", "colour": "Red", "shape": "cylinder", "utility": 3})
    assert a["color"] == "red" and a["shape"] == "cylinder" and a["utility"] == "3"
    only = attributes("pen", knowledge=("hazard",))
    assert set(only) == {"hazard"}
    assert attributes("pen", knowledge=False) == {}


def test_the_shipped_tables_parse_and_use_only_known_keys():
    from importlib import resources

    root = resources.files("deskorg").joinpath("data")
    for line in root.joinpath("attributes.tsv").read_text().splitlines():
        if line and not line.startswith("#"):
            key, value, phrases = line.split("\t")
            assert key in KEYS and value and phrases
    rows = [ln.split("\t") for ln in root.joinpath("knowledge.tsv").read_text().splitlines()
            if ln and not ln.startswith("#")]
    assert len(rows) > 300 and all(len(r) == 1 + len(KNOWN_KEYS) for r in rows)
    assert all(describe_key(k) for k in KEYS)


def test_a_hyphened_word_is_read_by_its_last_part_after_a_tone_word():
    assert stated("grass-stained jeans") == {"state": "dirty"}
    assert stated("dark-green scarf") == {"tone": "dark", "color": "green"}
    assert stated("stainless-steel pot") == {"material": "metal"}
    # words the lexicon holds whole stay whole, and a first part that is no tone word says nothing
    assert stated("half-eaten apple") == {"state": "used"}
    assert stated("open-toe sandals") == {} and stated("t-shirt") == {}
