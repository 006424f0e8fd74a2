"""The S modality in the desk models: the forest on name embeddings, persisted with its encoder and weights."""

from __future__ import annotations

import dataclasses
import json
import zipfile

import numpy as np
import pytest

from deskorg.core.annotation import annotate_all
from deskorg.core.domain import parse_modalities
from deskorg.core.scenefile import read_scenes
from deskorg.errors import InputError, UnsupportedConditionError
from deskorg.models.explanations import explain
from deskorg.models.persistence import load_model, save_model
from deskorg.models.registry import make_model
from deskorg.semantic.encoder import encoder_name


@pytest.fixture(scope="module")
def scenes():
    from importlib import resources

    path = resources.files("deskorg").joinpath("data/study.jsonl")
    data = [s for s in read_scenes(str(path)) if s.person == "p01"][:12]
    return list(annotate_all(data))


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("DESKORG_CACHE_DIR", str(tmp_path / "cache"))


def test_modality_sets_take_s():
    assert parse_modalities("vs") == "SV" and parse_modalities("huvs") == "SHUV"
    with pytest.raises(InputError, match="S \\(semantic"):
        parse_modalities("X")


def test_a_forest_on_sv_persists_its_encoder_and_weights(scenes, tmp_path):
    m = make_model("forest", modalities="SV", n_estimators=5).fit(scenes[:9])
    assert "self:S1" in m.feature_names_ and "self:color=red" in m.feature_names_
    path = tmp_path / "m.zip"
    save_model(m, path)
    again = load_model(path)
    a, b = m.predict_proba(scenes[9:]), again.predict_proba(scenes[9:])
    assert all(np.allclose(x.quad, y.quad) and np.allclose(x.dir, y.dir) for x, y in zip(a, b))
    with zipfile.ZipFile(path) as z:
        meta = json.loads(z.read("meta.json"))
    text = json.dumps(meta)
    assert f'"encoder": "{encoder_name()}"' in text and m.semantic_.weights_sha256_ in text
    reasons = [e.sentence for e in explain(m, top=50)]
    assert any("name embedding direction from" in r for r in reasons), reasons


def test_s_needs_names_and_the_same_weights(scenes):
    m = make_model("forest", modalities="S", n_estimators=3).fit(scenes[:6])
    unnamed = dataclasses.replace(scenes[6], objects=tuple(dataclasses.replace(o, name=None) if i == 0 else o
                                                           for i, o in enumerate(scenes[6].objects)))
    with pytest.raises(InputError, match=f"{unnamed.objects[0].id} has no name, which modalities S need"):
        m.predict_proba([unnamed])
    m.semantic_.weights_sha256_ = "0" * 64  # as if trained with other weights
    with pytest.raises(InputError, match=f"trained with {encoder_name()} weights 0000"):
        m.predict_proba(scenes[6:7])


def test_the_mln_refuses_s(scenes):
    with pytest.raises(UnsupportedConditionError, match="modality S"):
        make_model("mln", modalities="SV").fit(scenes[:2])


def test_evaluate_takes_s_sets_and_skips_the_mln_there(scenes, tmp_path):
    from click.testing import CliRunner

    from deskorg.cli import main
    from deskorg.core.scenefile import write_scenes

    data = tmp_path / "d.jsonl"
    write_scenes(scenes[:8], data)
    r = CliRunner().invoke(main, ["evaluate", str(data), "--models", "forest,mln", "--modalities", "S,SV",
                                  "--folds", "2", "--jobs", "1", "-o", str(tmp_path / "ev"), "--json"])
    assert r.exit_code == 0, r.output
    rows = json.loads((tmp_path / "ev" / "results.json").read_text())
    text = json.dumps(rows)
    assert '"SV"' in text and '"S"' in text and "modality S" in text  # the mln cells skipped, saying why
