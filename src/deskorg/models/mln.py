"""The study's desk MLN and the ``mln`` organizer (built on the engine in :mod:`deskorg.mln`).

For a modality set the desk MLN has, per attribute ``a`` the set uses,

* ``0 a(?o,+?x) ^ quad(?o,+?q)``: an object's value and its quadrant, and
* ``0 a(?o1,+?x1) ^ a(?o2,+?x2) ^ dir(?o1,?o2,+?d)``: two objects' values and
  the relation of the first to the second,

with ``quad(obj, quad!)`` and ``dir(obj, obj, dir!)`` functional.  Given the
attributes, every object's quadrant and every ordered pair's relation is an
independent block, so learning and the marginals are exact
(:mod:`deskorg.mln.learn`).  An unknown attribute (``None``) is simply no
evidence.

Weights are comparable across people: every person's MLN has the same
formulas and the same Gaussian prior (``sigma``), and at the optimum the
weights of formulas that differ only in the query value (e.g. ``utility 5 ^
quad q`` for q = 1..4) sum to zero, because the prior picks, among weightings
giving the same probabilities, the one nearest zero.  A weight is therefore a
log-odds relative to the average value of its group.
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np

from ..core.domain import (
    DOMAINS,
    MODALITY_ATTRIBUTES,
    QUADRANTS,
    RELATIONS,
    RelationProbs,
    Scene,
    modality_attributes,
    parse_modalities,
)
from ..errors import InputError, UnsupportedConditionError
from ..mln.ground import Compiled, ground
from ..mln.infer import by_predicate, marginals
from ..mln.learn import learn
from ..mln.parse import MLN, Evidence, parse_mln
from ..organize.decoding import DECODERS, QUAD_SLACK
from ..organize.decoding.study import TIE_RTOL
from .base import (
    FORMULAS,
    MODALITIES,
    NONE,
    QUAD_SLACK_PARAM,
    SEED,
    DecodingOrganizer,
    as_scenes,
    integer,
    learn_places,
    one_of,
    positive_number,
    text,
    truth_scenes,
)

QUERY = ("quad", "dir")
# Probabilities of one block (an object's quadrant, a pair's relation) closer than TIE_RTOL, relative to the
# larger, are reported equal: the study decoder's tolerance for tied confidences, one number for both.
# Learning stops at a gradient of 1e-6 (mln.learn's ``tol``), so weights the data makes equal (e.g. E and W for
# two objects alike in every attribute: each such pair is in the data in both orders) come out up to a few 1e-6
# apart, and which side won the argmax was a matter of platform and library release (issue 29: the power
# test's detections flipped on 1e-6); merged, a tie goes to the first value in domain order on every machine.
# Differences the data does make were 4e-2 and more in that run.


def merge_ties(p: np.ndarray, rtol: float = TIE_RTOL) -> np.ndarray:
    """``p`` with, along its last axis, each run of values within ``rtol`` (relative to the larger neighbour)
    of one another replaced by their mean, so that they are exactly equal; sums are kept."""
    p = np.asarray(p, dtype=np.float64)
    if p.size == 0:
        return p.copy()
    rows = p.reshape(-1, p.shape[-1])
    order = np.argsort(-rows, axis=1, kind="stable")
    s = np.take_along_axis(rows, order, axis=1)
    starts = np.ones_like(s, dtype=bool)
    starts[:, 1:] = (s[:, :-1] - s[:, 1:]) > rtol * s[:, :-1]
    group = np.cumsum(starts, axis=1) - 1 + (np.arange(len(s)) * s.shape[1])[:, None]
    sums = np.bincount(group.ravel(), weights=s.ravel(), minlength=s.size)
    counts = np.bincount(group.ravel(), minlength=s.size)
    merged = (sums[group] / np.maximum(counts[group], 1))
    out = np.empty_like(rows)
    np.put_along_axis(out, order, merged, axis=1)
    return out.reshape(p.shape)


def desk_mln_text(modalities: str = "HUV", extra: str | None = None) -> str:
    """The desk MLN for ``modalities`` in the MLN text format; ``extra`` formula lines are appended."""
    attrs = modality_attributes(modalities)
    lines = [f"// the study's desk MLN for modalities {parse_modalities(modalities)}", "",
             f"quad = {{{', '.join(str(q) for q in QUADRANTS)}}}",
             f"dir = {{{', '.join(RELATIONS)}}}"]
    lines += [f"{a} = {{{', '.join(str(v) for v in DOMAINS[a])}}}" for a in attrs]
    lines += ["", "quad(obj, quad!)", "dir(obj, obj, dir!)"] + [f"{a}(obj, {a})" for a in attrs] + [""]
    lines += [f"0 {a}(?o,+?x) ^ quad(?o,+?q)" for a in attrs]
    lines += [f"0 {a}(?o1,+?x1) ^ {a}(?o2,+?x2) ^ dir(?o1,?o2,+?d)" for a in attrs]
    text = "\n".join(lines) + "\n"
    if extra:
        text += "\n// added formulas\n" + extra.rstrip("\n") + "\n"
    return text


def desk_mln(modalities: str = "HUV", extra: str | None = None, extra_file: str = "<formulas>") -> MLN:
    """The parsed desk MLN (see :func:`desk_mln_text`).  Errors in ``extra`` name ``extra_file`` and its line."""
    base = desk_mln_text(modalities)
    mln = parse_mln(base, f"<desk MLN {parse_modalities(modalities)}>")
    if extra:
        # parse the added lines on their own so errors point into the user's file, then merge
        from ..mln.parse import MLNParseError
        decl = "\n".join(p.text() for p in mln.predicates.values())
        doms = "\n".join(f"{t} = {{{', '.join(cs)}}}" for t, cs in mln.domains.items() if cs)
        head = doms + "\n" + decl + "\n"
        try:
            full = parse_mln(head + extra, extra_file)
        except MLNParseError as e:
            raise MLNParseError(extra_file, e.line - head.count("\n"), e.col, e.message) from None
        for t, cs in full.domains.items():
            dom = mln.domains.setdefault(t, [])
            dom.extend(c for c in cs if c not in dom)
        for name, p in full.predicates.items():
            mln.predicates.setdefault(name, p)
        mln.formulas.extend(full.formulas)
    return mln


def scene_database(scene: Scene, mln: MLN, modalities: str, *, truth: bool = True,
                   self_relation: str | None = None) -> Evidence:
    """A scene as an evidence database: its objects' attributes and (``truth``) its quadrants and relations.

    ``self_relation`` (e.g. ``"NONE"``), with ``truth``, also gives each object's relation to itself:
    pracmln insists that every ``dir(o, o, ?)`` block has a true value; deskorg leaves them out.
    """
    db = Evidence(name=f"scene {scene.scene}")
    ids = list(scene.ids)
    db.domains["obj"] = ids
    # atoms and domains written directly, as Evidence.add would (its per-atom checks cost more than the
    # rest of training on 20,000 scenes): every argument is an object id or a value of the predicate's
    # own type, in first-seen order
    atoms = db.atoms
    for a in modality_attributes(modalities):
        typ = mln.predicates[a].types[1]
        seen = db.domains.setdefault(typ, [])
        vals = {}
        for o in scene.objects:
            v = getattr(o, a)
            if v is not None:
                v = vals[v] = str(v)
                atoms[(a, (o.id, v))] = True
        seen.extend(v for v in dict.fromkeys(vals.values()) if v not in seen)
    if truth and scene.relations is not None:
        r = scene.relations
        quads = [str(r.quad[o]) for o in ids]
        atoms.update(((("quad", (o, q)), True) for o, q in zip(ids, quads)))
        dirs = []
        for a in ids:
            for b in ids:
                if a != b:
                    d = r.dir[(a, b)]
                elif self_relation is not None:
                    d = self_relation
                else:
                    continue
                dirs.append(d)
                atoms[("dir", (a, b, d))] = True
        for typ, vals in ((mln.predicates["quad"].types[1], quads), (mln.predicates["dir"].types[2], dirs)):
            seen = db.domains.setdefault(typ, [])
            seen.extend(v for v in dict.fromkeys(vals) if v not in seen)
    return db


def _check_desk_values(net, scene: Scene) -> None:
    if tuple(net.preds["quad"].values) != tuple(str(q) for q in QUADRANTS) or \
            tuple(net.preds["dir"].values) != RELATIONS:
        raise InputError(f"scene {scene.scene}: the MLN's quad/dir domains are not the study's "
                         f"({', '.join(net.preds['quad'].values)} / {', '.join(net.preds['dir'].values)})")


def organizer_from_mln(mln: MLN, modalities: str | None = None, **params) -> "MLNOrganizer":
    """An ``mln`` organizer carrying the weights of a learned, expanded desk MLN.

    ``mln`` is what :meth:`MLNOrganizer.learned_mln` gives, e.g. written for
    pracmln and read back (constants are matched ignoring case).  Without
    ``modalities`` they are inferred from the attribute predicates present.
    Raises ``ValueError`` naming formulas that are not in the desk MLN.
    """
    from ..mln.export import canonical_constants
    from ..mln.parse import formula_text
    from .features import fingerprint

    if modalities is None:
        present = set(mln.predicates)
        modalities = "".join(m for m, attrs in MODALITY_ATTRIBUTES.items() if set(attrs) <= present)
        if not modalities:
            raise InputError(f"{mln.source}: declares no attribute predicates of the desk MLN "
                             f"({', '.join(DOMAINS)})")
    model = MLNOrganizer(modalities=modalities, **params)
    mods = model.checked_modalities()
    canonical = {a: [str(v) for v in DOMAINS[a]] for a in modality_attributes(mods)}
    canonical.update(quad=[str(q) for q in QUADRANTS], dir=list(RELATIONS))
    mln = canonical_constants(mln, canonical)
    desk = model._mln(mods)
    compiled = Compiled(desk, QUERY)
    index = {compiled.formula_text(f): f for f in range(compiled.n_formulas)}
    w = np.zeros(compiled.n_formulas)
    unknown = []
    for f in mln.formulas:
        text = formula_text(f.node)
        if text not in index or f.hard != bool(compiled.hard[index[text]]):
            unknown.append(f"line {f.line}: {text}")
        elif not f.hard:
            w[index[text]] = f.weight
    if unknown:
        raise InputError(f"{mln.source}: {len(unknown)} formula(s) are not in the {mods} desk MLN: "
                         + "; ".join(unknown[:3]) + (" ..." if len(unknown) > 3 else ""))
    model.modalities_ = mods
    model.mln_text_ = desk.text()
    model._compiled = compiled
    model.weights_ = w
    model.formulas_ = compiled.texts()
    model.method_ = f"imported from {mln.source}"
    model.log_likelihood_ = float("nan")
    model.n_iter_ = 0
    model.converged_ = True
    model.fit_seconds_ = 0.0
    model.n_scenes_ = 0
    model.fingerprint_ = fingerprint([])
    return model


class MLNOrganizer(DecodingOrganizer):
    """The ``mln`` organizer: the study's desk MLN learned exactly, from and for scenes of any number of
    objects (organising, i.e. decoding, is bounded by :data:`deskorg.models.registry.ORGANIZE_K`).

    Hyper-parameters: ``modalities`` (e.g. ``"HUV"``), ``sigma`` (the Gaussian
    prior's standard deviation on every weight), ``formulas`` (extra formula
    lines in the MLN text format, over the desk predicates), ``decode``
    (``"joint"`` or ``"study"``), ``quad_slack`` (the joint decoder's quadrant budget,
    :data:`~deskorg.organize.decoding.QUAD_SLACK`: 0 keeps the argmax quadrants), ``max_iter`` (L-BFGS iterations),
    ``random_state`` (unused: learning and inference are deterministic; kept
    for the common interface).  Learned: ``modalities_``, ``weights_`` (one
    per expanded formula), ``formulas_`` (their text), ``mln_text_``,
    ``method_``, ``log_likelihood_``, ``n_iter_``, ``fit_seconds_``,
    ``n_scenes_``, ``fingerprint_``.
    """

    def __init__(self, modalities: str = "HUV", sigma: float = 1.0, formulas: str | None = None,
                 decode: str = "joint", max_iter: int = 1000, random_state: int | None = 0,
                 quad_slack: float = QUAD_SLACK):
        self.modalities = modalities
        self.sigma = sigma
        self.formulas = formulas
        self.decode = decode
        self.max_iter = max_iter
        self.random_state = random_state
        self.quad_slack = quad_slack

    _name = "mln"
    _parameter_constraints = {
        "modalities": [MODALITIES],
        "sigma": [positive_number()],
        "formulas": [text("MLN formula text"), NONE],
        "decode": [one_of(*DECODERS)],
        "max_iter": [integer(1, 100_000)],
        "random_state": SEED,
        "quad_slack": QUAD_SLACK_PARAM,
    }
    provides = DecodingOrganizer.provides | {FORMULAS}

    def _mln(self, mods: str) -> MLN:
        return desk_mln(mods, self.formulas, "formulas")

    def fit(self, scenes: Sequence[Scene], y=None) -> "MLNOrganizer":
        """Learn the weights from placed or annotated ``scenes`` (``y`` is ignored)."""
        from .features import fingerprint

        mods = self.checked_modalities()
        if "S" in mods:
            raise UnsupportedConditionError("mln: modality S (name embeddings) is continuous; the desk MLN's "
                                            "predicates take only the discrete attributes H, U, V")
        data = as_scenes(scenes, "mln.fit")
        if not data:
            raise InputError("mln.fit: no scenes to learn from")
        given, data = data, truth_scenes(data, "mln.fit")
        places = learn_places(given)  # off-desk objects too: truth_scenes leaves them out
        t0 = time.perf_counter()
        mln = self._mln(mods)
        # two passes over the databases, made afresh each time, so that none is kept: the constants for
        # the +? expansion, then learning (20,000 scenes' databases would hold a gigabyte)
        compiled = Compiled(mln, QUERY, (scene_database(s, mln, mods) for s in data))
        compiled, res = learn(mln, (scene_database(s, mln, mods) for s in data), QUERY, sigma=float(self.sigma),
                              max_iter=int(self.max_iter), compiled=compiled)
        self.modalities_ = mods
        self.mln_text_ = mln.text()
        self._compiled = compiled
        self.weights_ = res.weights
        self.formulas_ = compiled.texts()
        self.method_ = res.method
        self.log_likelihood_ = res.log_likelihood
        self.n_iter_ = res.n_iter
        self.converged_ = res.converged
        self.fit_seconds_ = time.perf_counter() - t0
        self.places_ = places
        self.n_scenes_ = len(data)
        self.fingerprint_ = fingerprint(data)
        return self

    def _compiled_mln(self) -> Compiled:
        if getattr(self, "_compiled", None) is None:
            self._compiled = Compiled(parse_mln(self.mln_text_, "<model MLN>"), QUERY)
        return self._compiled

    def predict_proba(self, scenes: Sequence[Scene]) -> list[RelationProbs]:
        """Per scene, the exact marginals P(quad) per object and P(dir) per ordered pair given the attributes,
        values within :data:`TIE_RTOL` of each other reported equal (:func:`merge_ties`)."""
        self.check_is_fitted()
        data = as_scenes(scenes, "mln.predict_proba")
        compiled = self._compiled_mln()
        out = []
        for s in data:
            net = ground(compiled, scene_database(s, compiled.mln, self.modalities_, truth=False))
            _check_desk_values(net, s)
            p = by_predicate(net, marginals(net, self.weights_, random_state=self.random_state))
            d = merge_ties(p["dir"])
            idx = np.arange(s.k)
            d[idx, idx] = 0.0
            out.append(RelationProbs(s.ids, merge_ties(p["quad"]), d))
        return out

    # -- explanation ---------------------------------------------------------------------------------
    def weighted_formulas(self) -> list[tuple[float, str]]:
        """(weight, formula text) for every soft expanded formula, in formula order."""
        self.check_is_fitted()
        hard = self._compiled_mln().hard
        return [(float(w), t) for w, t, h in zip(self.weights_, self.formulas_, hard) if not h]

    def learned_mln(self) -> MLN:
        """The learned MLN with every ``+?`` expanded: one weighted formula per weight (hard ones kept hard)."""
        from ..mln.export import expanded_mln
        return expanded_mln(self._compiled_mln(), self.weights_)

    # -- persistence hooks (deskorg.models.registry) ----------------------------------------------------------
    def _to_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        self.check_is_fitted()
        state = {"modalities": self.modalities_, "mln": self.mln_text_, "method": self.method_,
                 "log_likelihood": float(self.log_likelihood_) if np.isfinite(self.log_likelihood_) else None,
                 "n_iter": int(self.n_iter_),
                 "converged": bool(self.converged_), "fit_seconds": float(self.fit_seconds_),
                 "n_scenes": int(self.n_scenes_), "fingerprint": self.fingerprint_}
        return state, {"weights": np.asarray(self.weights_, dtype=np.float64)}

    def _from_state(self, state: dict, arrays: dict[str, np.ndarray]) -> None:
        mods = self.checked_modalities()
        if state.get("modalities") != mods:
            raise InputError(f"state modalities {state.get('modalities')!r} differ from the parameter {mods!r}")
        text = state.get("mln")
        if not isinstance(text, str):
            raise InputError("state has no MLN text")
        mln = parse_mln(text, "<model MLN>")
        declared = len(mln.domains.get("obj", ()))
        if declared:  # a scene's objects are its constants: declared ones would join every desk's grounding
            raise InputError(f"the model's MLN declares {declared:,} constants of type obj, expected none (a desk "
                             "MLN takes its objects from each scene)")
        compiled = Compiled(mln, QUERY)
        w = arrays.get("weights")
        if w is None or w.dtype.kind != "f" or w.shape != (compiled.n_formulas,):
            raise InputError(f"weights: expected {compiled.n_formulas} float weights for the MLN's formulas, got "
                             f"{None if w is None else (w.dtype, w.shape)}")
        if not np.isfinite(w).all():
            raise InputError("weights: not all finite")
        fp = state.get("fingerprint")
        if not (isinstance(fp, str) and len(fp) == 64):
            raise InputError("fingerprint is not a SHA-256 hex digest")
        self.modalities_ = mods
        self.mln_text_ = text
        self._compiled = compiled
        self.weights_ = w.astype(np.float64)
        self.formulas_ = compiled.texts()
        self.method_ = str(state.get("method", ""))
        ll = state.get("log_likelihood")
        self.log_likelihood_ = float("nan") if ll is None else float(ll)
        self.n_iter_ = int(state.get("n_iter", 0))
        self.converged_ = bool(state.get("converged", False))
        self.fit_seconds_ = float(state.get("fit_seconds", 0.0))
        self.n_scenes_ = int(state["n_scenes"])
        self.fingerprint_ = fp
