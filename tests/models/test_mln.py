"""The desk MLN and the ``mln`` organizer: exact marginals, any K, persistence, pracmln export, CLI."""

import re
from dataclasses import replace

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.base import clone

from deskorg import load_study
from deskorg.cli import main
from deskorg.core.domain import (
    DOMAINS,
    MODALITY_SETS,
    QUADRANTS,
    RELATIONS,
    modality_attributes,
)
from deskorg.mln import MLNParseError, parse_db, parse_mln
from deskorg.mln.export import pracmln_constant, pracmln_db_text, pracmln_mln_text
from deskorg.models.mln import MLNOrganizer, desk_mln, desk_mln_text, organizer_from_mln, scene_database
from deskorg.models.persistence import load_model, save_model
from deskorg.models.registry import make_model


@pytest.fixture(scope="module")
def person():
    return [s for s in load_study() if s.person == "p03"]


@pytest.fixture(scope="module")
def fitted(person):
    return MLNOrganizer(modalities="HUV").fit(person[:24])


def test_desk_mln_has_the_study_formulas():
    mln = desk_mln("UV")
    assert set(mln.predicates) == {"quad", "dir", "color", "shape", "size", "utility"}
    assert mln.predicates["quad"].functional == 1 and mln.predicates["dir"].functional == 2
    texts = [f.text() for f in mln.formulas]
    assert "0.0  utility(?o1,+?x1) ^ utility(?o2,+?x2) ^ dir(?o1,?o2,+?d)" in texts
    assert "0.0  color(?o,+?x) ^ quad(?o,+?q)" in texts
    assert len(texts) == 2 * 4


def test_weights_one_per_expanded_formula_for_every_modality_set(person):
    for mods in MODALITY_SETS:
        m = MLNOrganizer(modalities=mods).fit(person[:10])
        attrs = modality_attributes(mods)
        want = sum(len(DOMAINS[a]) * 4 + len(DOMAINS[a]) ** 2 * 10 for a in attrs)
        assert m.weights_.shape == (want,)
        assert np.isfinite(m.weights_).all() and np.isfinite(m.log_likelihood_)
        assert m.method_ == "exact conditional log-likelihood" and m.converged_


def _table_marginals(model, scene):
    """P(quad), P(dir) computed straight from the weights of the formulas that hold: an independent check."""
    w = dict((t, w) for w, t in model.weighted_formulas())
    attrs = modality_attributes(model.modalities_)
    k = scene.k
    sq = np.zeros((k, 4))
    sd = np.zeros((k, k, 10))
    for i, o in enumerate(scene.objects):
        for a in attrs:
            for qi, q in enumerate(QUADRANTS):
                sq[i, qi] += w[f"{a}(?o,{getattr(o, a)}) ^ quad(?o,{q})"]
            for j, o2 in enumerate(scene.objects):
                for ri, r in enumerate(RELATIONS):
                    sd[i, j, ri] += w[f"{a}(?o1,{getattr(o, a)}) ^ {a}(?o2,{getattr(o2, a)}) ^ dir(?o1,?o2,{r})"]
    pq = np.exp(sq - sq.max(1, keepdims=True))
    pd = np.exp(sd - sd.max(2, keepdims=True))
    return pq / pq.sum(1, keepdims=True), pd / pd.sum(2, keepdims=True)


def test_marginals_are_the_exact_softmax_of_the_weights(fitted, person):
    from deskorg.models.mln import merge_ties

    for s in person[24:27]:
        p = fitted.predict_proba([s])[0]
        pq, pd = _table_marginals(fitted, s)
        # exact, up to the ties merged within the fit's precision (TIE_RTOL)
        assert np.allclose(p.quad, merge_ties(pq), atol=1e-12)
        off = ~np.eye(s.k, dtype=bool)
        assert np.allclose(p.dir[off], merge_ties(pd[off]), atol=1e-12)
        assert np.allclose(p.quad.sum(1), 1) and np.allclose(p.dir[off].sum(1), 1)
        assert (np.diagonal(p.dir, axis1=0, axis2=1) == 0).all()


