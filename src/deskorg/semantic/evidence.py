"""Per person, the explanation the examples support: what things are (the embedding) or an attribute.

:class:`ExplainedPlacer` weighs two kinds of evidence for each place:

- **kind** (category and function): the embedding learners of :mod:`deskorg.semantic.places` (the
  transductive prototype, the prototype and the category-word rule, mixed with the weights :data:`EXPLAINED_WEIGHTS` names for the encoder);
  a receptacle with no example is reached by its own name's embedding, at ``empty_scale`` of the mass;
- **an attribute** (:mod:`deskorg.semantic.attributes`: colour, tone, material, size, weight, owner, state,
  packaging, temperature, fragility, hazard, frequency, or the study's attributes an object carries): each
  place's examples' values, and the value its own name states (``blue tray``, ``Leo's cubby``) as
  ``name_weight`` of an example.

For one person it tries the embedding alone and the embedding times each attribute's evidence (raised to
``strength``), and keeps the one with the most of its own examples right by leave-one-out, in folds that
mimic placing a new object (``loo="matched"``: the held-out example's place keeps the weight of the others,
as no place is an example short when new objects come, and the held-out name is among the objects to place
only when the scene has some).  An attribute
must be ahead of the embedding alone by ``margin`` examples (``knowledge_margin`` more for one only the
world knowledge gives: fragility, hazard, frequency); on a tie (``ties="stated"``) it wins only when it
explains the examples by itself (each value is in one place, and each has a value, or, for a key a name can
state, each example of the places those values are in: ``light`` things in one hamper, ``dark`` in the other,
the rest by kind; ``ties="pure"`` asks every example to have one).  ``explanation_`` says it in words (``"sorts by colour"``), ``key_`` is the attribute
(``None`` for kind), and ``rules_`` each place's rule in the examples' own words; the rules are what the
placer applies: :func:`apply_rules` places objects with the rules alone.

How the defaults were chosen: by leave-one-out on the seen placements of the TidyBot benchmark (the
choice per person nested inside, so the held-out example never sees its own answer); docs/semantic.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from deskorg.core.params import NONE, Constraint, integer, number, one_of, positive_number
from deskorg.errors import InvalidParameterError

from .attributes import KEYS, STATED_KEYS, TABLE_KEYS, attributes, describe_key, knowledge_table, stated
from .places import (
    BOOL,
    DEFAULT_WEIGHTS,
    ENCODER,
    MEMBERS,
    PLACERS,
    TEMPLATES_PARAM,
    PlaceLearner,
    embed_names,
    encoder_templates,
    softmax,
    unit,
    word_vectors,
)
from .places import object_name as _name

__all__ = ["ExplainedPlacer", "Rule", "apply_rules"]

#: keys only the world knowledge gives (a name hardly ever states them); formality, which the table gives too,
#: needs no margin: garments sort by it or by kind, and the development scenarios lost 3 of 62 with one
_SILENT = ("fragility", "hazard", "frequency")
#: the kind explanation's name (``key_`` is None for it)
KIND = "kind"
#: the keys for which a thing whose name states no value has a value of its own, "none stated" (the
#: "other things" of a mixture: "blue things in the tray, the other office supplies in the drawer")
ABSENT_KEYS = ("color", "owner", "state")
#: the knowledge-table keys the placer reads by default (chosen by leave-one-out on TidyBot's seen placements and,
#: where those tie, on the development scenarios: docs/semantic.md); colour and formality are the table's typical
#: ones, read where the name states none (a banana is yellow, dress pants formal)
DEFAULT_KNOWLEDGE = ("fragility", "hazard", "frequency", "color", "formality")
#: the kind part's members' weights (transductive, prototype, nearest, rule) per encoder, each chosen on TidyBot's
#: seen placements with that encoder (nested leave-one-out, matched protocol; docs/semantic.md): MPNet 624 of 672
#: against 618 with MiniLM's 0.5 transductive and 0.5 rule (each object alone 629 against 618); an encoder not
#: named here gets places.DEFAULT_WEIGHTS
EXPLAINED_WEIGHTS = {"all-mpnet-base-v2": (0.5, 0.25, 0.0, 0.25), "all-MiniLM-L6-v2": DEFAULT_WEIGHTS}


def explained_weights(encoder=None) -> tuple[float, ...]:
    """The kind part's weights chosen for ``encoder`` (default: the default encoder), :data:`EXPLAINED_WEIGHTS`."""
    if encoder is None:
        from .encoder import get_encoder

        encoder = get_encoder()
    return tuple(EXPLAINED_WEIGHTS.get(encoder.name, DEFAULT_WEIGHTS))


