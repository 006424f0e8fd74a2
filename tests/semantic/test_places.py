"""The place learners on a small made-up scene, and their sklearn-style interface."""

from __future__ import annotations

import numpy as np
import pytest

from deskorg.errors import InvalidParameterError
from deskorg.semantic.places import (
    CombinedPlacer,
    ForestPlacer,
    NearestPlacer,
    PrototypePlacer,
    RulePlacer,
    TransductivePlacer,
    load_vocabulary,
    loo_weights,
)

SEEN = ["banana", "apple", "toy car", "teddy bear", "socks", "t-shirt"]
PLACES = ["fruit bowl", "fruit bowl", "toy box", "toy box", "drawer", "drawer"]
UNSEEN = ["pear", "Lego brick", "sweater", "orange", "doll", "jeans"]
TRUTH = ["fruit bowl", "toy box", "drawer", "fruit bowl", "toy box", "drawer"]


@pytest.mark.parametrize("cls", [PrototypePlacer, TransductivePlacer, NearestPlacer, RulePlacer, ForestPlacer])
def test_each_learner_places_new_objects_of_an_obvious_rule(cls, encoder):
    est = cls(encoder=encoder).fit(SEEN, PLACES, unlabeled=UNSEEN)
    assert list(est.classes_) == ["drawer", "fruit bowl", "toy box"]
    p = est.predict_proba(UNSEEN)
    assert p.shape == (6, 3) and np.allclose(p.sum(1), 1.0)
    hits = sum(a == b for a, b in zip(est.predict(UNSEEN), TRUTH))
    assert hits >= (4 if cls is ForestPlacer else 6), list(est.predict(UNSEEN))


def test_the_rule_learner_says_its_rule_in_shipped_words(encoder):
    est = RulePlacer(encoder=encoder, n_words=2).fit(SEEN, PLACES, unlabeled=UNSEEN)
    vocab = set(load_vocabulary())
    assert set(est.rules_) == set(PLACES)
    assert all(len(w) == 2 and set(w) <= vocab for w in est.rules_.values())
    # the words say the kind of thing, not an example's own name
    assert any("fruit" in w for w in est.rules_["fruit bowl"]), est.rules_
    assert any("toy" in w for w in est.rules_["toy box"]), est.rules_
    assert est.describe()["drawer"] == " or ".join(est.rules_["drawer"])


def test_leave_one_out_refits_of_the_rule_learner_choose_what_a_fresh_fit_does(encoder):
    # the rule learner remembers each place's words by its examples' vectors (the folds that keep a place's
    # examples ask again): every refit on a subset must give exactly what a fresh learner gives there
    est = RulePlacer(encoder=encoder).fit(SEEN, PLACES, unlabeled=UNSEEN)
    Z = est._transform(est._embed(SEEN))
    for i in range(len(SEEN)):
        rest = [j for j in range(len(SEEN)) if j != i]
        y = [PLACES[j] for j in rest]
        classes = np.array(sorted(set(y)))
        fresh = RulePlacer(encoder=encoder)
        fresh.mean_ = est.mean_.copy()
        for e in (est, fresh):
            e.classes_ = classes
            e._fit([SEEN[j] for j in rest], Z[rest], np.searchsorted(classes, y), Z[i:i + 1])
        assert est.word_index_ == fresh.word_index_ and est.rules_ == fresh.rules_
        assert np.array_equal(est.word_vectors_, fresh.word_vectors_)


def test_the_transductive_prototypes_move_towards_the_objects_assigned_to_them(encoder):
    plain = PrototypePlacer(encoder=encoder).fit(SEEN, PLACES, unlabeled=UNSEEN)
    # no objects to place, or no iterations: exactly the prototype learner
    for est in (TransductivePlacer(encoder=encoder).fit(SEEN, PLACES),
                TransductivePlacer(encoder=encoder, iters=0).fit(SEEN, PLACES, unlabeled=UNSEEN)):
        ref = PrototypePlacer(encoder=encoder).fit(SEEN, PLACES, unlabeled=UNSEEN if est.iters == 0 else ())
        assert np.allclose(est.prototypes_, ref.prototypes_, atol=1e-6)
    est = TransductivePlacer(encoder=encoder).fit(SEEN, PLACES, unlabeled=UNSEEN)
    Z = est._transform(est._embed(UNSEEN))
    # each new object is nearer its own place's refined prototype than the plain one (it was mixed in)
    cols = [list(est.classes_).index(t) for t in TRUTH]
    refined = (Z * est.prototypes_[cols]).sum(1)
    before = (Z * plain.prototypes_[cols]).sum(1)
    assert (refined > before).all(), (refined, before)
    with pytest.raises(InvalidParameterError, match="assign_temperature"):
        TransductivePlacer(encoder=encoder, assign_temperature=0).fit(SEEN, PLACES, unlabeled=UNSEEN)


