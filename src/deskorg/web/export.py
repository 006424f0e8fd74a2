"""Export a study: scenes for ``deskorg train``/``evaluate``, ratings as CSV, and a summary.

Files written to the output directory (each atomically; see ``docs/study-app.md``):

* ``scenes.jsonl``: every submitted scene, placed and annotated, in the scene
  format (own utilities, canonical weight and size; :mod:`deskorg.web.scenes`);
* ``object_ratings.csv``: participant, item, utility, weight, size;
* ``ratings.csv``: one row per follow-up survey desk: participant, position,
  scene, condition, method, rating (empty when not rated yet), rated_at;
* ``survey.jsonl``: the survey desks as shown, condition in ``extra``;
* ``summary.json`` and ``summary.md``: counts, the mean rating per condition
  (95% CI clipped to the 1-5 scale) and Welch's t-test of model against random;
* ``audit.csv``: the researcher's logged actions (invite, reopen, expire): at, action,
  participant, detail.

The files are created readable by their owner only (0600), in a directory
created 0700.  CSV cells that a spreadsheet would run as a formula (starting
with ``=``, ``+``, ``-``, ``@``, a tab or a carriage return) get a leading
``'``, and NUL bytes are removed (:func:`csv_cell`).
"""

from __future__ import annotations

import csv
import functools
import io
import json
import math
import os
from pathlib import Path
from typing import Any

from ..core.files import atomic_write_text
from ..core.scenefile import dumps_scene, parse_scenes
from ..experiments.stats import mean_ci, welch
from .db import Database, Study
from .scenes import collected_scenes, scene_id
from .survey import CONDITIONS

#: first characters that make a spreadsheet read a cell as a formula (or start a DDE payload)
FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")


def csv_cell(value: Any) -> Any:
    """``value`` made safe for a spreadsheet: NULs removed, a formula-like text prefixed with ``'``.

    Numbers pass unchanged (a negative number is data, not a formula).
    """
    if not isinstance(value, str):
        return value
    value = value.replace("\0", "")
    return "'" + value if value.startswith(FORMULA_STARTS) else value


