"""Feature encodings: one-hot blocks per modality, fixed-K and any-K rows, clear missing-attribute errors."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deskorg.core.domain import DOMAINS, MODALITY_SETS, Scene, modality_attributes
from deskorg.models import features as F
from tests.helpers import box


def scene_of(objs, sid="s1"):
    return Scene(scene=sid, objects=tuple(objs))


def test_one_hot_width_follows_modalities():
    for mods in MODALITY_SETS:
        assert len(F.one_hot_names(mods)) == sum(len(DOMAINS[a]) for a in modality_attributes(mods))
    assert F.one_hot_names("H") == ["weight=light", "weight=heavy", "rigidity=soft", "rigidity=hard"]


def test_encode_objects_sets_one_column_per_attribute():
    s = scene_of([box("a", 0, 0, color="blue", shape="cylinder", size="large", utility=7),
                  box("b", 0, 0, color="other", weight="heavy", rigidity="soft", utility=1)])
    e = F.encode_objects(s, "HUV")
    names = F.one_hot_names("HUV")
    assert e.shape == (2, len(names))
    assert (e.sum(axis=1) == len(modality_attributes("HUV"))).all()
    on_a = {names[c] for c in np.flatnonzero(e[0])}
    assert on_a == {"color=blue", "shape=cylinder", "size=large", "weight=light", "rigidity=hard", "utility=7"}
    h_names = F.one_hot_names("H")
    on_b = {h_names[c] for c in np.flatnonzero(F.encode_objects(s, "H")[1])}
    assert on_b == {"weight=heavy", "rigidity=soft"}


def test_missing_attribute_error_names_attribute_objects_and_modalities():
    s = scene_of([box("o1", 0, 0), box("o2", 0, 0, weight=None), box("o5", 0, 0, weight=None)])
    with pytest.raises(ValueError, match=r"scene s1: objects o2, o5 have no weight, which modalities HV need"):
        F.encode_objects(s, "VH")
    F.encode_objects(s, "UV")  # vision and utility are all there: no error


def test_fixed_rows_put_own_vector_first_then_others_in_order():
    e = np.arange(12, dtype=np.float32).reshape(3, 4)  # 3 objects, D = 4
    q = F.fixed_quad_rows(e)
    assert q.shape == (3, 12)
    np.testing.assert_array_equal(q[1], np.concatenate([e[1], e[0], e[2]]))
    p = F.fixed_pair_rows(e)
    pi, pj = F.ordered_pairs(3)
    assert p.shape == (6, 12)
    r = list(zip(pi, pj)).index((2, 0))
    np.testing.assert_array_equal(p[r], np.concatenate([e[2], e[0], e[1]]))
    assert len(F.fixed_feature_names("V", 3)) == 12 * 3
    assert F.fixed_feature_names("U", 3, pair=True)[7] == "b:utility=1"


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 12).flatmap(lambda k: st.tuples(st.just(k), st.permutations(range(k)),
                                                      st.lists(st.integers(0, 1), min_size=k * 5, max_size=k * 5))))
def test_anyk_rows_do_not_depend_on_the_order_of_the_other_objects(args):
    k, perm, bits = args
    e = np.array(bits, dtype=np.float32).reshape(k, 5)
    q, qp = F.anyk_quad_rows(e), F.anyk_quad_rows(e[list(perm)])
    # row of object perm[m] in the permuted scene is row m there
    np.testing.assert_allclose(qp, q[list(perm)], rtol=1e-6)
    pi, pj = F.ordered_pairs(k)
    p = F.anyk_pair_rows(e)
    pp = F.anyk_pair_rows(e[list(perm)])
    index = {(a, b): n for n, (a, b) in enumerate(zip(pi, pj))}
    for n, (a, b) in enumerate(zip(pi, pj)):
        np.testing.assert_allclose(pp[n], p[index[(perm[a], perm[b])]], rtol=1e-6)
    assert q[0, -1] == k


def test_anyk_width_is_independent_of_k():
    widths = {F.anyk_quad_rows(np.ones((k, 7), np.float32)).shape[1] for k in (1, 2, 7, 40)}
    assert widths == {3 * 7 + 1}
    assert F.anyk_pair_rows(np.ones((2, 7), np.float32)).shape == (2, 4 * 7 + 1)
    assert len(F.anyk_feature_names("HUV", pair=True)) == 4 * len(F.one_hot_names("HUV")) + 1


def test_fingerprint_identifies_the_scenes_and_their_order():
    a, b = scene_of([box("a", 0.1, 0.1)], "s1"), scene_of([box("b", 0.1, 0.1)], "s2")
    assert F.fingerprint([a, b]) == F.fingerprint([a, b])
    assert F.fingerprint([a, b]) != F.fingerprint([b, a])
    assert F.fingerprint([a]) != F.fingerprint([replace(a, person="p9")])
    assert len(F.fingerprint([a])) == 64