@dataclass(frozen=True)
class Rule:
    """One place's rule: the attribute values that send a thing there (``key``/``values``, none for a kind
    rule; :data:`ABSENT` for things whose name states none), whether it takes the values no example has
    (``other``), and the examples whose kind does (``examples``); ``text`` says it in the examples' own words."""

    place: str
    key: str | None
    values: tuple[str, ...]
    examples: tuple[str, ...]
    words: tuple[str, ...] = ()
    other: bool = False
    #: the world-knowledge keys the placer read (a value the name does not state comes from the table for these)
    knowledge: tuple[str, ...] = DEFAULT_KNOWLEDGE

    @property
    def text(self) -> str:
        like = _listing(self.examples)
        kind = f"things like {like}" if like else "things its name suggests (no example)"
        if self.words:
            kind += f" ({' or '.join(self.words)})"
        if self.key is None or not (self.values or self.other):
            return kind
        return f"{_value_words(self.key, self.values, self.other)}; otherwise {kind}"


def _listing(names: Sequence[str], most: int = 4) -> str:
    names = list(dict.fromkeys(names))
    if len(names) > most:
        return ", ".join(names[:most]) + f" and {len(names) - most} more"
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1] if names else ""


#: a key in a few words, for "things with no colour named"
_SHORT = {"color": "colour", "tone": "colour", "state": "state", "packaging": "packaging",
          "temperature": "temperature"}


def _value_words(key: str, values: Sequence[str], other: bool = False) -> str:
    real = [x for x in values if x != ABSENT]
    v = " or ".join(real)
    if not real:
        out = ""
    elif key == "owner":
        out = " or ".join(f"{x.capitalize()}'s" for x in real) + " things"
    elif key == "frequency":
        out = f"things used {v}"
    elif key == "tone":
        out = f"{v}-coloured things"
    elif key == "hazard":
        out = "things with no hazard" if real == ["none"] else f"{v} hazards"
    elif key == "packaging":
        out = f"things in a {v}"
    else:
        out = f"{v} things"
    word = _SHORT.get(key, key)
    more = ([f"things with no {word} named"] if ABSENT in values else []) + ([f"of another {word}"] if other else [])
    if more and not out and ABSENT not in values:
        more[0] = "things " + more[0]
    return " or ".join([out] * bool(out) + more)


@dataclass
class _Context:
    """One scene, embedded once: what every fold of the leave-one-out reuses."""

    places: list[str]
    Z: np.ndarray          # (n, d) the examples, centred
    U: np.ndarray          # (m, d) the scene's other objects, centred
    R: np.ndarray          # (p, d) the places' own names, centred
    y: np.ndarray          # (n,) place index of each example
    A: list[dict]          # attributes of each example
    RA: list[dict]         # attributes each place's name states
    X: list                # the examples as given
    members: dict          # the embedding members, one instance each (the rule's word vectors centred once)
    Zr: np.ndarray         # (n, d) the examples centred on the examples alone (the rule member's space)
    mean_r: np.ndarray     # the examples' mean
    weights: tuple = ()    # the kind part's members' weights (``weights``, else the encoder's)


