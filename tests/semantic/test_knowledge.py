"""World knowledge for names the table does not reach, by the nearest entries in meaning (deskorg.semantic.knowledge)."""

from __future__ import annotations

import pytest

from deskorg.semantic.attributes import known, own_entries
from deskorg.semantic.knowledge import INFERRED_KEYS, THRESHOLD, K, infer_many, nearest_entries, vote


def test_a_name_the_table_reaches_keeps_the_tables_values(encoder):
    out = infer_many(["stainless steel pot", "pudding cup"], encoder=encoder)
    assert out["stainless steel pot"] == known("stainless steel pot")
    assert out["pudding cup"]["temperature"] == "cold"


@pytest.mark.parametrize("name, key, value", [
    ("machete", "hazard", "sharp"),        # no entry: nearest are knives, cleavers, saws
    ("glockenspiel", "material", "metal"),
])
def test_a_name_the_table_lacks_takes_its_nearest_entries_vote(encoder, name, key, value):
    assert known(name) == {}
    assert infer_many([name], encoder=encoder, keys=(key,))[name] == {key: value}


def test_by_default_the_neighbours_give_only_the_fields_they_were_right_on(encoder):
    got = infer_many(["machete", "glockenspiel"], encoder=encoder)
    assert got["machete"] and all(set(v) <= set(INFERRED_KEYS) for v in got.values())
    assert "material" not in INFERRED_KEYS and "fragility" in INFERRED_KEYS


def test_nothing_near_enough_gives_nothing(encoder):
    assert infer_many(["machete"], encoder=encoder, threshold=1.01)["machete"] == {}


def test_the_own_entry_can_be_left_out_and_the_vote_is_weighted(encoder):
    near = nearest_entries(["scissors"], encoder=encoder, k=3)[0]
    assert near[0][0] == "scissors" and near[0][1] == pytest.approx(1.0, abs=1e-3)
    left = nearest_entries(["scissors"], encoder=encoder, k=3, exclude=[own_entries("scissors")])[0]
    assert all(e not in ("scissors", "scissor") for e, _ in left)
    assert [s for _, s in left] == sorted((s for _, s in left), reverse=True)
    # two light votes lose to one heavier: the vote weighs by similarity
    assert vote([("pen", 0.41), ("pencil", 0.41), ("hammer", 0.9)], 0.4)["weight"] == "heavy"
    assert vote([("pen", 0.9), ("hammer", 0.39)], 0.4)["weight"] == "light"  # under the threshold: no vote
    assert 0 < THRESHOLD < 1 and K >= 1
