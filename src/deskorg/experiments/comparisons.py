"""Which conditions an experiment compares (:func:`default_comparisons`: the study's V -> HV, HV -> HUV,
U -> HU, and the random baseline against each model) and Welch's t-tests of them (:func:`welch_tests`)."""

from __future__ import annotations

from typing import Any, Mapping, Sequence

from ..core.domain import MODALITY_SETS
from ..errors import InputError
from .results import SCORE_FIELD
from .specs import BASELINE, MODALITY_TESTS, SCORINGS
from .stats import welch


def default_comparisons(models: Sequence[str], modalities: Sequence[str]) -> list[tuple[tuple[str, str], ...]]:
    """The study's tests: V->HV, HV->HUV, U->HU for each learned model, and random -> each model.

    A model is compared with the baseline at the richest modality set of the run.
    """
    out = []
    for m in models:
        if m == BASELINE:
            continue
        out += [((m, a), (m, b)) for a, b in MODALITY_TESTS if a in modalities and b in modalities]
    if BASELINE in models and modalities:
        richest = max(modalities, key=lambda s: (len(s), MODALITY_SETS.index(s) if s in MODALITY_SETS else -1))
        out += [((BASELINE, richest), (m, richest)) for m in models if m != BASELINE]
    return out


def welch_tests(folds: Sequence[Mapping[str, Any]], comparisons, scoring: str = "decoded") -> list[dict[str, Any]]:
    """Welch's t-test of each comparison ``(a, b)`` over pooled fold accuracies, per protocol and noise level.

    ``scoring`` (one of :data:`SCORINGS`) picks the fold accuracy compared; each test records it.
    A comparison with a condition that has no folds (e.g. every fit skipped) is left out.
    """
    field = score_field(scoring)
    groups: dict[tuple, dict[tuple, list[float]]] = {}
    for r in folds:
        groups.setdefault((r["protocol"], r["noise"]), {}).setdefault((r["model"], r["modalities"]), []).append(
            r[field])
    out = []
    for (protocol, noise), conds in groups.items():
        for a, b in comparisons:
            if a not in conds or b not in conds:
                continue
            w = welch(conds[a], conds[b])
            out.append({"protocol": protocol, "noise": noise, "a": {"model": a[0], "modalities": a[1]},
                        "b": {"model": b[0], "modalities": b[1]}, "label": f"{a[0]} {a[1]} -> {b[0]} {b[1]}",
                        "scoring": scoring, **w.as_dict()})
    return out


def score_field(scoring: str) -> str:
    if scoring not in SCORE_FIELD:
        raise InputError(f"scoring {scoring!r} is not known; expected one of {', '.join(SCORINGS)}")
    return SCORE_FIELD[scoring]