class ExplainedPlacer(PlaceLearner):
    """The place of each object by the explanation its person's examples support (see the module).

    ``fit(X, y, unlabeled=..., places=...)``: ``places`` are every receptacle (those without an example
    are reachable by their name); ``predict``, ``predict_proba`` (columns ``classes_``, every place),
    ``explanation_``, ``key_``, ``rules_``, :meth:`describe`.  ``templates`` None: the prompt templates chosen
    for the encoder (:func:`~deskorg.semantic.places.encoder_templates`).
    """

    _parameter_constraints = {
        "weights": [NONE, Constraint(f"{len(MEMBERS)} numbers >= 0 ({', '.join(MEMBERS)}), not all 0",
                               lambda v: isinstance(v, (list, tuple)) and len(v) == len(MEMBERS)
                               and all(number(0).test(w) for w in v) and sum(v) > 0)],
        "strength": [number(0, 100)], "name_weight": [number(0, 100)], "smoothing": [positive_number()],
        "margin": [integer(0, 1000)], "empty_scale": [number(0, 1)], "name_mix": [number(0, 1)],
        "rule_center": [one_of("scene", "examples")],
        "knowledge": [BOOL[0], Constraint(f"a sequence of keys of the knowledge table ({', '.join(TABLE_KEYS)})",
                                          lambda v: isinstance(v, (list, tuple)) and all(k in TABLE_KEYS for k in v))],
        "knowledge_margin": [integer(0, 1000)], "ties": [one_of("kind", "likelihood", "pure", "stated")],
        "neighbours": [NONE, number(0, 1)],
        "keys": [Constraint(f"a sequence of attribute keys ({', '.join(KEYS)})",
                            lambda v: isinstance(v, (list, tuple)) and all(k in KEYS for k in v))],
        "absent": [Constraint(f"a sequence of keys a name states ({', '.join(STATED_KEYS)})",
                              lambda v: isinstance(v, (list, tuple)) and all(k in STATED_KEYS for k in v))],
        "unknown": [one_of("kind", "open")], "support": [integer(1, 1000)], "named_knowledge": BOOL,
        "loo": [one_of("plain", "matched")],
        "templates": [NONE, *TEMPLATES_PARAM], "encoder": ENCODER}

    def __init__(self, *, weights: Sequence[float] | None = None, strength: float = 2.0,
                 name_weight: float = 1.0, smoothing: float = 0.1, margin: int = 0, empty_scale: float = 0.5,
                 name_mix: float = 0.1, rule_center: str = "examples",
                 knowledge: bool | Sequence[str] = DEFAULT_KNOWLEDGE, knowledge_margin: int = 2,
                 ties: str = "stated", neighbours: float | None = None, keys: Sequence[str] = KEYS,
                 absent: Sequence[str] = ABSENT_KEYS, unknown: str = "open", support: int = 2, named_knowledge: bool = False, loo: str = "matched",
                 templates: Sequence[str] | None = None, encoder=None):
        self.weights = weights
        self.strength = strength
        self.name_weight = name_weight
        self.smoothing = smoothing
        self.margin = margin
        self.empty_scale = empty_scale
        self.name_mix = name_mix
        self.rule_center = rule_center
        self.knowledge = knowledge
        self.knowledge_margin = knowledge_margin
        self.ties = ties
        self.neighbours = neighbours
        self.keys = keys
        self.absent = absent
        self.unknown = unknown
        self.support = support
        self.named_knowledge = named_knowledge
        self.loo = loo
        self.templates = templates
        self.encoder = encoder

    # -- fitting -----------------------------------------------------------------------------------------
    def _context(self, X, y, unlabeled, places) -> _Context:
        names = [_name(x) for x in X]
        extra = [_name(u) for u in unlabeled]
        places = list(dict.fromkeys([*(places or ()), *sorted(set(y))]))
        S = embed_names(names + extra + places, encoder=self.encoder, templates=self.templates)
        n, m = len(names), len(extra)
        self.mean_ = S[:n + m].mean(0)
        # the rule member's words are chosen and matched centred on the examples alone when rule_center is
        # "examples", so a place's words do not change with the objects being placed
        self.rule_mean_ = S[:n].mean(0) if self.rule_center == "examples" else self.mean_
        Z = unit(S - self.mean_)
        members = {}
        weights = tuple(self.weights) if self.weights is not None else explained_weights(self.encoder)
        for w, member in zip(weights, MEMBERS):
            if w:
                est = PLACERS[member](encoder=self.encoder, templates=encoder_templates(self.encoder)
                                      if self.templates is None else self.templates)
                est.mean_ = self.rule_mean_ if member == "rule" else self.mean_
                members[member] = est
        self.knowledge_ = _knowledge_keys(self.knowledge, places, self.named_knowledge)
        A = [attributes(x, knowledge=self.knowledge_) for x in X]
        if self.neighbours:
            _fill_from_neighbours(A, [_name(x) for x in X], self)
        return _Context(places, Z[:n], Z[n:n + m], Z[n + m:], np.array([places.index(p) for p in y]),
                        A, [stated(p) for p in places], list(X),
                        members, unit(S[:n] - self.rule_mean_), self.rule_mean_, weights)

    def fit(self, X: Sequence, y: Sequence[str], *, unlabeled: Sequence = (), places: Sequence[str] | None = None):
        """Learn from objects ``X`` placed at ``y``; ``unlabeled`` are the scene's objects to place (inputs, not
        answers), ``places`` every place they may go (default: the places of ``y``)."""
        self.check_params()
        X, y = list(X), [str(p) for p in y]
        if not X or len(X) != len(y):
            raise InvalidParameterError(f"fit needs one place per object and at least one object "
                                        f"(got {len(X)} objects, {len(y)} places)")
        ctx = self._context(X, y, list(unlabeled), places)
        self.ctx_ = ctx
        self.classes_ = np.array(ctx.places)
        self.key_, self.scores_ = _select(ctx, self, np.arange(len(ctx.X)))
        self.explanation_ = _explanation(ctx, self.key_)
        self.rules_ = _rules(ctx, self.key_, self)
        return self

    def predict_proba(self, X: Sequence) -> np.ndarray:
        """Probabilities, one column per place in ``classes_``."""
        self.check_is_fitted()
        X = list(X)
        ctx = self.ctx_
        Sq = embed_names([_name(x) for x in X], encoder=self.encoder, templates=self.templates)
        Q = (unit(Sq - self.mean_), unit(Sq - self.rule_mean_))
        QA = [attributes(x, knowledge=self.knowledge_) for x in X]
        if self.neighbours:
            _fill_from_neighbours(QA, [_name(x) for x in X], self)
        return _probs(ctx, np.arange(len(ctx.X)), Q, QA, self.key_, self, U=ctx.U)

    def decision_function(self, X: Sequence) -> np.ndarray:
        """The same as :meth:`predict_proba`."""
        return self.predict_proba(X)

    def describe(self) -> dict[str, str]:
        """Each place's rule in the examples' own words (``{"blue tray": "blue things; otherwise ..."}``)."""
        return {r.place: r.text for r in self.rules_}


