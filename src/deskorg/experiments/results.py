"""An experiment's results (:class:`Results`, ``docs/results.md``): fold records, their aggregates per
condition and person, and the JSON/CSV files they are kept in (:func:`write_results`, :func:`load_results`)."""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..core.files import atomic_write_text
from ..errors import InputError
from .stats import mean_ci

#: fold-record fields compared across runs (timings live in Results.run)
FOLD_FIELDS: tuple[str, ...] = (
    "protocol", "model", "modalities", "person", "noise", "fold", "n", "train", "accuracy", "quad_accuracy",
    "rel_accuracy", "exact_accuracy", "quad_correct", "quad_total", "rel_correct", "rel_total", "exact",
    "independent_accuracy", "independent_quad_accuracy", "independent_rel_accuracy",
    "conflicts", "resolved", "random_state",
)
#: the fold field each scoring reads
SCORE_FIELD: Mapping[str, str] = {"decoded": "accuracy", "independent": "independent_accuracy"}

# --- results -------------------------------------------------------------------------------

@dataclass
class Results:
    """An experiment's output (``docs/results.md``): JSON-ready lists of records.

    Everything except :attr:`run` (backend, jobs, timings) is identical for the
    same data, configuration and seed.
    """

    config: dict[str, Any]
    folds: list[dict[str, Any]]
    aggregates: list[dict[str, Any]]
    tests: list[dict[str, Any]]
    skipped: list[dict[str, Any]] = field(default_factory=list)
    run: dict[str, Any] = field(default_factory=dict)
    version: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"version": self.version, "config": self.config, "aggregates": self.aggregates,
                "tests": self.tests, "folds": self.folds, "skipped": self.skipped, "run": self.run}

    def to_json(self) -> str:
        """Strict JSON (``NaN`` becomes ``null``)."""
        return json.dumps(json_ready(self.to_dict()), indent=1, allow_nan=False) + "\n"

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Results":
        missing = [k for k in ("config", "folds", "aggregates", "tests") if k not in d]
        if missing:
            raise InputError(f"not a deskorg results file: no {', '.join(missing)}")
        return cls(config=d["config"], folds=d["folds"], aggregates=d["aggregates"], tests=d["tests"],
                   skipped=d.get("skipped", []), run=d.get("run", {}), version=d.get("version", ""))

    def aggregate(self, protocol: str, model: str, modalities: str, *, person: str | None = None,
                  noise: float | None = None) -> dict[str, Any] | None:
        """The aggregate record of one condition, or ``None`` when it has none."""
        for a in self.aggregates:
            if (a["protocol"], a["model"], a["modalities"], a["person"], a["noise"]) == \
                    (protocol, model, modalities, person, noise):
                return a
        return None

    def csv_text(self) -> str:
        """One row per fold (skipped fits included, with their error), timings last."""
        cols = list(FOLD_FIELDS) + ["fit_seconds", "predict_seconds", "error"]
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        timings = self.run.get("timings") or [{}] * len(self.folds)
        for rec, tm in zip(self.folds, timings):
            w.writerow({k: csv_cell(v) for k, v in {**rec, **tm}.items()})
        for rec in self.skipped:
            w.writerow({k: csv_cell(v) for k, v in rec.items()})
        return buf.getvalue()


def csv_cell(v):
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else v


def json_ready(x):
    if isinstance(x, float):
        return None if math.isnan(x) or math.isinf(x) else x
    if isinstance(x, (np.floating,)):
        return json_ready(float(x))
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, dict):
        return {k: json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_ready(v) for v in x]
    return x


def mean_and_ci(values: list[float]) -> tuple[float, list[float]]:
    c = mean_ci(values)
    return c.mean, [c.low, c.high]


def aggregate_folds(folds: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Aggregates per (protocol, noise, model, modalities): pooled (``person`` None) and per person.

    ``accuracy`` and its ``ci95`` are the mean and t-based 95% interval over
    the fold accuracies (one per person x fold); ``pooled_accuracy`` pools the
    counts of all test scenes.  ``independent_accuracy`` (``independent_ci95``),
    ``independent_quad_accuracy`` and ``independent_rel_accuracy`` are the same
    means for the independent scoring.
    """
    groups: dict[tuple, list[Mapping]] = {}
    rank: dict[tuple, int] = {}  # conditions in order of first appearance
    for r in folds:
        cond = (r["protocol"], r["noise"], r["model"], r["modalities"])
        rank.setdefault(cond, len(rank))
        groups.setdefault(cond + (None,), []).append(r)
        if r["person"] is not None:
            groups.setdefault(cond + (r["person"],), []).append(r)
    out = []
    for key in sorted(groups, key=lambda k: (rank[k[:4]], k[4] is not None, str(k[4]))):
        recs = groups[key]
        acc, ci = mean_and_ci([r["accuracy"] for r in recs])
        quad, quad_ci = mean_and_ci([r["quad_accuracy"] for r in recs])
        rel, rel_ci = mean_and_ci([r["rel_accuracy"] for r in recs])
        exact, _ = mean_and_ci([r["exact_accuracy"] for r in recs])
        ind, ind_ci = mean_and_ci([r["independent_accuracy"] for r in recs])
        sums = {k: sum(r[k] for r in recs) for k in ("quad_correct", "quad_total", "rel_correct", "rel_total")}
        conflicts = None if any(r["conflicts"] is None for r in recs) else sum(r["conflicts"] for r in recs)
        resolved = None if any(r["resolved"] is None for r in recs) else sum(r["resolved"] for r in recs)
        out.append({"protocol": key[0], "model": key[2], "modalities": key[3], "person": key[4], "noise": key[1],
                    "accuracy": acc, "ci95": ci, "std": mean_ci([r["accuracy"] for r in recs]).std,
                    "quad_accuracy": quad, "quad_ci95": quad_ci, "rel_accuracy": rel, "rel_ci95": rel_ci,
                    "exact_accuracy": exact, "independent_accuracy": ind, "independent_ci95": ind_ci,
                    "independent_quad_accuracy": mean_and_ci([r["independent_quad_accuracy"] for r in recs])[0],
                    "independent_rel_accuracy": mean_and_ci([r["independent_rel_accuracy"] for r in recs])[0],
                    "pooled_accuracy": (sums["quad_correct"] + sums["rel_correct"])
                    / (sums["quad_total"] + sums["rel_total"]),
                    "n": len(recs), "scenes": sum(r["n"] for r in recs), "conflicts": conflicts,
                    "resolved": resolved})
    return out


def write_results(results: Results, outdir: str | Path) -> list[Path]:
    """Write ``results.json`` and ``results.csv`` into ``outdir`` (atomically); returns the paths."""
    out = Path(outdir)
    paths = [out / "results.json", out / "results.csv"]
    atomic_write_text(paths[0], results.to_json())
    atomic_write_text(paths[1], results.csv_text())
    return paths


def load_results(path: str | Path) -> Results:
    """Read a ``results.json`` written by :func:`write_results`."""
    try:
        d = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: results file not found") from None
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not valid JSON ({e})") from None
    try:
        return Results.from_dict(d)
    except ValueError as e:
        raise InputError(f"{path}: {e}") from None


