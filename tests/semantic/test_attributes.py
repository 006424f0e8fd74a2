"""What a name states and what the world knowledge says where it is silent (deskorg.semantic.attributes)."""

from __future__ import annotations

import pytest

from deskorg.semantic.attributes import KEYS, KNOWN_KEYS, TABLE_KEYS, attributes, describe_key, known, stated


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
    assert known("Tom's soccer cleats") == known("soccer cleats") != {}  # read after the owner
    assert "size" not in known("soccer cleats")  # small in a drawer, large worn: the table says neither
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
    assert len(rows) > 1000 and all(len(r) == 2 + len(TABLE_KEYS) for r in rows)
    allowed = {"size": {"small", "large"}, "weight": {"light", "heavy"}, "temperature": {"frozen", "cold", "room"},
               "fragility": {"fragile", "sturdy"}, "frequency": {"daily", "weekly", "rare"},
               "hazard": {"sharp", "chemical", "flammable", "electric", "medicine", "none"},
               "material": {"metal", "ceramic", "plastic", "glass", "wood", "paper", "fabric", "leather", "rubber",
                            "stone"}, "kind": {"food", "drink"},
               "color": {"red", "pink", "orange", "yellow", "green", "blue", "purple", "brown", "beige", "white",
                         "black", "grey", "clear"}, "formality": {"formal", "casual"}}
    for r in rows:
        for key, value in zip(KNOWN_KEYS + ("kind",) + TABLE_KEYS[len(KNOWN_KEYS):], r[1:]):
            assert value == "-" or value in allowed[key], (r[0], key, value)
    names = [" ".join(r[0].lower().split()) for r in rows]
    assert len(set(names)) == len(names)  # one line per object
    from deskorg.semantic.attributes import _knowledge, _tokens

    table = _knowledge()  # read by a fast path for plain names: the keys are what the tokeniser makes
    assert len(table) == len(rows) and all(tuple(_tokens(r[0])) in table for r in rows)
    assert all(describe_key(k) for k in KEYS)


def test_a_hyphened_word_is_read_by_its_last_part_after_a_tone_word():
    # (dropped by f57566a's rewrite of this file; the behaviour stayed, the test is restored)
    assert stated("grass-stained jeans") == {"state": "dirty"}
    assert stated("dark-green scarf") == {"tone": "dark", "color": "green"}
    assert stated("stainless-steel pot") == {"material": "metal"}
    # words the lexicon holds whole stay whole, and a first part that is no tone word says nothing
    assert stated("half-eaten apple") == {"state": "used"}
    assert stated("open-toe sandals") == {} and stated("t-shirt") == {}


def _check_list():
    import zlib
    from pathlib import Path

    path = Path(__file__).parent / "data" / "knowledge_check.tsv"
    rows = [ln.split("\t") for ln in path.read_text(encoding="utf-8").splitlines() if ln and not ln.startswith("#")]
    return [(r[0], dict(zip(KNOWN_KEYS, r[1:])), zlib.crc32(r[0].encode()) % 2 == 0) for r in rows]


def test_the_check_list_is_whole_and_split_in_halves():
    rows = _check_list()
    assert len(rows) >= 150 and len({n for n, _, _ in rows}) == len(rows)
    assert all(len(t) == len(KNOWN_KEYS) for _, t, _ in rows)
    held = [n for n, _, train in rows if not train]
    assert 0.4 < len(held) / len(rows) < 0.6


def _masked(name):
    from deskorg.semantic.attributes import own_entries

    return known(name, exclude=own_entries(name))


def test_a_masked_entry_is_not_used():
    assert known("pudding cup")["temperature"] == "cold"
    assert _masked("stapler") == {}                       # its own entry masked, nothing else reaches it
    assert _masked("frying pan")["material"] == "metal"   # masked, it is read by its head: pan


def test_the_head_reader_is_right_on_most_of_the_held_out_check_list_where_it_speaks():
    # each held-out name looked up as if the table lacked it: how the reader reaches names it does not hold
    rows = [(n, t) for n, t, train in _check_list() if not train]
    right = given = reached = 0
    for name, truth in rows:
        got = _masked(name)
        reached += bool(got)
        for k, v in truth.items():
            if v != "-" and k in got:
                given += 1
                right += got[k] == v
    # measured 2026-12-25 (benchmarks/bench_knowledge.py): 73 of 113 reached, 87% of their values right
    assert reached >= 65 and right / given >= 0.8, (reached, right, given)


@pytest.mark.parametrize("name, entry, expect", [
    ("pudding cup", ("pudding",), {"temperature": "cold", "material": "plastic"}),  # not the table's ceramic cup
    ("yogurt cup", ("yogurt",), {"temperature": "cold", "fragility": "sturdy"}),
    ("soup can", ("soup",), {"material": "metal"}),
    ("Arizona iced tea can", ("iced", "tea"), {"material": "metal", "temperature": "cold"}),
    ("tea bag", ("tea", "bags"), {"temperature": "room"}),
    ("jar of honey", ("honey",), {"material": "glass", "fragility": "fragile"}),
    ("canned tomatoes", ("tomatoes",), {"material": "metal", "fragility": "sturdy"}),
    ("shampoo bottle", ("shampoo",), {}),            # a bottle holds anything
    ("shoe box", ("shoe", "box"), {"material": "paper"}),  # a box holds what it is for: no food, a box
    ("pencil case", ("case",), {"size": "small"}),
    ("gym bag", ("gym", "bag"), {"size": "large"}),
    ("bag of rice", ("rice",), {"weight": "heavy"}),
    ("toy fire truck", ("toy",), {"fragility": "sturdy"}),
    ("stuffed elephant", ("stuffed", "animal"), {"material": "fabric"}),
    ("grapefruit", ("fruit",), {}),
    ("shaving cream", ("shaving", "cream"), {"temperature": "room"}),   # not the fridge's cream
    ("soldering iron", ("soldering", "iron"), {"size": "small"}),       # not the clothes iron
])
def test_the_head_noun_of_a_compound(name, entry, expect):
    from deskorg.semantic.attributes import head

    assert head(name) == entry
    got = known(name)
    assert {k: got.get(k) for k in expect} == expect, got