def _knowledge_keys(knowledge, places: Sequence[str], named: bool) -> tuple[str, ...]:
    """The knowledge-table keys read: ``knowledge`` (True: all, False: none), and with ``named`` each key a
    place's name states a value of (``small hamper``: size), so the table's size counts where a place is
    named for one."""
    keys = TABLE_KEYS if knowledge is True else tuple(knowledge or ())
    if named:
        keys += tuple(k for k in TABLE_KEYS if k not in keys and any(k in stated(p) for p in places))
    return keys


def _fill_from_neighbours(A: list[dict], names: list[str], params) -> None:
    """Where the table knows nothing of a name, the knowledge of the table's object nearest it in meaning
    (cosine of their S vectors >= ``params.neighbours``), for the keys ``params.knowledge`` takes."""
    from .attributes import known

    silent = [i for i, n in enumerate(names) if not known(n)]
    if not silent or not params.knowledge:
        return
    table = knowledge_table()
    entries = tuple(table)
    W = word_vectors(entries, params.encoder, "{}")
    Q = embed_names([names[i] for i in silent], encoder=params.encoder, templates=("{}",))
    sims = Q @ W.T
    keys = TABLE_KEYS if params.knowledge is True else tuple(params.knowledge)
    for r, i in enumerate(silent):
        j = int(sims[r].argmax())
        if sims[r, j] >= params.neighbours:
            for k, v in table[entries[j]].items():
                if k in keys:
                    A[i].setdefault(k, v)


# -- the evidence ---------------------------------------------------------------------------------------

def _embedding(ctx: _Context, train: np.ndarray, Q: tuple, U: np.ndarray, params, full=None) -> np.ndarray:
    """(q, places) probabilities from the embedding learners fitted on the examples ``train``; ``Q`` holds the
    queries centred on the scene and centred as the rule member's space is; ``full`` (per place, optional) each
    place's count of examples in the whole scene, for a leave-one-out fold that keeps every place at its weight
    (:meth:`~deskorg.semantic.places.TransductivePlacer._fit`)."""
    Q, Qr = Q
    P = len(ctx.places)
    yt = ctx.y[train]
    have = np.unique(yt)
    out = np.zeros((len(Q), P))
    if len(have):
        for w, member in zip(ctx.weights, MEMBERS):
            if not w:
                continue
            est = ctx.members[member]
            est.classes_ = np.array([ctx.places[j] for j in have])
            rule = member == "rule"
            args = ([ctx.X[i] for i in train], (ctx.Zr if rule else ctx.Z)[train], np.searchsorted(have, yt), U)
            if full is not None and member == "transductive":
                est._fit(*args, full=full[have])
            else:
                est._fit(*args)
            out[:, have] += w * est._proba([None] * len(Q), Qr if rule else Q)
        out /= max(sum(ctx.weights), 1e-12)
    if params.name_mix and len(have):
        # every place's own name as evidence too ("fruit bowl", "laundry basket")
        out = (1 - params.name_mix) * out
        out[:, have] += params.name_mix * softmax(Q @ ctx.R[have].T, 0.05)
    empty = np.setdiff1d(np.arange(P), have)
    if len(empty) and params.empty_scale > 0:
        # a place without an example: its own name, against the other places' prototypes
        protos = np.zeros((P, ctx.Z.shape[1]))
        for j in have:
            protos[j] = ctx.Z[train][yt == j].mean(0)
        protos[empty] = ctx.R[empty]
        pe = softmax(Q @ unit(protos).T, 0.05)[:, empty]
        if not len(have):
            return pe / pe.sum(1, keepdims=True)
        pe = params.empty_scale * pe
        out = out * (1 - pe.sum(1, keepdims=True))
        out[:, empty] = pe
    return out


