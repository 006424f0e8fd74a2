"""Experiment reports: figures like the study's, and report.md / report.html that put them together.

:func:`write_report` writes, into one directory, ``results.json`` and
``results.csv`` (:func:`deskorg.experiments.results.write_results`), the figures (PNG)
and ``report.md`` (figures alongside) and ``report.html`` (self-contained:
figures embedded).  Both reports come from the same list of blocks, so they
always say the same thing.  Every file is written atomically.
"""

from __future__ import annotations

import base64
import html
import io
import math
from collections import Counter
from pathlib import Path
from typing import Sequence

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..core.domain import MODALITY_SETS
from ..core.files import atomic_write_bytes, atomic_write_text
from .palette import model_colour
from .results import Results, write_results

PROTOCOL_TITLES = {"tailored": "Tailored (per person, k-fold)", "generalized": "Generalized (pooled, k-fold)",
                   "lopo": "Leave one person out", "noise": "Synthetic data with annotation noise"}
#: the study's reference figures (random forest, tailored, 5-fold), shown beside ours, never asserted
STUDY_FOREST_TAILORED = {"V": 0.83, "HV": 0.92, "HUV": 0.95, "U": 0.55}
#: the widest a figure is drawn (inches): report.html shows it at 60rem without shrinking its text
MAX_WIDTH_IN = 8.5
#: people per row of the per-person figure (more people: more rows, never narrower bars)
PEOPLE_PER_ROW = 12


# --- small helpers ----------------------------------------------------------------------------

def _nan(x) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x))


def pct(x) -> str:
    return "n/a" if _nan(x) else f"{100 * x:.1f}%"


def _clip01(x: float) -> float:
    return min(max(x, 0.0), 1.0)


def _ci_text(ci) -> str:
    """A 95% interval in percent, clipped to 0-100% (a t interval over few folds can reach past them)."""
    if ci is None or any(_nan(c) for c in ci):
        return "n/a"
    return f"[{100 * _clip01(ci[0]):.1f}, {100 * _clip01(ci[1]):.1f}]"


def _num(x, fmt="{:.3f}") -> str:
    return "n/a" if _nan(x) else fmt.format(x)


def _p(p) -> str:
    return "n/a" if _nan(p) else ("< 0.001" if p < 0.001 else f"{p:.3f}")


def _pooled(results: Results, protocol: str, noise=None) -> list[dict]:
    return [a for a in results.aggregates if a["protocol"] == protocol and a["person"] is None and a["noise"] == noise]


def _richest(mods: Sequence[str]) -> str:
    return max(mods, key=lambda s: (len(s), MODALITY_SETS.index(s) if s in MODALITY_SETS else -1))


#: the aggregate fields (accuracy, its interval) each scoring reads; see deskorg.experiments.run.SCORINGS
_SCORED = {"decoded": ("accuracy", "ci95"), "independent": ("independent_accuracy", "independent_ci95")}


def _scoring(results: Results) -> str:
    """The scoring the run's figures and tests use (results written before there was a choice: decoded)."""
    return results.config.get("scoring") or "decoded"


def _acc(a, scoring: str = "decoded") -> float:
    return a.get(_SCORED[scoring][0], math.nan)


def _err(a, scoring: str = "decoded") -> tuple[float, float] | None:
    """Error-bar half-lengths (below, above) of an aggregate, the interval clipped to 0-1; None when undefined
    (one fold: no interval, so no bar rather than a bar of zero length)."""
    acc, ci = _acc(a, scoring), a.get(_SCORED[scoring][1])
    if ci is None or _nan(acc) or any(_nan(c) for c in ci) or a.get("n", 2) < 2:
        return None
    return max(acc - _clip01(ci[0]), 0.0), max(_clip01(ci[1]) - acc, 0.0)


def _png(fig: Figure) -> bytes:
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return buf.getvalue()