def test_learning_beats_chance_and_predicts_consistent_relations(fitted, person):
    test = person[24:]
    acc = fitted.score(test)
    assert acc > 0.5  # chance is about 0.25 for quadrants and far less for relations
    for rel, s in zip(fitted.predict(test[:2]), test[:2]):
        assert set(rel.quad) == set(s.ids)
        assert all(rel.dir[(a, b)] in RELATIONS for a in s.ids for b in s.ids if a != b)


def test_any_number_of_objects(fitted, person):
    big = person[0].objects + tuple(replace(o, id=o.id + "b") for o in person[1].objects)
    few = person[2].objects[:2]
    one = person[3].objects[:1]
    for objs in (big, few, one):
        s = replace(person[0], objects=objs, relations=None).unplaced()
        p = fitted.predict_proba([s])[0]
        assert p.quad.shape == (len(objs), 4) and p.dir.shape == (len(objs), len(objs), 10)
    s = replace(person[0], objects=big, relations=None).unplaced()
    assert fitted.predict([s])[0].quad.keys() == {o.id for o in big}


def test_missing_attributes_are_no_evidence(fitted, person):
    s = person[25].unplaced()
    blank = replace(s, objects=tuple(replace(o, color=None, shape=None, size=None, weight=None, rigidity=None,
                                             utility=None) for o in s.objects))
    p = fitted.predict_proba([blank])[0]
    assert np.allclose(p.quad, 0.25)


def test_sklearn_protocol_and_parameter_checks(fitted):
    c = clone(fitted)
    assert c.get_params() == fitted.get_params() and not hasattr(c, "weights_")
    c.set_params(sigma=2.5)
    assert c.sigma == 2.5
    for bad, word in [({"sigma": 0}, "sigma 0"), ({"modalities": "HX"}, "'X'"), ({"decode": "x"}, "decode 'x'"),
                      ({"max_iter": 0}, "max_iter 0"), ({"formulas": 3}, "formulas 3")]:
        with pytest.raises(ValueError, match=re.escape(word)):
            MLNOrganizer(**bad).fit([])


def test_extra_formulas_from_a_file_with_errors_located(person):
    m = MLNOrganizer(modalities="U", formulas="0 utility(?o,+?u) ^ quad(?o,+?q) ^ utility(?o2,7)\n").fit(person[:6])
    assert m.weights_.shape == (7 * 4 + 49 * 10 + 28,)
    with pytest.raises(MLNParseError, match=r"^my.txt:2:3: predicate 'colour' is not declared"):
        desk_mln("U", "// mine\n0 colour(?o,red) ^ quad(?o,1)\n", "my.txt")


def test_model_file_round_trip(fitted, person, tmp_path):
    path = tmp_path / "p.model"
    save_model(fitted, path)
    back = load_model(path)
    assert isinstance(back, MLNOrganizer) and back.modalities_ == "HUV"
    a, b = fitted.predict_proba(person[26:27])[0], back.predict_proba(person[26:27])[0]
    assert np.array_equal(a.quad, b.quad) and np.array_equal(a.dir, b.dir)
    assert make_model("mln", sigma=3.0).sigma == 3.0


def test_damaged_weights_are_refused(fitted):
    state, arrays = fitted._to_state()
    m = MLNOrganizer(modalities="HUV")
    with pytest.raises(ValueError, match="weights: expected 1222"):
        m._from_state(state, {"weights": arrays["weights"][:-1]})
    with pytest.raises(ValueError, match="not all finite"):
        m._from_state(state, {"weights": np.full_like(arrays["weights"], np.nan)})