#: the members :func:`_fold_embeddings` computes for all folds at once; another member's weight makes it fold by fold
_STACKED = ("transductive", "prototype", "rule")


def _fold_embeddings(ctx: _Context, train: np.ndarray, folds: np.ndarray, params, full=None) -> np.ndarray | None:
    """``(len(folds), places)``: row f is ``_embedding(ctx, train without folds[f], (Z, Zr)[folds[f]], fold's
    unlabeled, params, full)[0]``, every fold at once.  Each fold differs from ``train`` only in its held-out
    example's place, so the others' sums, words and prototypes are computed once, and the stacked products keep
    each fold's own shapes (a (1, d) query, the fold's (m, d) unlabeled), so every number is the one the fold by
    fold computation gives.  ``None`` where that does not hold (a held-out example alone in its place, one place
    only, or the nearest member): the caller then goes fold by fold."""
    if not len(folds) or any(w and m not in _STACKED for w, m in zip(ctx.weights, MEMBERS)):
        return None
    yt = ctx.y[train]
    have = np.unique(yt)
    k = len(have)
    counts = np.bincount(yt, minlength=len(ctx.places))
    truth = ctx.y[folds]
    if k < 2 or (counts[truth] < 2).any():  # a fold with one place left, or a place it empties
        return None
    F, P, Z, Zr = len(folds), len(ctx.places), ctx.Z, ctx.Zr
    col = np.searchsorted(have, truth)           # the held-out place's column among ``have``
    # each fold's examples of its held-out place, the held-out one left out (in train's order)
    others = [train[(yt == t) & (train != i)] for i, t in zip(folds, truth)]
    U = ctx.U
    Q = Z[folds][:, None, :]                     # (F, 1, d): each fold's query, as the fold's (1, d)
    out = np.zeros((F, P))
    for w, member in zip(ctx.weights, MEMBERS):
        if not w:
            continue
        est = ctx.members[member]
        if member == "transductive":
            own1 = np.stack([Z[train][yt == j].sum(0) for j in have])
            own = np.repeat(own1[None], F, 0)
            for f, rows in enumerate(others):
                own[f, col[f]] = Z[rows].sum(0)
            if full is not None:
                fk = np.asarray(full[have], dtype=own.dtype)
                fold_counts = np.repeat(counts[have].astype(own.dtype)[None], F, 0)
                fold_counts[np.arange(F), col] -= 1
                short = fold_counts < fk
                if short.any():
                    # the fold's one short place (its held-out one) scaled to the mean length of the others'
                    norms1 = np.sqrt(np.einsum("ij,ij->i", own1, own1))
                    rows = own[np.arange(F), col]
                    norms_t = np.sqrt(np.einsum("ij,ij->i", rows, rows))
                    rest_norms = np.stack([np.delete(norms1, c) for c in col])
                    scale = rest_norms.mean(1) / np.maximum(norms_t, 1e-12)
                    own[np.arange(F), col] = rows * scale[:, None]
            Pt = unit(own)
            if len(U) or params.loo != "matched":
                Uf = np.empty((F, len(U) + 1, Z.shape[1]), dtype=Z.dtype)
                Uf[:, 0], Uf[:, 1:] = Z[folds], U
                for _ in range(est.iters):
                    q = softmax(Uf @ Pt.transpose(0, 2, 1), est.assign_temperature)
                    Pt = unit(own + est.weight * (q.transpose(0, 2, 1) @ Uf))
            proba = softmax((Q @ Pt.transpose(0, 2, 1))[:, 0], est.temperature)
        elif member == "prototype":
            # each place's mean example (PrototypePlacer._fit), the held-out place's without the held-out one
            mean1 = np.stack([Z[train][yt == j].mean(0) for j in have])
            means = np.repeat(mean1[None], F, 0)
            for f, rows in enumerate(others):
                means[f, col[f]] = Z[rows].mean(0)
            proba = softmax((Q @ unit(means).transpose(0, 2, 1))[:, 0], est.temperature)
        else:
            _, W = est._centred_vocabulary()
            words1 = [est._place_words(ctx.Zr[train][yt == j]) for j in have]
            words = np.repeat(np.array(words1)[None], F, 0)
            for f, rows in enumerate(others):
                words[f, col[f]] = est._place_words(Zr[rows])
            S = (Zr[folds][:, None, :] @ W.T)[:, 0]
            scores = S[np.arange(F)[:, None, None], words].max(-1)
            proba = softmax(scores, est.temperature)
        out[:, have] += w * proba
    out /= max(sum(ctx.weights), 1e-12)
    if params.name_mix:
        out = (1 - params.name_mix) * out
        out[:, have] += params.name_mix * softmax((Q @ ctx.R[have].T)[:, 0], 0.05)
    empty = np.setdiff1d(np.arange(P), have)
    if len(empty) and params.empty_scale > 0:
        protos1 = np.zeros((P, Z.shape[1]))
        for j in have:
            protos1[j] = Z[train][yt == j].mean(0)
        protos1[empty] = ctx.R[empty]
        protos = np.repeat(protos1[None], F, 0)
        for f, rows in enumerate(others):
            protos[f, truth[f]] = Z[rows].mean(0)
        pe = softmax((Q @ unit(protos).transpose(0, 2, 1))[:, 0], 0.05)[:, empty]
        pe = params.empty_scale * pe
        out = out * (1 - pe.sum(1, keepdims=True))
        out[:, empty] = pe
    return out