def _bars(ax, groups: Sequence[str], series: dict[str, dict[str, dict]], ylabel: str, scoring: str,
          legend: bool = True) -> bool:
    """Grouped bars: one group per x label, one bar per series in its model's colour, 95% CI error bars
    (clipped to 0-1) where an interval exists.  Returns whether any bar lacked an interval."""
    n = max(len(series), 1)
    width = 0.8 / n
    missing = False
    for i, (name, by_group) in enumerate(series.items()):
        xs = [g + (i - (n - 1) / 2) * width for g in range(len(groups))]
        aggs = [by_group.get(g) for g in groups]
        hs = [_acc(a, scoring) if a else 0.0 for a in aggs]
        hs = [0.0 if _nan(h) else h for h in hs]
        ax.bar(xs, hs, width * 0.95, label=name, color=model_colour(name))
        errs = [(x, h, _err(a, scoring)) for x, h, a in zip(xs, hs, aggs) if a]
        missing |= any(e is None for _, _, e in errs)
        shown = [(x, h, e) for x, h, e in errs if e is not None]
        if shown:
            ax.errorbar([x for x, _, _ in shown], [h for _, h, _ in shown],
                        yerr=[[e[0] for _, _, e in shown], [e[1] for _, _, e in shown]], fmt="none",
                        ecolor="black", capsize=3, lw=1)
    ax.set_xticks(range(len(groups)), groups)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", alpha=0.3)
    if legend:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    return missing


# --- figures ----------------------------------------------------------------------------------

def modality_figure(results: Results, protocol: str) -> bytes:
    """Accuracy per modality set for each model (bars with 95% CIs), pooled over people and folds."""
    aggs = _pooled(results, protocol)
    mods = list(dict.fromkeys(a["modalities"] for a in aggs))
    series: dict[str, dict[str, dict]] = {}
    for a in aggs:
        series.setdefault(a["model"], {})[a["modalities"]] = a
    fig = Figure(figsize=(min(MAX_WIDTH_IN, max(5.0, 1.0 + 0.9 * len(mods) * max(1, len(series)) / 2)), 3.6))
    ax = fig.add_subplot()
    scoring = _scoring(results)
    _bars(ax, mods, series, f"combined accuracy ({scoring})", scoring)
    ax.set_xlabel("modality set")
    ax.set_title(f"{PROTOCOL_TITLES.get(protocol, protocol)}: {scoring} accuracy (mean over folds, 95% CI)",
                 fontsize=10)
    return _png(fig)


def people_figure(results: Results, protocol: str) -> bytes:
    """Per-person accuracy for each model at the run's richest modality set."""
    aggs = [a for a in results.aggregates if a["protocol"] == protocol and a["person"] is not None]
    mods = _richest([a["modalities"] for a in aggs])
    people = sorted({a["person"] for a in aggs})
    series: dict[str, dict[str, dict]] = {}
    for a in aggs:
        if a["modalities"] == mods:
            series.setdefault(a["model"], {})[a["person"]] = a
    rows = [people[i:i + PEOPLE_PER_ROW] for i in range(0, len(people), PEOPLE_PER_ROW)] or [[]]
    # as wide as report.html shows it, so its text is not shrunk; more people go on more rows
    fig = Figure(figsize=(MAX_WIDTH_IN, 0.6 + 2.6 * len(rows)))
    axes = fig.subplots(len(rows), 1, squeeze=False)[:, 0]
    scoring = _scoring(results)
    missing = False
    for r, (ax, chunk) in enumerate(zip(axes, rows)):
        missing |= _bars(ax, chunk, series, f"accuracy ({scoring})", scoring, legend=r == 0)
        ax.set_xlim(-0.5, max(len(chunk), PEOPLE_PER_ROW if len(rows) > 1 else len(chunk)) - 0.5)
        ax.tick_params(axis="x", labelsize=8, labelrotation=45 if max(map(len, chunk), default=0) > 4 else 0)
    axes[-1].set_xlabel("person")
    note = ("95% CI over each person's folds" if not missing else
            "no error bars: one fold per person, so no interval" if protocol == "lopo" else
            "95% CI where a person has 2+ folds")
    axes[0].set_title(f"{PROTOCOL_TITLES.get(protocol, protocol)}: {scoring} accuracy per person ({mods}; {note})",
                      fontsize=10)
    fig.tight_layout()
    return _png(fig)


def noise_lines(results: Results) -> dict[tuple[str, str], list[dict]]:
    """The noise figure's lines: (model, modality set) -> pooled aggregates; the baseline once, at its
    richest modality set (it ignores attributes, so its other lines would repeat it)."""
    from .specs import BASELINE

    aggs = [a for a in results.aggregates if a["protocol"] == "noise" and a["person"] is None]
    base_mods = [a["modalities"] for a in aggs if a["model"] == BASELINE]
    richest = _richest(base_mods) if base_mods else None
    lines: dict[tuple[str, str], list[dict]] = {}
    for a in aggs:
        if a["model"] != BASELINE or a["modalities"] == richest:
            lines.setdefault((a["model"], a["modalities"]), []).append(a)
    return lines


