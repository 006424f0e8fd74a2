"""The forest organizers: the study's fixed-K forest and the permutation-invariant forest-anyk."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.ensemble import RandomForestClassifier
from sklearn.model_selection import KFold, cross_val_score

from deskorg.core.annotation import annotate_relations
from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import QUAD_INDEX, QUADRANTS, RELATIONS, Desk, Scene
from deskorg.datasets.study import load_study
from deskorg.models import features as F
from deskorg.models.forest import AnyKForestOrganizer, ForestOrganizer
from deskorg.models.random import RandomOrganizer


@pytest.fixture(scope="module")
def study():
    return load_study()


def catalogue_scenes(k: int, n: int, seed: int = 0) -> list[Scene]:
    """Unplaced scenes of ``k`` catalogue objects (repeats allowed), as `deskorg organize` reads them."""
    cat = load_catalogue()
    rng = np.random.default_rng(seed)
    return [Scene(f"k{k}-{m}", tuple(instance(cat[int(c)], f"o{i + 1}") for i, c in
                                     enumerate(rng.integers(0, len(cat), k))), Desk(1.6, 0.9))
            for m in range(n)]


def test_compiled_trees_predict_exactly_what_scikit_learn_does(study):
    m = ForestOrganizer(modalities="HUV", n_estimators=20, random_state=3, smoothing=0.0).fit(study[:60])
    x = np.vstack([F.fixed_quad_rows(F.encode_objects(s, "HUV")) for s in study[:60]])
    y = np.concatenate([[QUAD_INDEX[s.relations.quad[o]] for o in s.ids] for s in study[:60]])
    rf = RandomForestClassifier(n_estimators=20, random_state=3).fit(x, y)
    test = np.vstack([F.fixed_quad_rows(F.encode_objects(s, "HUV")) for s in study[60:90]])
    np.testing.assert_allclose(m.quad_trees_.predict_proba(test)[:, rf.classes_], rf.predict_proba(test), atol=1e-12)
    # smoothing: every leaf is mixed with the uniform distribution, so the forest's mean is too
    a = 0.25
    sm = ForestOrganizer(modalities="HUV", n_estimators=20, random_state=3, smoothing=a).fit(study[:60])
    prior = np.full(4, 0.25)
    raw = np.zeros((len(test), 4))
    raw[:, rf.classes_] = rf.predict_proba(test)
    np.testing.assert_allclose(sm.quad_trees_.predict_proba(test), (1 - a) * raw + a * prior, atol=1e-12)


def test_probabilities_cover_every_class_even_those_never_seen(study):
    # Only quadrants 1 and 2 in training: columns 3 and 4 must exist and be zero.
    far = []
    for s in study[:10]:
        objs = [replace(o, y=min(abs(o.y) + o.d, s.desk.depth / 2 - o.d / 2)) for o in s.objects]
        far.append(replace(s.with_objects(objs), relations=None))  # fit annotates placed scenes
    assert {q for s in far for q in annotate_relations(s).quad.values()} <= {1, 2}
    raw = ForestOrganizer(modalities="V", smoothing=0.0).fit(far).predict_proba(study[:5])
    smoothed = ForestOrganizer(modalities="V").fit(far).predict_proba(study[:5])  # the default smooths
    off = ~np.eye(7, dtype=bool)
    for p, s in zip(raw, smoothed):
        for q in (p, s):
            assert q.quad.shape == (7, 4) and q.dir.shape == (7, 7, len(RELATIONS))
            np.testing.assert_allclose(q.quad.sum(axis=1), 1.0)
            np.testing.assert_allclose(q.dir[off].sum(axis=1), 1.0)
            assert (q.dir[np.eye(7, dtype=bool)] == 0).all()
        assert (p.quad[:, 2:] == 0).all()  # unsmoothed: never seen, probability 0
        assert (s.quad > 0).all() and (s.dir[off] > 0).all() and (s.quad[:, 2:] < 1e-3).all()
        assert (p.quad.argmax(axis=1) == s.quad.argmax(axis=1)).all()  # the argmax is the raw forest's
        assert (p.dir[off].argmax(axis=1) == s.dir[off].argmax(axis=1)).all()


def test_fixed_k_forest_refuses_another_k_and_names_the_any_k_model(study):
    m = ForestOrganizer(modalities="V").fit(study[:30])
    with pytest.raises(ValueError, match=r"has 9 objects.*accepts only 7.*other 6 objects.*'forest-anyk'"):
        m.predict_proba(catalogue_scenes(9, 1))
    with pytest.raises(ValueError, match=r"6, 7 objects.*'forest-anyk'"):
        ForestOrganizer().fit(study[:3] + catalogue_scenes_placed(6))


def catalogue_scenes_placed(k):
    from deskorg.datasets.simulate import simulate_study
    return simulate_study(1, 2, k, seed=5)


def test_any_k_forest_trains_on_mixed_sizes_and_organises_2_to_40_objects(study):
    from deskorg.datasets.simulate import simulate_study
    mixed = study[:30] + simulate_study(2, 5, 4, seed=1) + simulate_study(2, 5, 10, seed=2)
    m = AnyKForestOrganizer(modalities="HUV").fit(mixed)
    assert m.ks_ == (4, 7, 10)
    for k in (2, 3, 15, 40):
        (p,) = m.predict_proba(catalogue_scenes(k, 1, seed=k))
        assert p.quad.shape == (k, 4) and p.dir.shape == (k, k, len(RELATIONS))
        np.testing.assert_allclose(p.quad.sum(axis=1), 1.0)
    scenes = catalogue_scenes(2, 2) + catalogue_scenes(12, 2)
    rels = m.set_params(decode="study").predict(scenes)
    assert all(set(r.quad) == set(s.ids) for r, s in zip(rels, scenes))


def test_organize_places_objects_that_show_the_predicted_relations(study):
    m = AnyKForestOrganizer(modalities="HUV").fit(study[3:30])
    scenes = [s.unplaced() for s in study[:3]] + catalogue_scenes(3, 1)
    out = m.organize(scenes)
    for s, o, r in zip(scenes, out, m.predict(scenes)):
        assert o.placed and o.ids == s.ids and o.relations == r
        assert annotate_relations(o) == r


def test_predictions_ignore_positions(study):
    m = ForestOrganizer(modalities="HV").fit(study[:30])
    a, b = m.predict_proba(study[30:35]), m.predict_proba([s.unplaced() for s in study[30:35]])
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.dir, y.dir)


def test_same_seed_same_model_other_seed_other_model(study):
    a = ForestOrganizer(random_state=1).fit(study[:30]).predict_proba(study[30:32])
    b = ForestOrganizer(random_state=1).fit(study[:30]).predict_proba(study[30:32])
    c = ForestOrganizer(random_state=2).fit(study[:30]).predict_proba(study[30:32])
    assert all(np.array_equal(x.dir, y.dir) for x, y in zip(a, b))
    assert not all(np.array_equal(x.dir, y.dir) for x, y in zip(a, c))


def _argmax_quad_accuracy(model, train, test):
    probs = model.fit(train).predict_proba(test)
    hits = [QUADRANTS[int(np.argmax(p.quad[i]))] == s.relations.quad[o]
            for p, s in zip(probs, test) for i, o in enumerate(s.ids)]
    return float(np.mean(hits))


@pytest.mark.parametrize("cls", [ForestOrganizer, AnyKForestOrganizer])
def test_forests_learn_a_persons_quadrants_far_better_than_chance(study, cls):
    person = [s for s in study if s.person == "p01"]
    acc = np.mean([_argmax_quad_accuracy(cls(modalities="HUV"), [s for i, s in enumerate(person) if i % 5 != f],
                                         [s for i, s in enumerate(person) if i % 5 == f]) for f in range(5)])
    rand = np.mean([_argmax_quad_accuracy(RandomOrganizer(random_state=f), person[:24], person[24:])
                    for f in range(5)])
    assert acc > 0.6 and acc > rand + 0.25


@pytest.mark.slow
def test_scikit_learn_clone_params_and_cross_validation(study):
    m = ForestOrganizer(modalities="UV", n_estimators=5, decode="study", random_state=7)
    c = clone(m)
    assert c.get_params() == {"modalities": "UV", "n_estimators": 5, "decode": "study", "random_state": 7,
                              "smoothing": 0.001, "quad_slack": 0.0}
    assert not hasattr(c, "quad_trees_")
    c.set_params(decode="joint")
    assert c.decode == "joint"
    data = study[:30]
    as_list = cross_val_score(m, data, cv=KFold(3))
    as_array = cross_val_score(m, np.array(data, dtype=object), cv=KFold(3))
    assert as_list.shape == (3,) and ((as_list > 0) & (as_list <= 1)).all()
    np.testing.assert_allclose(as_list, as_array)
    anyk = cross_val_score(AnyKForestOrganizer(n_estimators=5, decode="study"), tuple(data), cv=KFold(3))
    assert ((anyk > 0) & (anyk <= 1)).all()


@pytest.mark.parametrize("params,match", [
    ({"decode": "greedy"}, "decode 'greedy': expected one of joint, study"),
    ({"n_estimators": 0}, "n_estimators 0"),
    ({"modalities": "HX"}, "'X' is not a modality"),
    ({"random_state": "seed"}, "random_state 'seed'"),
])
def test_bad_parameters_are_named(study, params, match):
    with pytest.raises(ValueError, match=match):
        ForestOrganizer(**params).fit(study[:2])


def test_missing_attribute_is_named_with_its_objects(study):
    m = ForestOrganizer(modalities="HV").fit(study[:30])
    s = study[40]
    objs = [replace(o, weight=None) if o.id in ("o2", "o5") else o for o in s.objects]
    with pytest.raises(ValueError, match=f"scene {s.scene}: objects o2, o5 have no weight, which modalities HV need"):
        m.predict_proba([s.with_objects(objs)])
    # the same objects are fine for a vision-only model
    ForestOrganizer(modalities="V").fit(study[:30]).predict_proba([s.with_objects(objs)])


def test_input_checks():
    with pytest.raises(ValueError, match="no scenes to learn from"):
        ForestOrganizer().fit([])
    with pytest.raises(ValueError, match="got one Scene"):
        ForestOrganizer().fit(catalogue_scenes(3, 1)[0])
    with pytest.raises(ValueError, match="neither relations nor positions"):
        ForestOrganizer().fit(catalogue_scenes(3, 2))


def test_objects_placed_by_a_polygon_only_are_learned_from(study):
    # docs/format.md: a polygon without x/y is centred on its centroid, so such a scene is placed
    def outline(o):
        hw, hd = o.w / 2, o.d / 2
        return replace(o, x=None, y=None, polygon=((o.x - hw, o.y - hd), (o.x + hw, o.y - hd),
                                                   (o.x + hw, o.y + hd), (o.x - hw, o.y + hd)))

    scenes = [replace(s, relations=None, objects=tuple(outline(o) for o in s.objects)) for s in study[:6]]
    model = ForestOrganizer(modalities="V").fit(scenes)
    assert model.score(study[:6]) > 0.3


def test_decode_scenes_reports_conflicts_and_agrees_with_predict(study):
    m = ForestOrganizer(modalities="V", decode="study").fit(study[:30])
    held = study[30:36]
    results = m.decode_scenes(held)
    assert [r.relations for r in results] == m.predict(held)
    assert all(0 <= r.resolved <= r.conflicts for r in results)
    with pytest.raises(ValueError, match="decode 'best'"):
        m.decode_scenes(held, method="best")


@pytest.mark.parametrize("bad", [-1.0, 1.0, float("inf"), "1", True])
def test_smoothing_must_be_a_weight(study, bad):
    with pytest.raises(ValueError, match=r"smoothing .*expected a weight in \[0, 1\)"):
        ForestOrganizer(smoothing=bad).fit(study[:5])


def test_auto_grows_100_trees_on_study_sized_data_and_fewer_where_the_file_bound_needs(study, tmp_path):
    from deskorg.models import forest
    from deskorg.models.persistence import MAX_MODEL_BYTES, load_model, save_model

    assert forest.AUTO_BYTES == MAX_MODEL_BYTES // 3
    assert [forest.auto_trees(7 * n, 42 * n) for n in (30, 330, 2_010, 20_010, 10**6)] == [100, 100, 30, 21, 20]
    one = [s for s in study if s.person == "p01"]
    m = ForestOrganizer().fit(one)
    assert m.get_params()["n_estimators"] == "auto" and m.n_estimators_ == 100 == len(m.rel_trees_.roots)
    save_model(m, tmp_path / "m.model")
    back = load_model(tmp_path / "m.model")
    assert back.n_estimators_ == 100 and back.get_params()["n_estimators"] == "auto"
    assert back.predict(one[:3]) == m.predict(one[:3])
    m20 = ForestOrganizer(n_estimators=20).fit(one)  # a number is grown as given: the study's 20
    assert m20.n_estimators_ == 20 == len(m20.quad_trees_.roots)
    with pytest.raises(ValueError, match="n_estimators"):
        ForestOrganizer(n_estimators="many").fit(one)


def _same_ensemble(a, b) -> bool:
    from deskorg.models.forest import TreeEnsemble

    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in TreeEnsemble.FIELDS)


@pytest.mark.parametrize("leaf", [1, 3])
def test_grown_forest_is_scikit_learns_random_forest_node_for_node(study, leaf, monkeypatch):
    import deskorg.models.forest as forest
    from deskorg.models.forest import TreeEnsemble, grow_forest

    pi, pj = F.ordered_pairs(7)
    x = np.vstack([F.fixed_pair_rows(F.encode_objects(s, "HUV")) for s in study[:40]])
    y = np.concatenate([[RELATIONS.index(s.relations.dir[(s.ids[a], s.ids[b])]) for a, b in zip(pi, pj)]
                        for s in study[:40]])
    rf = RandomForestClassifier(n_estimators=15, min_samples_leaf=leaf, random_state=11).fit(x, y)
    want = TreeEnsemble.from_forest(rf, len(RELATIONS), 0.01)
    fitted = []  # the builder itself must have grown them: the fallback below would equal the forest anyway
    real_fit = RandomForestClassifier.fit
    monkeypatch.setattr(RandomForestClassifier, "fit",
                        lambda self, *a, **k: fitted.append(1) or real_fit(self, *a, **k))
    got = grow_forest(x, y, 15, leaf, 11, len(RELATIONS), 0.01)
    assert _same_ensemble(got, want)
    assert forest._tree_builder() is not None and not fitted  # this scikit-learn's builder, not the fallback
    other = grow_forest(x, y, 15, leaf, 12, len(RELATIONS), 0.01)  # the seed matters: not a constant forest
    assert not _same_ensemble(other, want)
    # where this scikit-learn's builder is not there (or takes other arguments), the forest itself is grown
    monkeypatch.setattr(forest, "_tree_builder", lambda: None)
    assert _same_ensemble(grow_forest(x, y, 15, leaf, 11, len(RELATIONS), 0.01), want)


def test_grown_forest_builds_trees_that_take_category_counts(study, monkeypatch):
    # scikit-learn 1.10's Tree also takes each feature's category count: the builder retries with -1 for every
    # feature (none is categorical) instead of falling back to the slower forest
    import deskorg.models.forest as forest
    from deskorg.models.forest import TreeEnsemble, grow_forest

    parts = forest._tree_builder()
    real_tree = parts[3]
    seen = []

    def tree_1_10(n_features, counts, n_outputs, *rest):
        if len(rest) != 1:
            raise TypeError("Tree() takes exactly 4 positional arguments (3 given)")
        seen.append(rest[0])
        try:
            return real_tree(n_features, counts, n_outputs)  # a release before 1.10 under the 1.10-shaped check
        except TypeError:
            return real_tree(n_features, counts, n_outputs, *rest)  # 1.10 itself

    monkeypatch.setattr(forest, "_tree_builder", lambda: parts[:3] + (tree_1_10,) + parts[4:])
    pi, pj = F.ordered_pairs(7)
    x = np.vstack([F.fixed_pair_rows(F.encode_objects(s, "HUV")) for s in study[:20]])
    y = np.concatenate([[RELATIONS.index(s.relations.dir[(s.ids[a], s.ids[b])]) for a, b in zip(pi, pj)]
                        for s in study[:20]])
    want = TreeEnsemble.from_forest(RandomForestClassifier(n_estimators=5, random_state=3).fit(x, y),
                                    len(RELATIONS), 0.0)
    fitted = []
    real_fit = RandomForestClassifier.fit
    monkeypatch.setattr(RandomForestClassifier, "fit",
                        lambda self, *a, **k: fitted.append(1) or real_fit(self, *a, **k))
    assert _same_ensemble(grow_forest(x, y, 5, 1, 3, len(RELATIONS), 0.0), want) and not fitted
    assert len(seen) == 5 and all(c.dtype == np.intp and c.shape == (x.shape[1],) and (c == -1).all() for c in seen)
