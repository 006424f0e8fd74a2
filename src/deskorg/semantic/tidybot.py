"""Scenarios in the TidyBot benchmark's schema: read them, place their unseen objects, score the placements.

A scenario (one person's rule, Wu et al. 2023) is a mapping with ``receptacles`` (names), ``seen_placements``
(``[object, receptacle]`` pairs: the examples) and ``unseen_objects`` (names to place) or
``unseen_placements`` (pairs, which are then also the answers to score).  Other keys (``room``, ``tags``,
``seen_objects``) are allowed; ``annotator_notes`` (the rule in words) is never read.

:func:`read_scenarios` validates a YAML file and reports every problem with its line; :func:`tidy` places
every unseen object with a learner of :mod:`deskorg.semantic.places`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources

from deskorg.core.reading import Problem, read_text
from deskorg.errors import InvalidParameterError, SceneFileError

__all__ = ["METHODS", "Scenario", "benchmark_scenarios", "parse_scenarios", "read_scenarios", "tidy"]

from .registry import DEFAULT_PLACE_LEARNER, PLACE_LEARNERS

#: the place learners ``tidy`` offers (the registry's names; the first is the default)
METHODS = tuple(PLACE_LEARNERS)


@dataclass(frozen=True)
class Scenario:
    """One scenario: its receptacles, its examples and the objects to place (with their answers if given)."""

    index: int
    line: int
    receptacles: tuple[str, ...]
    seen: tuple[tuple[str, str], ...]
    unseen_objects: tuple[str, ...]
    answers: tuple[str, ...] | None = None
    tags: tuple[str, ...] = ()


def _line(node) -> int:
    return node.start_mark.line + 1


def _strings(node, field, where, problems, name):
    import yaml

    if not isinstance(node, yaml.SequenceNode):
        problems.append(Problem(name, _line(node), f"{where}: {field}: expected a list of names"))
        return None
    out = []
    for item in node.value:
        if not isinstance(item, yaml.ScalarNode) or not str(item.value).strip():
            problems.append(Problem(name, _line(item), f"{where}: {field}: expected a non-empty name"))
            return None
        out.append(str(item.value))
    return out


def _pairs(node, field, where, problems, name, receptacles):
    import yaml

    if not isinstance(node, yaml.SequenceNode):
        problems.append(Problem(name, _line(node), f"{where}: {field}: expected a list of [object, receptacle] pairs"))
        return None
    out = []
    for item in node.value:
        if not (isinstance(item, yaml.SequenceNode) and len(item.value) == 2
                and all(isinstance(v, yaml.ScalarNode) and str(v.value).strip() for v in item.value)):
            problems.append(Problem(name, _line(item), f"{where}: {field}: expected an [object, receptacle] pair"))
            return None
        obj, rec = (str(v.value) for v in item.value)
        if receptacles is not None and rec not in receptacles:
            close = _close(rec, receptacles)
            problems.append(Problem(name, _line(item.value[1]), f"{where}: {field}: receptacle {rec!r} is not one "
                                                                f"of the receptacles ({', '.join(receptacles)})"
                                                                + (f"; did you mean {close!r}?" if close else "")))
            return None
        earlier = next((r for o, r in out if o == obj), None)
        if earlier is not None and earlier != rec:
            problems.append(Problem(name, _line(item), f"{where}: {field}: {obj!r} is placed in {earlier!r} and "
                                                       f"again in {rec!r}; expected one receptacle per object"))
            return None
        if earlier is None:
            out.append((obj, rec))
    return out


#: the keys a scenario may have (the TidyBot benchmark's); any other is refused with a did-you-mean
KNOWN_KEYS = ("receptacles", "seen_placements", "unseen_objects", "unseen_placements", "seen_objects", "room",
              "tags", "annotator_notes")


def _close(word: str, choices) -> str | None:
    import difflib

    got = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return got[0] if got else None


def parse_scenarios(text: str, name: str) -> list[Scenario]:
    """The scenarios in YAML ``text`` (a list of scenario mappings, or one); ``name`` is used in problems.

    Raises :class:`SceneFileError` listing every problem as ``name:line: scenario N: field: expected``.
    """
    import yaml

    Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    try:
        loader = Loader(text)
        try:
            root = loader.get_single_node()
        finally:
            loader.dispose()
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None) or getattr(e, "context_mark", None)
        raise SceneFileError([Problem(name, mark.line + 1 if mark else None,
                                      f"not valid YAML: {getattr(e, 'problem', None) or e}")]) from None
    if root is None:
        raise SceneFileError([Problem(name, None, "expected a list of scenarios, found an empty file")])
    nodes = root.value if isinstance(root, yaml.SequenceNode) else [root]
    if not nodes:
        raise SceneFileError([Problem(name, _line(root), "expected a list of scenarios, found an empty list ([])")])
    problems: list[Problem] = []
    scenarios = []
    for i, node in enumerate(nodes):
        where = f"scenario {i + 1}"
        if not isinstance(node, yaml.MappingNode):
            problems.append(Problem(name, _line(node), f"{where}: expected a mapping with receptacles, "
                                                      f"seen_placements and unseen_objects or unseen_placements"))
            continue
        fields = {}
        before = len(problems)
        for k, v in node.value:
            if not isinstance(k, yaml.ScalarNode):
                problems.append(Problem(name, _line(k), f"{where}: expected a key (a name), found a "
                                                        f"{'list' if isinstance(k, yaml.SequenceNode) else 'mapping'}"))
                continue
            key = str(k.value)
            if key in fields:
                problems.append(Problem(name, _line(k), f"{where}: {key}: given twice (first at line "
                                                        f"{_line(fields[key])}); expected each key once"))
            elif key not in KNOWN_KEYS:
                close = _close(key, KNOWN_KEYS)
                problems.append(Problem(name, _line(k), f"{where}: {key}: not a scenario key" +
                                        (f"; did you mean {close!r}?" if close else
                                         f" (expected {', '.join(KNOWN_KEYS)})")))
            fields[key] = v
        for req in ("receptacles", "seen_placements"):
            if req not in fields:
                problems.append(Problem(name, _line(node), f"{where}: {req}: missing"))
        if "unseen_objects" not in fields and "unseen_placements" not in fields:
            problems.append(Problem(name, _line(node), f"{where}: unseen_objects or unseen_placements: missing"))
        if len(problems) > before:
            continue
        recs = _strings(fields["receptacles"], "receptacles", where, problems, name)
        if recs is not None and len(set(recs)) != len(recs):
            problems.append(Problem(name, _line(fields["receptacles"]), f"{where}: receptacles: a name is repeated"))
            recs = None
        if recs is None:
            continue
        seen = _pairs(fields["seen_placements"], "seen_placements", where, problems, name, recs)
        answers = None
        if "unseen_placements" in fields:
            pairs = _pairs(fields["unseen_placements"], "unseen_placements", where, problems, name, recs)
            if pairs is None:
                continue
            unseen, answers = [o for o, _ in pairs], [r for _, r in pairs]
            if "unseen_objects" in fields:
                listed = _strings(fields["unseen_objects"], "unseen_objects", where, problems, name)
                if listed is not None and sorted(listed) != sorted(unseen):
                    problems.append(Problem(name, _line(fields["unseen_objects"]),
                                            f"{where}: unseen_objects: expected the objects of unseen_placements"))
        else:
            unseen = _strings(fields["unseen_objects"], "unseen_objects", where, problems, name)
        if seen is None or unseen is None:
            continue
        if not unseen:
            key = "unseen_placements" if "unseen_placements" in fields else "unseen_objects"
            problems.append(Problem(name, _line(fields[key]), f"{where}: {key}: expected at least one object to "
                                                              f"place, found an empty list"))
            continue
        if not seen:
            problems.append(Problem(name, _line(fields["seen_placements"]),
                                    f"{where}: seen_placements: expected at least one example"))
            continue
        tags = ()
        if "tags" in fields:
            tags = tuple(_strings(fields["tags"], "tags", where, problems, name) or ())
        scenarios.append(Scenario(i + 1, _line(node), tuple(recs), tuple(seen), tuple(unseen),
                                  tuple(answers) if answers is not None else None, tags))
    if problems:
        raise SceneFileError(problems)
    return scenarios


def read_scenarios(path: str | os.PathLike) -> list[Scenario]:
    """The scenarios of a YAML file in the TidyBot schema (see :func:`parse_scenarios`)."""
    text, name = read_text(path, "a YAML file of TidyBot scenarios", error=SceneFileError)
    return parse_scenarios(text, name)


def benchmark_scenarios() -> list[Scenario]:
    """The 96 scenarios of the TidyBot benchmark, vendored in ``deskorg/data/tidybot`` (MIT, licence beside it)."""
    path = resources.files("deskorg").joinpath("data/tidybot/scenarios.yml")
    return parse_scenarios(path.read_text(encoding="utf-8"), "tidybot/scenarios.yml")


def _learner(method: str, encoder, weights):
    from .registry import make_place_learner

    if method == "combined":
        return make_place_learner(method, weights=weights, encoder=encoder)
    if method == "explained":
        from .evidence import explained_weights

        return make_place_learner(method, weights=weights if weights is not None else explained_weights(encoder),
                                  encoder=encoder)
    return make_place_learner(method, encoder=encoder)


def balanced_assignment(proba, classes, seen_places: Sequence[str]):
    """The column of each row that maximises the total log-probability when place j takes at most
    ceil(share_j * rows) objects, share_j being its share of the examples (an assumption, see :func:`tidy`)."""
    import math

    import numpy as np
    from scipy.optimize import linear_sum_assignment

    n = proba.shape[0]
    counts = {c: seen_places.count(c) for c in classes}
    total = sum(counts.values())
    slots = [j for j, c in enumerate(classes) for _ in range(math.ceil(counts[c] / total * n))]
    cost = -np.log(proba[:, slots] + 1e-12)
    rows, cols = linear_sum_assignment(cost)
    out = np.empty(n, dtype=int)
    out[rows] = np.array(slots)[cols]
    return out


def tidy(scenarios: Sequence[Scenario], *, method: str = DEFAULT_PLACE_LEARNER, encoder=None,
         weights: Sequence[float] | str | None = None, balanced: bool = False, alone: bool = False,
         progress=None) -> dict:
    """Place every unseen object of every scenario; the predictions as a JSON-ready dict.

    For ``combined`` the members' (:data:`~deskorg.semantic.places.MEMBERS`) weights are ``weights`` if
    given; ``"examples"`` chooses them by leave-one-out on the seen placements of all ``scenarios`` together
    (:func:`deskorg.semantic.places.loo_weights`); ``None`` takes
    :data:`~deskorg.semantic.places.DEFAULT_WEIGHTS` (chosen that way on the TidyBot benchmark's seen
    placements); for ``explained`` the same, with :func:`~deskorg.semantic.evidence.explained_weights` (the encoder's) for ``None``.  The answers are never looked at before scoring.  Each scenario gets ``predictions`` (object, receptacle, confidence and,
    with answers, ``expected``/``correct``), the ``rules`` a :class:`~deskorg.semantic.places.RulePlacer`
    induces per receptacle, and ``correct``/``total`` where answers were given; the top level gets
    ``accuracy``, ``correct``, ``total`` (``None`` without answers).

    ``balanced=True`` adds an assumption: the objects to place are spread over the receptacles in about the
    proportions of the examples (each receptacle takes at most its share, rounded up), and the objects are
    assigned jointly (:func:`balanced_assignment`).  It is off by default: it holds by design in the TidyBot
    benchmark, not necessarily in a person's home.

    ``alone=True`` places each object without the names of the scenario's other objects to place (as if
    each came alone).  ``explained`` (the default, :class:`~deskorg.semantic.evidence.ExplainedPlacer`)
    also says per scenario the ``explanation`` its examples support (``"sorts by colour"``), and its
    ``rules`` are the ones it applies; every receptacle is a candidate, one without an example by its name.
    ``progress(items)`` may wrap the loop over the scenarios (the CLI's progress bar).
    """
    from .encoder import get_encoder
    from .places import DEFAULT_WEIGHTS, MEMBERS, RulePlacer, loo_weights

    if method not in METHODS:
        raise InvalidParameterError(f"method {method!r} is not one of {', '.join(METHODS)}")
    if isinstance(weights, str) and weights != "examples":
        raise InvalidParameterError(f"weights {weights!r}: expected one number per member ({', '.join(MEMBERS)}), "
                                    f"'examples' or None")
    encoder = encoder if encoder is not None else get_encoder()
    chosen = None
    if method in ("combined", "explained"):
        if weights is None:
            from .evidence import explained_weights

            chosen = explained_weights(encoder) if method == "explained" else DEFAULT_WEIGHTS
        elif weights == "examples":
            chosen = loo_weights([([o for o, _ in s.seen], [r for _, r in s.seen], s.unseen_objects)
                                  for s in scenarios], encoder=encoder)[0]
        else:
            chosen = tuple(float(w) for w in weights)
            if len(chosen) != len(MEMBERS):
                raise InvalidParameterError(f"weights {list(chosen)}: expected one per member ({', '.join(MEMBERS)})")
    out, correct, total = [], 0, 0
    for s in (progress(scenarios) if progress is not None else scenarios):
        X, y = [o for o, _ in s.seen], [r for _, r in s.seen]
        unlabeled = () if alone else s.unseen_objects
        est = _learner(method, encoder, chosen).fit(X, y, unlabeled=unlabeled, places=s.receptacles)
        if method == "explained":
            rules, explanation = est.describe(), est.explanation_
        else:
            rules, explanation = RulePlacer(encoder=encoder).fit(X, y, unlabeled=unlabeled).describe(), None
        preds = []
        if s.unseen_objects:
            proba = est.predict_proba(list(s.unseen_objects))
            best = (balanced_assignment(proba, list(est.classes_), y) if balanced else proba.argmax(1))
            for k, obj in enumerate(s.unseen_objects):
                j = int(best[k])
                p = {"object": obj, "receptacle": str(est.classes_[j]), "confidence": round(float(proba[k, j]), 4)}
                if s.answers is not None:
                    p["expected"] = s.answers[k]
                    p["correct"] = p["receptacle"] == s.answers[k]
                preds.append(p)
        entry = {"scenario": s.index, "line": s.line, "receptacles": list(s.receptacles), "tags": list(s.tags),
                 "predictions": preds, "rules": rules}
        if explanation is not None:
            entry["explanation"] = explanation
        if s.answers is not None:
            entry["correct"] = sum(p["correct"] for p in preds)
            entry["total"] = len(preds)
            correct += entry["correct"]
            total += entry["total"]
        out.append(entry)
    scored = any(s.answers is not None for s in scenarios)
    result = {"method": method, "balanced": balanced, "alone": alone, "encoder": {"name": encoder.name, "weights_sha256": encoder.weights_hash},
              "accuracy": (correct / total if total else None) if scored else None,
              "correct": correct if scored else None, "total": total if scored else None}
    if chosen is not None:
        result["weights"] = dict(zip(MEMBERS, chosen))
        result["weights_from"] = ("these scenarios' seen placements" if weights == "examples" else
                                  "the TidyBot benchmark's seen placements" if weights is None else "given")
    result["scenarios"] = out
    return result