def test_the_first_pass_mistakes_are_mended():
    for name in ("cookies", "chips", "crackers", "dress", "suit", "blazer", "puzzle"):
        assert known(name)["fragility"] == "sturdy", name
    for name in ("wine glass", "eggs", "vase", "phone"):
        assert known(name)["fragility"] == "fragile", name


@pytest.mark.parametrize("name, temperature", [
    ("fridge", "cold"), ("mini fridge", "cold"), ("chest freezer", "frozen"), ("cooler", "cold"),
    ("fridge magnet", None), ("freezer bags", None), ("frozen peas", "frozen"),
])
def test_a_cold_place_says_so_by_its_last_word(name, temperature):
    assert stated(name).get("temperature") == temperature


def test_a_colour_word_ending_the_name_is_its_noun():
    assert stated("sour cream") == {} and stated("Dijon mustard") == {} and stated("orange") == {}
    assert stated("cherry red mug") == {"color": "red"} and stated("navy folder")["color"] == "blue"
    assert "state" not in stated("sour candy")  # sour is a taste, not spoiled


def test_any_text_reads_without_error_and_gives_only_table_values():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from deskorg.semantic.attributes import head, knowledge_table

    values = {k: {v.get(k) for v in knowledge_table().values()} for k in TABLE_KEYS}
    words = st.sampled_from(["cup", "of", "bag", "canned", "toy", "pudding", "tea", "box", "shoe", "Tom's", "2",
                             "jar", "honey", "fridge", "-", "x", "stuffed", "soup", "can", "grapefruit"])

    @settings(max_examples=300, deadline=None)
    @given(st.lists(words, max_size=6).map(" ".join) | st.text(max_size=40))
    def check(name):
        got = known(name)
        assert all(k in TABLE_KEYS and v in values[k] for k, v in got.items())
        assert isinstance(head(name), tuple)
        stated(name)

    check()


@pytest.mark.parametrize("name, expected", [
    ("fragile shelf", {"fragility": "fragile"}), ("sharps bin", {"hazard": "sharp"}),
    ("medicine cabinet", {"hazard": "medicine"}), ("chemicals cabinet", {"hazard": "chemical"}),
    ("daily use tray", {"frequency": "daily"}), ("rarely used items", {"frequency": "rare"}),
    ("electric kettle", {"hazard": "electric"}), ("prescription glasses", {}),
])
def test_a_name_can_state_fragility_hazard_and_frequency(name, expected):
    assert stated(name) == expected
    # what the name states wins over the table's value
    assert attributes(name).get(next(iter(expected), "hazard")) == (expected or known(name)).get(
        next(iter(expected), "hazard"))


def test_a_head_the_table_lacks_takes_what_its_family_shares():
    from deskorg.semantic.attributes import head

    # no "console" entry: game console, video game console ... agree
    assert head("retro console") == () and known("retro console")["hazard"] == "electric"
    got = known("bubble gun")  # glue, nail, heat, nerf and water guns: small, but no shared hazard
    assert got["size"] == "small" and "hazard" not in got
    assert known("zorblax gizmo") == {}  # no family


def test_a_typical_colour_is_the_entry_s_own_and_a_stated_colour_wins():
    # a banana is yellow and coal black though the names say no colour; a plural reaches a singular (strawberry)
    assert attributes("banana")["color"] == "yellow" and attributes("coal")["color"] == "black"
    assert attributes("strawberry")["color"] == "red" and attributes("orange")["color"] == "orange"
    # words the lexicon reads or an owner's may stand before it; another word makes another thing
    assert attributes("large banana")["color"] == "yellow" and attributes("Tom's carrots")["color"] == "orange"
    assert "color" not in known("chocolate milk") and "color" not in known("canned tomatoes")
    assert attributes("blue banana")["color"] == "blue"
    # the placer reads it only among the knowledge keys it is given
    assert "color" not in attributes("banana", knowledge=("fragility",))


def test_formality_is_known_for_garments_and_stated_by_a_place_s_name():
    assert known("dress pants")["formality"] == "formal" and known("blazer")["formality"] == "formal"
    assert known("hoodie")["formality"] == "casual" and known("ripped jeans")["formality"] == "casual"
    assert "formality" not in known("shirt")  # a shirt may be either
    assert stated("casual basket") == {"formality": "casual"} and stated("formal wear rack")["formality"] == "formal"


def test_a_compound_does_not_take_its_head_s_material_where_the_table_s_compounds_of_it_disagree():
    from deskorg.semantic.attributes import _knowledge, _material_varies

    table = _knowledge()
    pots = [k for k in table if len(k) > 1 and k[-1] == "pot" and "material" in table[k]]
    assert len(pots) >= 2
    varies = _material_varies(("pot",), table[("pot",)]["material"], frozenset())
    assert varies == (3 * sum(table[k]["material"] == table[("pot",)]["material"] for k in pots) < 2 * len(pots))
    assert known("pot")["material"] == table[("pot",)]["material"]  # the entry itself keeps its own