#: the value of a key that a thing's name does not state, for the keys in ``absent`` ("other things")
ABSENT = ""


def _value(a: dict, key: str, params):
    """``a``'s value of ``key``; :data:`ABSENT` where it has none and ``params.absent`` makes that a value."""
    v = a.get(key)
    return ABSENT if v is None and key in params.absent else v


class _Counts:
    """How many examples of each place have each value of one key (``ex``), and the value each place's name
    states (``named``, ``name_weight`` each); a fold holds one example out by subtracting it, not by
    recounting the others."""

    def __init__(self, ctx: _Context, train: np.ndarray, key: str, params):
        P = len(ctx.places)
        self.ex: dict[str, np.ndarray] = {}
        for i in train:
            v = _value(ctx.A[i], key, params)
            if v is not None:
                self.ex.setdefault(v, np.zeros(P))[ctx.y[i]] += 1.0
        self.named: dict[str, np.ndarray] = {}
        if params.name_weight:
            for j, ra in enumerate(ctx.RA):
                v = ra.get(key)
                if v is not None:
                    self.named.setdefault(v, np.zeros(P))[j] += params.name_weight
        self.P = P

    def candidate(self, support: int = 1) -> bool:
        """Whether the values tell places apart somewhere: two values among the examples, at least ``support``
        examples with a value (not :data:`ABSENT`), and at least two places with one."""
        where = set()
        for c in (*self.ex.values(), *self.named.values()):
            where |= set(np.flatnonzero(c).tolist())
        stating = sum(float(c.sum()) for v, c in self.ex.items() if v != ABSENT)
        return len(where) >= 2 and len(self.ex) >= 2 and stating >= max(support, 1)

    def shift(self, v, place: int, by: float) -> None:
        if v is not None:
            self.ex[v][place] += by

    def openness(self) -> np.ndarray:
        """Per place, how many of its examples have a value no other example of it has (each thing without a
        value counting as one): a Good-Turing count of the values it takes that no example shows."""
        out = np.zeros(self.P)
        for v, c in self.ex.items():
            out += c if v == ABSENT else (c == 1)
        return out

    def evidence(self, values: Sequence, params) -> np.ndarray:
        """(q, places): each place's share of the examples (and of its name) with the query's value; a value
        no example has by ``params.unknown`` ("kind": none, "open": the places' :meth:`openness`)."""
        out = np.ones((len(values), self.P))
        opened = None
        for r, v in enumerate(values):
            if v is None:
                continue
            c = self.ex.get(v, 0) + self.named.get(v, 0)
            if np.sum(c) > 0:
                out[r] = c + params.smoothing
            elif params.unknown == "open":
                opened = self.openness() if opened is None else opened
                if opened.sum() > 0:
                    out[r] = opened + params.smoothing
        return out / out.sum(1, keepdims=True)


def _probs(ctx, train, Q, QA, key, params, U, full=None) -> np.ndarray:
    p = _embedding(ctx, train, Q, U, params, full)
    if key is not None:
        values = [_value(a, key, params) for a in QA]
        p = p * _Counts(ctx, train, key, params).evidence(values, params) ** params.strength
    return p / np.maximum(p.sum(1, keepdims=True), 1e-300)


def _fold_unlabeled(ctx: _Context, i: int, loo: str) -> np.ndarray:
    """The unlabeled objects of the fold holding example ``i`` out: it is among them, as an object to place is
    among the scene's; "matched" leaves it out when the scene has none (each object placed alone)."""
    if loo == "matched" and not len(ctx.U):
        return ctx.U
    return np.vstack([ctx.Z[i:i + 1], ctx.U])


