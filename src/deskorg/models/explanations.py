"""Explanations people can read: an MLN's strongest formulas, a forest's feature importances.

For the ``mln`` model, :func:`explain` lists the formulas with the largest
weights in formula syntax and as a plain sentence ("an object rated 5 for
utility tends to sit north-west of one rated 3 (weight 3.2)").  The weights
of every person's desk MLN are comparable: same formulas, same Gaussian
prior, and each group of formulas that differ only in the query value sums
to zero (see :mod:`deskorg.models.mln`), so a weight is a log-odds against the
group's average.

A formula and its mirror image (``a(?o1,x) ^ a(?o2,y) ^ dir(?o1,?o2,E)`` and
``a(?o1,y) ^ a(?o2,x) ^ dir(?o1,?o2,W)``: the same pair seen from the other
object) say one thing, so only the stronger is listed, with the other's weight.

For the forests it lists the features the trees split on most (the share of
split nodes testing each feature: the model file keeps the trees' structure
but not their impurity decreases, so split counts are what can be measured),
each with its direction: the label whose share the feature raises most at
those nodes, e.g. "heavy objects go to quadrant 3 (front left) more often
(41% against 22% of the objects without it, where the trees split on it)".
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..core.domain import DIRECTIONS, QUADRANTS, RELATIONS, opposite
from ..errors import InputError
from .base import FORMULAS, TREES, capabilities

#: quadrant -> where it is, seen by the person at the desk (+y is the far side)
QUADRANT_NAMES = {1: "back right", 2: "back left", 3: "front left", 4: "front right"}
_DIR_WORDS = {"E": "east", "NE": "north-east", "N": "north", "NW": "north-west", "W": "west",
              "SW": "south-west", "S": "south", "SE": "south-east"}


@dataclass(frozen=True)
class Explanation:
    """One line of an explanation: the formula (or feature), its weight (or importance), a sentence."""

    formula: str
    weight: float
    sentence: str


def _attr_phrase(attr: str, value: str, first: bool) -> str:
    """'a red object' / 'a red one', 'an object rated 5 for utility' / 'one rated 5'."""
    noun = "object" if first else "one"
    if attr == "utility":
        return f"an object rated {value} for utility" if first else f"one rated {value}"
    if value == "other":
        return f"an object of another {'colour' if attr == 'color' else attr}" if first else \
            f"one of another {'colour' if attr == 'color' else attr}"
    if attr == "shape":
        return f"a {value}"
    art = "an" if value[:1] in "aeiou" else "a"
    return f"{art} {value} {noun}"


def _relation_phrase(rel: str) -> str:
    if rel in _DIR_WORDS:
        return f"sit {_DIR_WORDS[rel]} of"
    if rel == "IN":
        return "sit inside"
    return "sit in another quadrant than (or hold)"


def formula_sentence(formula: str, weight: float) -> str:
    """A plain sentence for a desk-MLN formula such as ``utility(?o1,5) ^ utility(?o2,3) ^ dir(?o1,?o2,NW)``.

    Formulas of another shape get a generic sentence.
    """
    from ..mln.parse import And, Atom, Const, Var, parse_mln

    tends = "tends to" if weight >= 0 else "tends not to"
    try:
        node = parse_mln("t = {X}\nquad(obj, quad!)\ndir(obj, obj, dir!)\n"
                         + "".join(f"{a}(obj, {a})\n" for a in ("color", "shape", "size", "weight", "rigidity",
                                                                "utility"))
                         + f"0 {formula}\n").formulas[0].node
    except ValueError:
        return f"the formula {formula} {'holds more' if weight >= 0 else 'holds less'} often (weight {weight:.2f})"
    parts = node.children if isinstance(node, And) else (node,)
    if not all(isinstance(p, Atom) and all(isinstance(a, (Var, Const)) for a in p.args) for p in parts):
        return f"the formula {formula} {'holds more' if weight >= 0 else 'holds less'} often (weight {weight:.2f})"
    attrs: dict[str, list[str]] = {}
    quad = dirs = None
    for p in parts:
        if p.pred == "quad" and isinstance(p.args[1], Const):
            quad = (p.args[0], p.args[1].value)
        elif p.pred == "dir" and isinstance(p.args[2], Const):
            dirs = (p.args[0], p.args[1], p.args[2].value)
        elif isinstance(p.args[1], Const) and isinstance(p.args[0], Var):
            attrs.setdefault(p.args[0].name, []).append(f"{p.pred}={p.args[1].value}")
    w = f"(weight {weight:.2f})"

    def who(var, first):
        items = attrs.get(var.name, []) if isinstance(var, Var) else []
        if not items:
            return "an object" if first else "another"
        phrases = [_attr_phrase(*it.split("=", 1), first=first) for it in items]
        return phrases[0] + "".join(f" that is also {ph.split(' ', 1)[1]}" for ph in phrases[1:])

    if quad is not None and dirs is None:
        q = int(quad[1]) if quad[1].isdigit() else quad[1]
        where = f"quadrant {q} ({QUADRANT_NAMES[q]})" if q in QUADRANT_NAMES else f"quadrant {q}"
        return f"{who(quad[0], True)} {tends} sit in {where} {w}"
    if dirs is not None and quad is None:
        return f"{who(dirs[0], True)} {tends} {_relation_phrase(dirs[2])} {who(dirs[1], False)} {w}"
    return f"the formula {formula} {'holds more' if weight >= 0 else 'holds less'} often {w}"


# the eight directions by their opposite (core.domain.opposite); NONE seen from the other object is NONE too
_MIRROR = {**{d: opposite(d) for d in DIRECTIONS}, "NONE": "NONE"}
_PAIR = re.compile(r"^(\w+)\(\?o1,([^)]+)\) \^ \1\(\?o2,([^)]+)\) \^ dir\(\?o1,\?o2,(\w+)\)$")


def mirror_formula(formula: str) -> str | None:
    """The formula that says the same as a desk-MLN pair formula seen from the other object
    (``color(?o1,red) ^ color(?o2,blue) ^ dir(?o1,?o2,E)`` -> ``color(?o1,blue) ^ color(?o2,red) ^
    dir(?o1,?o2,W)``); ``None`` for any other formula, and for ``IN`` (inside has no mirror relation)."""
    m = _PAIR.match(formula)
    if m is None or m.group(4) not in _MIRROR:
        return None
    attr, x1, x2, d = m.groups()
    return f"{attr}(?o1,{x2}) ^ {attr}(?o2,{x1}) ^ dir(?o1,?o2,{_MIRROR[d]})"


def _without_mirrors(items: list[tuple[float, str]]) -> list[tuple[float, str, float | None]]:
    """``(weight, formula)`` sorted strongest first, each mirror pair kept once (the stronger), with the
    other's weight."""
    weight = {f: w for w, f in items}
    seen: set[str] = set()
    out = []
    for w, f in items:
        if f in seen:
            continue
        m = mirror_formula(f)
        if m is not None and m != f:
            seen.add(m)
        out.append((w, f, weight.get(m) if m != f else None))
    return out