def test_a_forest_uses_attributes_when_the_names_cannot_tell(encoder):
    # the same kind of object, placed by material: only the attribute separates them
    X = [{"name": "spoon", "material": "metal"}, {"name": "fork", "material": "metal"},
         {"name": "spoon", "material": "plastic"}, {"name": "fork", "material": "plastic"}]
    y = ["drawer", "drawer", "bin", "bin"]
    est = ForestPlacer(encoder=encoder, n_estimators=50).fit(X, y)
    new = [{"name": "knife", "material": "metal"}, {"name": "knife", "material": "plastic"}]
    assert list(est.predict(new)) == ["drawer", "bin"]


def test_combined_weights_come_from_leave_one_out_on_the_examples(encoder):
    w, acc = loo_weights([(SEEN, PLACES, UNSEEN)], encoder=encoder)
    assert len(w) == 4 and abs(sum(w) - 1) < 1e-9 and 0 <= acc <= 1
    est = CombinedPlacer(encoder=encoder).fit(SEEN, PLACES, unlabeled=UNSEEN)
    assert est.weights_ == w and list(est.predict(UNSEEN)) == TRUTH
    fixed = CombinedPlacer(encoder=encoder, weights=(0, 0, 0, 1)).fit(SEEN, PLACES, unlabeled=UNSEEN)
    assert np.allclose(fixed.predict_proba(UNSEEN), RulePlacer(encoder=encoder).fit(
        SEEN, PLACES, unlabeled=UNSEEN).predict_proba(UNSEEN))


def test_parameters_follow_sklearn_and_bad_ones_are_named(encoder):
    est = PrototypePlacer(encoder=encoder)
    assert est.get_params()["center"] is True
    with pytest.raises(InvalidParameterError, match="no parameter 'centre'"):
        est.set_params(centre=False)
    with pytest.raises(InvalidParameterError, match="n_words"):
        RulePlacer(encoder=encoder, n_words=0).fit(SEEN, PLACES)
    with pytest.raises(InvalidParameterError, match="one place per object"):
        est.fit(SEEN, PLACES[:-1])
    with pytest.raises(InvalidParameterError, match="one weight per member"):
        CombinedPlacer(encoder=encoder, weights=(1.0,)).fit(SEEN, PLACES)


def test_a_leave_one_out_fold_keeps_the_held_out_place_at_the_others_weight():
    # no encoder: unit vectors by hand; place 0 has one example left of its two, place 1 both of its two
    rng = np.random.default_rng(3)
    Z = rng.normal(size=(3, 8))
    Z /= np.linalg.norm(Z, axis=1, keepdims=True)
    yi = np.array([0, 1, 1])
    est = TransductivePlacer(iters=0)
    est.classes_ = np.array(["a", "b"])
    est._fit(None, Z, yi, np.zeros((0, 8)))
    plain = est.prototypes_.copy()
    est._fit(None, Z, yi, np.zeros((0, 8)), full=np.array([1, 2]))  # nothing short: the same
    assert np.allclose(est.prototypes_, plain)
    # with a scene's objects to pull them, the short place is pulled no harder than a full one of the same length
    U = rng.normal(size=(4, 8))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    short = TransductivePlacer(iters=1, assign_temperature=1e6)  # every object half to each place
    short.classes_ = est.classes_
    short._fit(None, Z, yi, U, full=np.array([2, 2]))
    own_b = Z[1] + Z[2]
    own_a = Z[0] * np.linalg.norm(own_b)  # scaled to the full place's length
    expect = np.stack([own_a, own_b]) + short.weight * 0.5 * U.sum(0)
    assert np.allclose(short.prototypes_, expect / np.linalg.norm(expect, axis=1, keepdims=True), atol=1e-6)
    light = TransductivePlacer(iters=1, assign_temperature=1e6)
    light.classes_ = est.classes_
    light._fit(None, Z, yi, U)
    assert not np.allclose(light.prototypes_[0], short.prototypes_[0])