def _choose(ctx: _Context, params, train: np.ndarray | None = None) -> dict:
    """Leave-one-out on the examples ``train`` (default: all) for the kind and each key whose values tell the
    places apart: ``{key or None: (hits, mean log-probability of the truth)}``."""
    train = np.arange(len(ctx.X)) if train is None else train
    counts = {k: c for k in params.keys if (c := _Counts(ctx, train, k, params)).candidate(params.support)}
    hits = {k: 0 for k in [None, *counts]}
    ll = {k: 0.0 for k in hits}
    per_place = np.bincount(ctx.y[train], minlength=len(ctx.places))
    full = per_place if params.loo == "matched" else None
    folds = train if len(train) > 1 else train[:0]
    # every fold whose held-out example leaves its place another example at once; the others one by one
    together = folds[per_place[ctx.y[folds]] >= 2]
    stacked = _fold_embeddings(ctx, train, together, params, full)
    row = {int(i): f for f, i in enumerate(together)} if stacked is not None else {}
    for i in folds:
        if int(i) in row:
            emb = stacked[row[int(i)]]
        else:
            U = _fold_unlabeled(ctx, i, params.loo)
            emb = _embedding(ctx, train[train != i], (ctx.Z[i:i + 1], ctx.Zr[i:i + 1]), U, params, full)[0]
        truth = ctx.y[i]
        for k in hits:
            p = emb
            if k is not None:
                v = _value(ctx.A[i], k, params)
                counts[k].shift(v, truth, -1.0)
                p = emb * counts[k].evidence([v], params)[0] ** params.strength
                counts[k].shift(v, truth, 1.0)
            p = p / max(p.sum(), 1e-300)
            hits[k] += int(p.argmax() == truth)
            ll[k] += float(np.log(p[truth] + 1e-9))
    n = max(len(train), 1)
    return {k: (hits[k], ll[k] / n) for k in hits}


def _pure(ctx: _Context, train: np.ndarray, key: str, params) -> bool:
    """Whether every example of ``train`` has a value of ``key`` and each value is in one place only; with
    ``params.ties == "stated"`` also where only some have one (not for a key only the world knowledge gives), if
    each value is in one place, at least two places hold them and every example of those places has one (the key
    explains the places it speaks of)."""
    where: dict[str, int] = {}
    valued = set()
    for i in train:
        v = _value(ctx.A[i], key, params)
        if v is None:
            if params.ties != "stated" or key in _SILENT:
                return False
            continue
        if where.setdefault(v, int(ctx.y[i])) != ctx.y[i]:
            return False
        valued.add(int(i))
    if len(valued) == len(train):
        return True
    places = set(where.values())
    return len(places) >= 2 and all(int(i) in valued for i in train if int(ctx.y[i]) in places)


def _best(scores: dict, params, pure=()):
    """The key with the most examples right, ahead of the kind alone by ``margin`` (``knowledge_margin`` more
    for a key only the world knowledge gives); a tie with that need wins by ``ties``; ``None`` is the kind."""
    base = scores[None]
    best, best_key = None, base
    for k, s in scores.items():
        need = base[0] + params.margin + (params.knowledge_margin if k in _SILENT else 0)
        if k is None or s[0] < need:
            continue
        if s[0] == need and not ((params.ties == "likelihood" and s[1] > base[1]) or (params.ties in ("pure", "stated") and k in pure)):
            continue
        if s > best_key:
            best, best_key = k, s
    return best


def _select(ctx: _Context, params, train: np.ndarray) -> tuple[str | None, dict]:
    """The explanation the examples ``train`` support (a key, or None for the kind), and every one's score."""
    scores = _choose(ctx, params, train)
    return _best(scores, params, [k for k in scores if k is not None and _pure(ctx, train, k, params)]), scores


def _explanation(ctx: _Context, key) -> str:
    if key is None:
        return "sorts by kind (what things are and what they are for)"
    stating = sum(key in a for a in ctx.A)
    if stating == len(ctx.A):
        return f"sorts by {describe_key(key)}"
    return f"sorts by kind, and by {describe_key(key)} where a thing has one"


def _rules(ctx: _Context, key, params) -> list[Rule]:
    have = sorted({int(j) for j in ctx.y})
    words = {}
    rule = ctx.members.get("rule")
    if rule is not None and len(have) >= 2:
        # the rule member as the placer applies it: fitted on every example, in its own centring
        rule.classes_ = np.array([ctx.places[j] for j in have])
        rule._fit(ctx.X, ctx.Zr, np.searchsorted(have, ctx.y), ctx.U)
        words = {p: tuple(w) for p, w in rule.rules_.items()}
    counts = _Counts(ctx, np.arange(len(ctx.X)), key, params) if key is not None else None
    opened = counts.openness() if counts is not None and params.unknown == "open" else None
    out = []
    for j, place in enumerate(ctx.places):
        examples = tuple(_name(ctx.X[i]) for i in range(len(ctx.X)) if ctx.y[i] == j)
        values = ()
        if counts is not None:
            values = tuple(v for v, c in [*counts.ex.items(), *counts.named.items()] if c[j] > 0)
            values = tuple(dict.fromkeys(sorted(values, key=lambda v: (v == ABSENT, v))))
        other = bool(opened is not None and opened.sum() > 0 and opened[j] > 0)
        out.append(Rule(place, key, values, examples, words.get(place, ()), other, tuple(params.knowledge_)))
    return out