def test_pracmln_export_reads_back(fitted, person):
    text = pracmln_mln_text(fitted.learned_mln())
    assert "color = {Red, Blue, Black, Green, Yellow, Other}" in text
    assert re.search(r"^-?\d+\.\d+(e-?\d+)?  utility\(\?o1,5\) \^ utility\(\?o2,3\) \^ dir\(\?o1,\?o2,NW\)$", text, re.M)
    back = organizer_from_mln(parse_mln(text, "exported.mln"))
    assert back.modalities_ == "HUV" and np.array_equal(back.weights_, fitted.weights_)
    desk = desk_mln("HUV")
    db_text = pracmln_db_text([scene_database(s, desk, "HUV") for s in person[:2]])
    assert db_text.count("---") == 1 and "color(O1, " in db_text
    dbs = parse_db(db_text, parse_mln(text))
    assert len(dbs) == 2 and len(dbs[0].atoms) == 7 * 6 + 7 + 42  # no self-relations unless asked
    with_self = scene_database(person[0], desk, "HUV", self_relation="NONE")
    assert with_self.atoms[("dir", ("o1", "o1", "NONE"))] is True
    assert [a for (p, a) in with_self.atoms if p == "dir" and a[0] == a[1] and a[2] != "NONE"] == []
    assert pracmln_constant("p01-o3") == "P01-o3" and pracmln_constant("12") == "12"
    # a constant pracmln cannot take as it is gets a hash: never written as the same name as another
    assert pracmln_constant("my cup").startswith("My_cup--") and pracmln_constant("my_cup") == "My_cup"
    assert pracmln_constant("o\0x") != pracmln_constant("o_x") != pracmln_constant("o.x") != pracmln_constant("o\0x")


@pytest.mark.parametrize("mods", ["HUV", "H", "UV"])
def test_scene_database_is_what_evidence_add_builds(person, mods):
    # scene_database writes atoms and domains directly (for speed): the same, in the same order, as
    # adding each atom through Evidence.add, for missing attributes and with and without truth too
    from dataclasses import replace

    from deskorg.core.domain import modality_attributes
    from deskorg.mln.syntax import Evidence

    desk = desk_mln(mods)
    gappy = replace(person[1], objects=(replace(person[1].objects[0], color=None, utility=None),
                                        *person[1].objects[1:]))
    for s in (person[0], gappy):
        for kw in ({}, {"truth": False}, {"self_relation": "NONE"}):
            want = Evidence(name=f"scene {s.scene}")
            want.domains["obj"] = list(s.ids)
            for a in modality_attributes(mods):
                for o in s.objects:
                    if getattr(o, a) is not None:
                        want.add(desk.predicates[a], (o.id, str(getattr(o, a))))
            if kw.get("truth", True):
                for o in s.ids:
                    want.add(desk.predicates["quad"], (o, str(s.relations.quad[o])))
                for a in s.ids:
                    for b in s.ids:
                        if a != b or "self_relation" in kw:
                            want.add(desk.predicates["dir"], (a, b, s.relations.dir[(a, b)] if a != b else "NONE"))
            got = scene_database(s, desk, mods, **kw)
            assert list(got.atoms.items()) == list(want.atoms.items())
            assert list(got.domains.items()) == list(want.domains.items())
            assert got.name == want.name


def test_import_refuses_foreign_formulas():
    from deskorg.mln.export import expanded_mln
    from deskorg.mln.ground import Compiled
    from deskorg.models.mln import QUERY

    c = Compiled(desk_mln("U"), QUERY)
    text = pracmln_mln_text(expanded_mln(c, np.zeros(c.n_formulas)))
    assert organizer_from_mln(parse_mln(text, "ok.mln")).modalities_ == "U"
    with pytest.raises(ValueError, match=r"x.mln: 1 formula\(s\) are not in the U desk MLN: line \d+: utility"):
        organizer_from_mln(parse_mln(text + "1.0 utility(?o,1) ^ utility(?o,2)\n", "x.mln"), "U")
    with pytest.raises(ValueError, match=r"x.mln: 2 formula\(s\) are not in the U desk MLN: line \d+: utility"):
        organizer_from_mln(parse_mln(desk_mln_text("U"), "x.mln"), "U")  # +? templates are not learned weights