#: relation label -> how the first object of a pair sits against the second
_REL_WORDS = {**{k: f"sits {v} of" for k, v in _DIR_WORDS.items()}, "IN": "sits inside",
              "NONE": "sits in another quadrant than"}


def _feature_subject(name: str, pair: bool) -> str:
    """Who a feature is about, in words: ``self:weight=heavy`` -> 'heavy objects', ``b:utility=5`` -> 'the
    second object is rated 5 for utility'."""
    role, _, what = name.partition(":")
    if name == "k":
        return "on desks with more objects"
    attr, _, value = what.partition("=")
    if attr == "utility":
        thing, plain = f"objects rated {value} for utility", f"rated {value} for utility"
    elif value == "other":
        thing, plain = f"objects of another {'colour' if attr == 'color' else attr}", \
            f"of another {'colour' if attr == 'color' else attr}"
    elif attr == "shape":
        thing, plain = f"{value}s", f"a {value}"
    elif value:
        thing, plain = f"{value} objects", value
    else:  # a semantic column (S1, S2 ...: no value): a direction among the name embeddings
        thing, plain = f"objects scoring high on {name}", f"high on {name}"
    if role == "self":
        return thing
    if role == "a":
        return f"when the first object is {plain}, it"
    if role == "b":
        return f"when the second object is {plain}, the first"
    if role.endswith("_count"):
        return f"the more other objects {plain}, the more objects"
    return f"when other objects are {plain}, objects"  # other1..N, others_mean, rest_mean