def apply_rules(rules: Sequence[Rule], objects: Sequence, *, encoder=None,
                knowledge: bool | Sequence[str] | None = None) -> list[str]:
    """Place ``objects`` with the printed ``rules`` alone (the world knowledge the placer read, ``Rule.knowledge``,
    unless ``knowledge`` says other keys): an object
    whose attribute value some rules name (:data:`ABSENT` for one whose name states none, where a rule names
    that) goes to one of their places, one whose value no rule names to one of the places that take other
    values (``other``); the place among those, or among all when the rules say nothing of the object, whose
    examples' mean embedding (of the rules' example names, centred on them) is nearest, or the one place
    allowed.  A place with no example is reached only by its values."""
    rules = list(rules)
    keyed = [r for r in rules if r.key is not None]
    if knowledge is None:
        knowledge = rules[0].knowledge if rules else DEFAULT_KNOWLEDGE
    allowed: list[list[Rule]] = []
    for obj in objects:
        a = attributes(obj, knowledge=knowledge)
        ok = rules
        if keyed:
            v = a.get(keyed[0].key)
            if v is None and any(ABSENT in r.values for r in keyed):
                v = ABSENT
            if v is not None:
                ok = [r for r in keyed if v in r.values] or [r for r in keyed if r.other] or rules
        allowed.append(ok)
    with_examples = [r for r in rules if r.examples]
    names = [n for r in with_examples for n in r.examples]
    S = embed_names(names + [_name(o) for o in objects], encoder=encoder)
    Z = unit(S - (S[:len(names)].mean(0) if names else 0))
    protos, k = [], 0
    for r in with_examples:
        protos.append(Z[k:k + len(r.examples)].mean(0))
        k += len(r.examples)
    sims = Z[len(names):] @ unit(np.stack(protos)).T if protos else np.zeros((len(objects), 0))
    out = []
    for row, ok in zip(sims, allowed):
        places = {r.place for r in ok}
        idx = [c for c, r in enumerate(with_examples) if r.place in places]
        if len(ok) == 1 or not idx:
            out.append(ok[0].place)
        else:
            out.append(with_examples[max(idx, key=lambda c: row[c])].place)
    return [str(p) for p in out]


def loo_accuracy(scenes: Sequence[tuple], params: ExplainedPlacer, protocol: str = "plain",
                 misses: list | None = None) -> tuple[int, int, dict]:
    """Nested leave-one-out on the examples of ``scenes`` (``(X, y, unlabeled, places)``): each example placed
    by the placer fitted on the scene's other examples, its explanation chosen on those alone.  ``protocol``
    "plain" leaves the held-out example's place one example light; "matched" keeps it at the weight of the
    others (:meth:`~deskorg.semantic.places.TransductivePlacer._fit`), as every place is when new objects
    are placed.  Returns ``(hits, total, {explanation key: times chosen})``; nothing but the examples is
    scored.  ``misses`` (a list) gets ``(scene index, example index, place predicted, key)`` of each miss."""
    if protocol not in ("plain", "matched"):
        raise InvalidParameterError(f"protocol {protocol!r} is not 'plain' or 'matched'")
    hits = total = 0
    chosen: dict = {}
    params.check_params()
    for s, (X, y, unlabeled, places) in enumerate(scenes):
        ctx = params._context(list(X), [str(p) for p in y], list(unlabeled), places)
        every = np.arange(len(ctx.X))
        full = np.bincount(ctx.y, minlength=len(ctx.places)) if protocol == "matched" else None
        for i in every:
            rest = every[every != i]
            key, _ = _select(ctx, params, rest)
            chosen[key or KIND] = chosen.get(key or KIND, 0) + 1
            p = _probs(ctx, rest, (ctx.Z[i:i + 1], ctx.Zr[i:i + 1]), [ctx.A[i]], key, params,
                       _fold_unlabeled(ctx, i, protocol), full)
            got = int(p[0].argmax())
            hits += int(got == ctx.y[i])
            total += 1
            if misses is not None and got != ctx.y[i]:
                misses.append((s, int(i), ctx.places[got], key))
    return hits, total, chosen