@pytest.mark.slow
def test_cli_train_explain_export_import(person, tmp_path):
    from deskorg.core.scenefile import write_scenes

    data = tmp_path / "p.jsonl"
    write_scenes(person[:12], data)
    r = CliRunner()
    model = tmp_path / "m.model"
    res = r.invoke(main, ["train", str(data), "--model", "mln", "--modalities", "UV", "-o", str(model)])
    assert res.exit_code == 0, res.output
    res = r.invoke(main, ["explain", "--model-file", str(model), "--top", "3"])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert len(lines) == 6 and "tends to" in lines[1]
    out = tmp_path / "m.mln"
    db = tmp_path / "s.db"
    res = r.invoke(main, ["mln", "export", "--model-file", str(model), "--mln-out", str(out),
                          "--scenes", str(data), "--db-out", str(db)])
    assert res.exit_code == 0, res.output
    assert out.read_text().count("\n") > 600 and db.read_text().count("---") == 11
    res = r.invoke(main, ["mln", "import", str(out), "-o", str(tmp_path / "back.model")])
    assert res.exit_code == 0, res.output
    assert np.array_equal(load_model(tmp_path / "back.model").weights_, load_model(model).weights_)
    res = r.invoke(main, ["mln", "desk", "--modalities", "H"])
    assert res.exit_code == 0 and "rigidity(obj, rigidity)" in res.output
    bad = tmp_path / "bad.mln"
    bad.write_text("t = {A}\np(t)\n1 p(?x) ^ q(?x)\n")
    res = r.invoke(main, ["mln", "learn", str(bad), str(db), "--query", "p"])
    assert res.exit_code == 2 and f"{bad}:3:11: predicate 'q' is not declared" in res.output


def test_organize_places_the_predicted_relations(fitted, person):
    from deskorg import annotate

    s = person[25].unplaced()
    out = fitted.organize([s])[0]
    assert out.placed
    assert annotate(out).relations == fitted.predict([s])[0]


def test_cli_desk_mln_learns_with_the_exported_data(person, tmp_path):
    # docs/mln-format.md: the desk MLN (`mln desk`) and its data (`mln export --scenes`) go together; with
    # differently cased constants (red / Red) every attribute value would be learned twice
    from deskorg.core.scenefile import write_scenes
    from deskorg.mln.parse import read_mln

    data, desk, db, learned = (tmp_path / n for n in ("p.jsonl", "desk.mln", "p.db", "learned.mln"))
    write_scenes(person[:6], data)
    r = CliRunner()
    for args in (["mln", "desk", "--modalities", "V", "-o", str(desk)],
                 ["mln", "export", "--scenes", str(data), "--modalities", "V", "--db-out", str(db)],
                 ["mln", "learn", str(desk), str(db), "--query", "quad,dir", "-o", str(learned)],
                 ["mln", "import", str(learned), "-o", str(tmp_path / "back.model")]):
        res = r.invoke(main, args)
        assert res.exit_code == 0, (args, res.output)
    mln = read_mln(learned)
    for attr in ("color", "shape", "size"):
        assert sorted(mln.domains[attr]) == sorted(pracmln_constant(v) for v in DOMAINS[attr])


@given(st.lists(st.lists(st.floats(0.0, 1.0), min_size=10, max_size=10), min_size=1, max_size=6))
@settings(max_examples=60, deadline=None)
def test_merge_ties_makes_near_equal_probabilities_equal_and_keeps_the_rest(rows):
    from deskorg.models.mln import TIE_RTOL, merge_ties

    p = np.array(rows)
    p = p / np.maximum(p.sum(axis=1, keepdims=True), 1e-12)
    # a value a hair from another in its row, as a fit stopped at a gradient of 1e-6 leaves them
    p[:, 1] = p[:, 0] * (1 - TIE_RTOL / 100)
    m = merge_ties(p)
    assert np.allclose(m.sum(axis=1), p.sum(axis=1)) and np.all(m[:, 0] == m[:, 1])
    assert np.all(np.abs(m - p) <= TIE_RTOL * np.abs(p).max(axis=1, keepdims=True) * p.shape[1])
    # the order is kept (ties aside), and values apart by more than the tolerance stay apart
    for r, q in zip(p, m):
        for i in range(10):
            for j in range(10):
                if r[i] > r[j]:
                    assert q[i] >= q[j]
    lone = np.array([[0.5, 0.5 * (1 - 2 * TIE_RTOL), 0.0]])
    assert np.array_equal(merge_ties(lone), lone)