def _direction(trees, i: int) -> tuple[int, float, float]:
    """At the split nodes testing feature ``i``: the label whose share rises most on the feature's high side,
    that share there and on the low side (each the mean over those nodes of the nodes' label distributions)."""
    nodes = np.flatnonzero(np.asarray(trees.feature) == i)
    hi, lo = trees.value[trees.right[nodes]].mean(0), trees.value[trees.left[nodes]].mean(0)
    c = int(np.argmax(hi - lo))
    return c, float(hi[c]), float(lo[c])


def forest_sentence(trees, names, i: int, share: float, what: str) -> str:
    """A plain sentence with direction for feature ``i`` of a forest (``what``: quadrant or relation)."""
    c, hi, lo = _direction(trees, i)
    subject = _feature_subject(names[i], what == "relation")
    if what == "quadrant":
        q = QUADRANTS[c]
        effect = f"go to quadrant {q} ({QUADRANT_NAMES[q]}) more often"
    else:
        effect = f"{_REL_WORDS.get(RELATIONS[c], RELATIONS[c])} the second more often"
        if subject.endswith(", the first"):  # 'the first sits east of the second' reads as 'of it'
            effect = effect.replace("the second", "it")
    if subject.startswith("on desks"):
        subject, effect = "objects", f"{effect} {subject}"
    return (f"{subject} {effect} ({hi:.0%} against {lo:.0%} without, where the trees split on {names[i]}: "
            f"{share:.1%} of the {what} forest's split nodes)")


def explain(model, top: int = 10) -> list[Explanation]:
    """The ``top`` strongest reasons behind a fitted model's organization.

    ``mln``: the soft formulas with the largest weights.  Forests: the features
    with the largest split shares, quadrant and relation forest together.
    Raises ``ValueError`` for a bad ``top`` or a model it cannot explain.
    """
    if isinstance(top, bool) or not isinstance(top, (int, np.integer)) or top < 1:
        raise InputError(f"top {top!r}: expected a positive integer")
    if FORMULAS in capabilities(model):
        items = _without_mirrors(sorted(model.weighted_formulas(), key=lambda t: -t[0]))[:top]
        return [Explanation(f, w, formula_sentence(f, w) + ("" if mw is None else
                                                           f"; the same seen from the other object: weight {mw:.2f}"))
                for w, f, mw in items]
    if TREES in capabilities(model):
        out = []
        for trees, names, what in ((model.quad_trees_, model.feature_names_, "quadrant"),
                                   (model.rel_trees_, getattr(model, "rel_feature_names_", None), "relation")):
            share = split_shares(trees.feature, trees.n_features)
            names = list(names) if names is not None else [f"x{i}" for i in range(trees.n_features)]
            semantic = getattr(model, "semantic_", None)
            for i in np.argsort(-share, kind="stable"):
                if share[i] > 0:
                    means = ""
                    s_col = names[i].rpartition(":")[2]
                    if semantic is not None and s_col[:1] == "S" and s_col[1:].isdigit():
                        # an S column is a direction among the training names' embeddings: say which
                        means = f" (name embedding direction {semantic.describe(int(s_col[1:]) - 1)})"
                    sentence = forest_sentence(trees, names, int(i), float(share[i]), what)
                    out.append(Explanation(names[i], float(share[i]), sentence.replace(
                        f"split on {names[i]}:", f"split on {names[i]}{means}:", 1)))
        return sorted(out, key=lambda e: -e.weight)[:top]
    raise InputError(f"cannot explain a {type(model).__name__}: it has neither weighted formulas nor trees")


def place_rules(model) -> dict[str, str]:
    """Each named place the model learned, with its rule in category words (``{"drawer": "snack or sweets"}``),
    induced from the training examples alone; empty when its training scenes named no places.

    The rules are stored in the model file when the semantic extra was installed at training; otherwise
    they are induced now, which needs it (:class:`~deskorg.errors.MissingExtraError` says so).
    """
    placer = getattr(model, "places_", None)
    return placer.describe() if placer is not None else {}


def split_shares(feature: np.ndarray, n_features: int) -> np.ndarray:
    """Share of split nodes (``feature >= 0``) that test each feature."""
    f = np.asarray(feature)
    counts = np.bincount(f[f >= 0], minlength=n_features).astype(float)
    return counts / counts.sum() if counts.sum() else counts


__all__ = ["Explanation", "QUADRANT_NAMES", "explain", "forest_sentence", "formula_sentence", "mirror_formula",
           "place_rules", "split_shares"]
assert set(QUADRANT_NAMES) == set(QUADRANTS)
