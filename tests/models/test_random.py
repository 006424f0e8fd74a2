"""The random baseline: uniform placement kept on the desk, annotated, seeded."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.base import clone

from deskorg.core.annotation import annotate_relations
from deskorg.core.domain import Desk, DeskObject, Scene
from deskorg.core.geometry import bounds
from deskorg.datasets.study import load_study
from deskorg.models.random import RandomOrganizer, place_uniform


@settings(max_examples=60, deadline=None)
@given(width=st.floats(0.3, 3.0), depth=st.floats(0.3, 3.0), seed=st.integers(0, 2**31),
       sizes=st.lists(st.tuples(st.floats(0.001, 1.0), st.floats(0.001, 1.0)), min_size=1, max_size=12))
def test_place_uniform_keeps_every_footprint_on_the_desk_and_annotates(width, depth, seed, sizes):
    desk = Desk(width, depth)
    objs = tuple(DeskObject(id=f"o{i}", w=min(w, width), d=min(d, depth)) for i, (w, d) in enumerate(sizes))
    placed = place_uniform(Scene("s", objs, desk), np.random.default_rng(seed))
    assert placed.placed and placed.ids == tuple(o.id for o in objs)
    for o in placed.objects:
        x0, y0, x1, y1 = bounds(o)
        assert x0 >= -width / 2 - 1e-9 and x1 <= width / 2 + 1e-9
        assert y0 >= -depth / 2 - 1e-9 and y1 <= depth / 2 + 1e-9
    assert placed.relations == annotate_relations(placed)


def test_place_uniform_moves_a_polygon_with_its_object():
    poly = ((0.0, 0.0), (0.2, 0.0), (0.2, 0.1))
    o = DeskObject(id="tri", x=0.1, y=0.05, polygon=poly)
    s = place_uniform(Scene("s", (o,), Desk(1, 1)), np.random.default_rng(3))
    p = s.objects[0]
    dx, dy = p.x - 0.1, p.y - 0.05
    assert p.polygon == tuple((x + dx, y + dy) for x, y in poly)
    x0, y0, x1, y1 = bounds(p)
    assert -0.5 <= x0 and x1 <= 0.5 and -0.5 <= y0 and y1 <= 0.5


def test_place_uniform_spreads_objects_over_the_whole_desk():
    objs = tuple(DeskObject(id=f"o{i}", w=0.01, d=0.01) for i in range(400))
    s = place_uniform(Scene("s", objs, Desk(1.6, 0.9)), np.random.default_rng(0))
    quads = np.bincount([s.relations.quad[o] for o in s.ids], minlength=5)[1:]
    assert quads.min() > 60  # about 100 each; a biased sampler would leave a quadrant short
    xs = [o.x for o in s.objects]
    assert max(xs) > 0.7 and min(xs) < -0.7


def test_place_uniform_errors_name_the_objects():
    with pytest.raises(ValueError, match="objects b have no footprint"):
        place_uniform(Scene("s", (DeskObject("a", w=0.1, d=0.1), DeskObject("b"))), np.random.default_rng(0))
    with pytest.raises(ValueError, match="objects big are larger than the 1 x 1 desk"):
        place_uniform(Scene("s", (DeskObject("big", w=1.5, d=0.1),), Desk(1, 1)), np.random.default_rng(0))


def test_random_organizer_is_seeded_and_consistent():
    scenes = load_study()[:5]
    m = RandomOrganizer(random_state=4).fit(scenes)
    a, b = m.organize(scenes), m.organize([s.unplaced() for s in scenes])
    assert [o.x for s in a for o in s.objects] == [o.x for s in b for o in s.objects]
    assert a != RandomOrganizer(random_state=5).fit(scenes).organize(scenes)
    rels = m.predict(scenes)
    assert rels == [s.relations for s in a]
    probs = m.predict_proba(scenes)
    for p, s in zip(probs, a):
        assert p.quad.sum(axis=1).tolist() == [1.0] * s.k
        i = s.ids.index("o1")
        assert p.quad[i].argmax() + 1 == s.relations.quad["o1"]
    score = m.score(scenes)
    assert 0.0 <= score < 0.9


def test_random_organizer_is_a_scikit_learn_estimator():
    m = RandomOrganizer(modalities="V", random_state=2)
    assert clone(m).get_params() == {"modalities": "V", "random_state": 2}
    with pytest.raises(ValueError, match="modalities 'X'"):
        RandomOrganizer(modalities="X").fit([])
    with pytest.raises(ValueError, match="random_state -1"):
        RandomOrganizer(random_state=-1).fit([])


def test_random_organizer_cross_validates():
    from sklearn.model_selection import cross_val_score
    scenes = load_study()[:12]
    scores = cross_val_score(RandomOrganizer(), np.array(scenes, dtype=object), cv=3)
    assert scores.shape == (3,) and ((scores >= 0) & (scores <= 1)).all()