def _csv(header: list[str], rows: list[list[Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows([[csv_cell(v) for v in row] for row in rows])
    return buf.getvalue()


def _num(v: float) -> float | None:
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else round(float(v), 4)


#: the survey's rating scale: a mean's confidence interval is clipped to it (a t interval of few ratings
#: near the ends, e.g. 5, 5, 4, reaches past 5, which no mean of 1-5 ratings can)
SCALE = (1.0, 5.0)


def _clip(v: float | None) -> float | None:
    return None if v is None else min(SCALE[1], max(SCALE[0], v))


def md_text(text: str) -> str:
    """``text`` safe to print in Markdown: HTML characters as entities, Markdown punctuation escaped, one line."""
    text = " ".join(str(text).split())
    text = text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return "".join("\\" + ch if ch in "\\`*_{}[]()#+-.!|~" else ch for ch in text)


def summarize_ratings(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean (and 95% CI, clipped to the 1-5 scale) of the ratings per condition, and Welch's t-test
    model vs random."""
    by = {c: [r["rating"] for r in rows if r["condition"] == c and r["rating"] is not None] for c in CONDITIONS}
    out: dict[str, Any] = {"conditions": {}}
    for c, vals in by.items():
        if vals:
            ci = mean_ci(vals)
            out["conditions"][c] = {"n": len(vals), "mean": _num(ci.mean), "std": _num(ci.std),
                                    "ci95": [_clip(_num(ci.low)), _clip(_num(ci.high))]}
        else:
            out["conditions"][c] = {"n": 0, "mean": None, "std": None, "ci95": [None, None]}
    if by["model"] and by["random"]:
        w = welch(by["random"], by["model"])  # t > 0: the model's desks were rated higher
        p = None if math.isnan(w.p) else float(f"{w.p:.4g}")  # keep tiny p-values, rounded to 4 digits
        out["welch_model_vs_random"] = {"t": _num(w.t), "dof": _num(w.dof), "p": p,
                                        "mean_model": _num(w.mean_b), "mean_random": _num(w.mean_a)}
    else:
        out["welch_model_vs_random"] = None
    return out


def _summary_md(study: Study, s: dict[str, Any]) -> str:
    lines = [f"# Study {study.id}: {md_text(study.name)}", "",
             f"- participants: {s['participants']} ({s['participants_complete']} finished all scenes)",
             f"- scenes submitted: {s['scenes']}",
             f"- survey desks rated: {s['survey_rated']} of {s['survey_desks']}", "",
             "| condition | n | mean | sd | 95% CI |", "|---|---|---|---|---|"]
    fmt = lambda v: "n/a" if v is None else f"{v:.2f}"  # noqa: E731
    for c, r in s["ratings"]["conditions"].items():
        lines.append(f"| {c} | {r['n']} | {fmt(r['mean'])} | {fmt(r['std'])} | "
                     f"{fmt(r['ci95'][0])} to {fmt(r['ci95'][1])} |")
    w = s["ratings"]["welch_model_vs_random"]
    lines.append("")
    if w is None:
        lines.append("Welch's t-test model vs random: not enough ratings yet.")
    else:
        p = "n/a" if w["p"] is None else f"{w['p']:.3g}"
        lines.append(f"Welch's t-test model vs random: t = {fmt(w['t'])}, dof = {fmt(w['dof'])}, p = {p} "
                     "(t > 0: the model's desks were rated higher).")
    return "\n".join(lines) + "\n"


def export_study(db: Database, study: Study, outdir: str | os.PathLike) -> dict[str, Any]:
    """Write the study's files into ``outdir`` (created); returns the summary."""
    out = Path(outdir)
    scenes = collected_scenes(db, study)
    participants = db.participants(study.id)
    labels = {p.id: p.label for p in participants}
    ratings = db.study_ratings(study.id)
    survey = db.study_survey(study.id)
    rating_rows = [{"participant": r["label"], "position": r["position"], "scene": scene_id(r["label"], r["n"]),
                    "condition": r["condition"], "method": r["method"], "rating": r["rating"],
                    "rated_at": r["rated_at"]} for r in survey]
    survey_scenes = []
    for r in survey:
        sc = parse_scenes([r["scene_json"]], "<survey>")[0]
        d = json.loads(dumps_scene(sc))
        d.update(scene=f"{scene_id(r['label'], r['n'])}-{r['condition']}", person=r["label"],
                 condition=r["condition"], method=r["method"], rating=r["rating"])
        survey_scenes.append(json.dumps(d, ensure_ascii=False, separators=(", ", ": ")))
    complete = sum(1 for p in participants if db.progress(p.id).scenes_complete)
    summary = {"study": {"id": study.id, "name": study.name, "seed": study.seed,
                         "scenes_per_participant": study.scenes_per_participant,
                         "objects_per_scene": study.objects_per_scene, "survey_scenes": study.survey_scenes},
               "participants": len(participants), "participants_complete": complete, "scenes": len(scenes),
               "survey_desks": len(survey), "survey_rated": sum(r["rating"] is not None for r in survey),
               "ratings": summarize_ratings(rating_rows)}
    out.mkdir(mode=0o700, parents=True, exist_ok=True)
    write = functools.partial(atomic_write_text, private=True)
    write(out / "scenes.jsonl", "".join(dumps_scene(s) + "\n" for s in scenes))
    write(out / "object_ratings.csv", _csv(
        ["participant", "item", "utility", "weight", "size"],
        [[labels[pid], item, r["utility"], r["weight"], r["size"]]
         for pid in sorted(ratings, key=lambda i: labels[i]) for item, r in sorted(ratings[pid].items())]))
    keys = ["participant", "position", "scene", "condition", "method", "rating", "rated_at"]
    write(out / "ratings.csv", _csv(keys, [["" if r[k] is None else r[k] for k in keys]
                                                       for r in rating_rows]))
    write(out / "survey.jsonl", "".join(line + "\n" for line in survey_scenes))
    write(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    write(out / "summary.md", _summary_md(study, summary))
    write(out / "audit.csv", _csv(["at", "action", "participant", "detail"],
                                  [[r["at"], r["action"], labels.get(r["participant_id"], ""), r["detail"]]
                                   for r in db.audit_log(study.id)]))
    return summary