def noise_figure(results: Results) -> bytes:
    """Accuracy against the annotation noise p, one line per model and modality set, 95% CI bars.

    The baseline (``random``) ignores the attributes, so it is drawn once, at the richest modality set.
    """
    from .specs import BASELINE

    lines = noise_lines(results)
    scoring = _scoring(results)
    fig = Figure(figsize=(7.0, 3.6))
    ax = fig.add_subplot()
    styles = ("-", "--", ":", "-.")
    markers = ("o", "s", "^", "v", "D", "P", "X")  # with the 4 line styles, 7 modality sets stay apart
    mods_seen = list(dict.fromkeys(s for _, s in lines))
    for (model, mods), recs in lines.items():
        recs = sorted(recs, key=lambda a: a["noise"])
        errs = [_err(a, scoring) or (math.nan, math.nan) for a in recs]  # no interval: no bar
        ax.errorbar([a["noise"] for a in recs], [_acc(a, scoring) for a in recs],
                    yerr=[[e[0] for e in errs], [e[1] for e in errs]], capsize=3,
                    marker=markers[mods_seen.index(mods) % len(markers)],
                    color=model_colour(model),
                    ls=styles[mods_seen.index(mods) % len(styles)],
                    label=model if model == BASELINE else f"{model} {mods}")
    ax.set_xlabel("stochasticity p (probability each attribute is wrong)")
    ax.set_ylabel(f"combined accuracy ({scoring})")
    ax.set_ylim(0, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside: the lines stay visible
    ax.set_title(f"{scoring.capitalize()} accuracy against annotation noise (mean over folds, 95% CI)", fontsize=10)
    return _png(fig)


# --- the report's content -------------------------------------------------------------------

def _folds_text(results: Results) -> str:
    """How many folds each protocol ran: k for the k-fold protocols, one per person for LOPO."""
    cfg = results.config
    parts = []
    kfold = [p for p in cfg["protocols"] if p != "lopo"]
    if kfold:
        parts.append(f"{cfg['folds']} folds" + (" (" + ", ".join(kfold) + ")" if "lopo" in cfg["protocols"] else ""))
    if "lopo" in cfg["protocols"]:
        n = len({a["person"] for a in results.aggregates if a["protocol"] == "lopo" and a["person"] is not None})
        n = n or (cfg.get("data") or {}).get("persons")
        parts.append(f"{n} folds (lopo: one per person)" if n else "one fold per person (lopo)")
    return "; ".join(parts)


def _blocks(results: Results, images: dict[str, bytes]) -> list[tuple]:
    """The report as blocks: ("h", level, text) | ("p", text) | ("table", header, rows) | ("img", name, alt)."""
    cfg = results.config
    data = cfg.get("data") or {}
    b: list[tuple] = [("h", 1, "deskorg experiment report")]
    src = data.get("source") or ("synthetic data" if data.get("scenes") is None else "scenes given in Python")
    b.append(("p", f"deskorg {results.version}; data: {src}"
                   + (f" ({data['scenes']} scenes, {data['persons']} people)" if data.get("scenes") else "")
                   + f"; protocols: {', '.join(cfg['protocols'])}; models: {', '.join(cfg['models'])}; "
                   f"modality sets: {', '.join(cfg['modalities'])}; {_folds_text(results)}; seed {cfg['seed']}."))
    scoring = _scoring(results)
    b.append(("p", "Accuracy is the study's combined accuracy (quadrants weighted K, pairwise relations "
                   "K(K-1)/2), the mean over folds (one fold of one person = one value) with a t-based 95% "
                   "confidence interval, clipped to 0-100%; tests are Welch's two-sided t-tests over the same "
                   "fold values (t > 0: the second condition is more accurate)."))
    b.append(("p", "Two scorings, side by side: *decoded* scores the consistent, realisable desk deskorg "
                   "organises (what a user gets); *independent* scores each classifier's argmax on its own, "
                   "before any decoding, as the study scored its models (a model without per-label "
                   "probabilities, such as random, gets the same figure for both). Decoded can be lower: "
                   "the independent argmax may credit labels no desk can have at once (say, every pair NONE "
                   "for seven objects in four quadrants), and where quadrants are near chance that costs "
                   "every consistent desk several points (docs/decoding.md, \"A bound no consistent desk "
                   f"can beat\"). The figures and t-tests here use the {scoring} scoring."))
    for protocol in cfg["protocols"]:
        b.append(("h", 2, PROTOCOL_TITLES.get(protocol, protocol)))
        noises = [None] if protocol != "noise" else sorted({a["noise"] for a in results.aggregates
                                                            if a["protocol"] == "noise"})
        rows = []
        for noise in noises:
            for a in _pooled(results, protocol, noise):
                rows.append(([_num(noise, "{:g}")] if protocol == "noise" else [])
                            + [a["model"], a["modalities"], pct(a["accuracy"]), _ci_text(a["ci95"]),
                               pct(a.get("independent_accuracy")), _ci_text(a.get("independent_ci95")),
                               pct(a["quad_accuracy"]), pct(a.get("independent_quad_accuracy")),
                               pct(a["rel_accuracy"]), pct(a.get("independent_rel_accuracy")),
                               pct(a["exact_accuracy"]),
                               str(a["n"]), str(a["scenes"]), "-" if a["conflicts"] is None else str(a["conflicts"])])
        header = (["p"] if protocol == "noise" else []) + [
            "model", "modalities", "decoded", "95% CI", "independent", "95% CI", "quadrant (dec.)",
            "quadrant (ind.)", "relation (dec.)", "relation (ind.)", "exact scene", "folds", "scenes", "conflicts"]
        if rows:
            b.append(("table", header, rows))
        for name in (f"modalities-{protocol}.png", f"people-{protocol}.png", "noise.png" if protocol == "noise"
                     else None):
            if name in images:
                b.append(("img", name, name.removesuffix(".png")))
        tests = [t for t in results.tests if t["protocol"] == protocol]
        if tests:
            b.append(("h", 3, f"Welch's t-tests ({tests[0].get('scoring', 'decoded')} scoring)"))
            b.append(("table", (["p"] if protocol == "noise" else []) + ["comparison", "mean a", "mean b", "t",
                                                                          "dof", "p-value", "n a / n b"],
                      [([_num(t["noise"], "{:g}")] if protocol == "noise" else [])
                       + [t["label"], pct(t["mean_a"]), pct(t["mean_b"]), _num(t["t"]), _num(t["dof"], "{:.2f}"),
                          _p(t["p"]), f"{t['n_a']} / {t['n_b']}"] for t in tests]))
        per = [a for a in results.aggregates if a["protocol"] == protocol and a["person"] is not None]
        if per:
            mods = _richest([a["modalities"] for a in per])
            models = list(dict.fromkeys(a["model"] for a in per))
            people = sorted({a["person"] for a in per})
            cell = {(a["person"], a["model"]): a for a in per if a["modalities"] == mods}
            b.append(("h", 3, f"Per person ({mods}, {scoring} scoring)"))
            b.append(("table", ["person"] + models,
                      [[p] + [f"{pct(_acc(cell[(p, m)], scoring))} {_ci_text(cell[(p, m)].get(_SCORED[scoring][1]))}"
                              if (p, m) in cell else "-" for m in models] for p in people]))
        if protocol == "tailored" and any(a["model"] == "forest" and a["modalities"] in STUDY_FOREST_TAILORED
                                          for a in _pooled(results, protocol)):
            ours = {a["modalities"]: a for a in _pooled(results, protocol) if a["model"] == "forest"}
            rows = [[m, f"{100 * v:.0f}%", pct(ours[m].get("independent_accuracy")), pct(ours[m]["accuracy"])]
                    for m, v in STUDY_FOREST_TAILORED.items() if m in ours]
            b.append(("p", "For reference, the study's random forest (tailored, 5-fold, human data, not public; "
                           "scored independently, each classifier on its own):"))
            b.append(("table", ["modalities", "study", "this run, independent", "this run, decoded"], rows))
    if results.skipped:
        b.append(("h", 2, "Skipped fits"))
        b.append(("p", "These fits raised an error for their condition; they are listed in results.json "
                       "(`skipped`) and left out of the aggregates and tests."))
        count = Counter((s["protocol"], s["model"], s["modalities"]) for s in results.skipped)
        first = {(s["protocol"], s["model"], s["modalities"]): s["error"] for s in reversed(results.skipped)}
        b.append(("table", ["protocol", "model", "modalities", "fits", "first error"],
                  [[p, m, s, str(n), first[(p, m, s)]] for (p, m, s), n in count.items()]))
    run = results.run
    if run:
        b.append(("p", f"Run: {run.get('fits')} fits in {_num(run.get('seconds'), '{:.1f}')} s "
                       f"(backend {run.get('backend')}, jobs {run.get('n_jobs')})."))
    return b


def _md_cell(s: str) -> str:
    return str(s).replace("|", "\\|").replace("\n", " ")


def _markdown(blocks) -> str:
    out = []
    for blk in blocks:
        if blk[0] == "h":
            out.append("#" * blk[1] + " " + blk[2])
        elif blk[0] == "p":
            out.append(blk[1])
        elif blk[0] == "table":
            _, header, rows = blk
            out.append("\n".join(["| " + " | ".join(map(_md_cell, header)) + " |",
                                  "|" + "|".join("---" for _ in header) + "|"]
                                 + ["| " + " | ".join(map(_md_cell, r)) + " |" for r in rows]))
        elif blk[0] == "img":
            out.append(f"![{blk[2]}]({blk[1]})")
    return "\n\n".join(out) + "\n"


_CSS = ("body{font-family:system-ui,sans-serif;max-width:60rem;margin:2rem auto;padding:0 1rem;color:#222}"
        "table{border-collapse:collapse;margin:1rem 0;font-size:.9rem}"
        "th,td{border:1px solid #ccc;padding:.25rem .5rem;text-align:left}th{background:#f3f3f3}"
        "img{max-width:100%;display:block;margin:1rem 0}")


def _html(blocks, images: dict[str, bytes]) -> str:
    e = html.escape
    title = next((blk[2] for blk in blocks if blk[0] == "h"), "deskorg report")
    out = ["<!doctype html>", '<html lang="en"><head><meta charset="utf-8">',
           f"<title>{e(title)}</title><style>{_CSS}</style></head><body>"]
    for blk in blocks:
        if blk[0] == "h":
            out.append(f"<h{blk[1]}>{e(blk[2])}</h{blk[1]}>")
        elif blk[0] == "p":
            out.append(f"<p>{e(blk[1])}</p>")
        elif blk[0] == "table":
            _, header, rows = blk
            out.append("<table><thead><tr>" + "".join(f"<th>{e(h)}</th>" for h in header) + "</tr></thead><tbody>"
                       + "".join("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>" for r in rows)
                       + "</tbody></table>")
        elif blk[0] == "img":
            data = base64.b64encode(images[blk[1]]).decode("ascii")
            out.append(f'<img alt="{e(blk[2])}" src="data:image/png;base64,{data}">')
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def figures(results: Results) -> dict[str, bytes]:
    """Every figure the results support, as ``file name -> PNG bytes``."""
    images: dict[str, bytes] = {}
    for protocol in results.config["protocols"]:
        if not any(a["protocol"] == protocol for a in results.aggregates):
            continue
        if protocol == "noise":
            images["noise.png"] = noise_figure(results)
            continue
        images[f"modalities-{protocol}.png"] = modality_figure(results, protocol)
        if any(a["protocol"] == protocol and a["person"] is not None for a in results.aggregates):
            images[f"people-{protocol}.png"] = people_figure(results, protocol)
    return images


def report_markdown(results: Results, images: dict[str, bytes] | None = None) -> str:
    """report.md's text (figures referenced by file name, expected alongside)."""
    images = figures(results) if images is None else images
    return _markdown(_blocks(results, images))


def write_report(results: Results, outdir: str | Path) -> list[Path]:
    """Write results.json, results.csv, the figures, report.md and report.html into ``outdir``."""
    out = Path(outdir)
    paths = write_results(results, out)
    images = figures(results)
    for name, data in images.items():
        atomic_write_bytes(out / name, data)
        paths.append(out / name)
    blocks = _blocks(results, images)
    atomic_write_text(out / "report.md", _markdown(blocks))
    atomic_write_text(out / "report.html", _html(blocks, images))
    return paths + [out / "report.md", out / "report.html"]
