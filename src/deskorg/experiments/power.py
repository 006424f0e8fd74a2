"""Power analysis for a study design: simulate the study many times and count the detections.

For each simulated study (seeded per simulation) the tailored protocol is run
for one model at the modality sets of the comparisons, and each comparison
``A:B`` gets Welch's t-test over the pooled per-person, per-fold accuracies,
as :func:`deskorg.experiments.run.welch_tests` does for ``evaluate``.  A
simulation *detects* a comparison when its gain (mean B minus mean A) is
positive and its two-sided p < ``alpha``; the power is the share of
simulations that detect it.

Participant counts are nested: simulation ``i`` draws the largest count of
people once and a smaller design uses its first people.  People are drawn one
after the other from one seeded generator, so the first ``n`` people of a
larger simulated study are exactly an ``n``-person study; and since the
tailored protocol fits each person alone, one run of the protocol serves every
count, which also makes the power estimates of different counts share their
randomness (common random numbers).

The figures show what the simulated population assumes (``docs/simulate.md``),
not evidence about real people.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .._version import version
from ..core.domain import parse_modalities
from ..core.files import atomic_write_bytes, atomic_write_text
from ..errors import InputError, UnsupportedConditionError
from ..models.base import DECODES, capabilities
from ..models.registry import make_model
from .run import derive_seed, run_experiment
from .stats import mean_ci, welch

POWER_FILE = "power.json"
PLOT_FILE = "power.png"
#: folds of the tailored protocol in a power analysis (fewer than evaluate's 5: it runs many studies)
POWER_FOLDS = 3
#: the decoder a power analysis gives models that decode, unless ``model_params`` names one: the study's
#: own procedure, as the paper ran it.  The README example took 172 s with it against 487 s with the
#: expected-score default (2 cores, quiet), with the same conclusions; ``decode=joint`` asks for deskorg's.
POWER_DECODE = "study"


def parse_comparisons(spec: str | Sequence[str]) -> list[tuple[str, str]]:
    """``"V:HV,HV:HUV"`` -> ``[("V", "HV"), ("HV", "HUV")]``; ``ValueError`` names a bad item."""
    items = [s.strip() for s in spec.split(",")] if isinstance(spec, str) else [str(s).strip() for s in spec]
    items = [s for s in items if s]
    if not items:
        raise InputError("comparisons: expected at least one, e.g. V:HV,HV:HUV")
    out = []
    for item in items:
        a, sep, b = item.partition(":")
        if not sep or not a.strip() or not b.strip():
            raise InputError(f"comparison {item!r}: expected MODALITIES:MODALITIES, e.g. V:HV")
        pa, pb = parse_modalities(a), parse_modalities(b)
        if pa == pb:
            raise InputError(f"comparison {item!r}: compares {pa} with itself")
        out.append((pa, pb))
    return out


def _check(participants: Sequence[int], simulations: int, alpha: float, folds: int, scenes: int) -> list[int]:
    counts = sorted({int(n) for n in participants})
    if not counts or counts[0] < 1:
        raise InputError(f"participants {list(participants)!r}: expected one or more counts, each at least 1")
    if simulations < 1:
        raise InputError(f"simulations {simulations!r}: expected at least 1")
    if not 0.0 < alpha < 1.0:
        raise InputError(f"alpha {alpha!r}: expected a number strictly between 0 and 1")
    if scenes < folds:
        raise InputError(f"scenes {scenes}: each person needs at least as many scenes as folds ({folds})")
    return counts


def _nan_none(x: float) -> float | None:
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else float(x)


def power_analysis(population, participants: Sequence[int], scenes: int = 30, *, objects: int = 7,
                   model: str = "forest", comparisons: str | Sequence = "V:HV,HV:HUV", simulations: int = 20,
                   alpha: float = 0.05, seed: int = 0, folds: int = POWER_FOLDS, n_jobs: int = -1,
                   backend: str = "local", scheduler: str | None = None,
                   model_params: Mapping[str, Any] | None = None, catalogue=None,
                   progress: Callable | None = None) -> dict[str, Any]:
    """The power of each comparison at each participant count (see the module docstring).

    Returns a JSON-ready dict: ``config``, ``rows`` (one per participants x
    comparison: ``participants``, ``comparison``, ``power``, ``mean_gain``,
    ``gain_ci95``, ``simulations``, ``detections``) and ``run`` (seconds, fits).
    Raises ``ValueError`` for a bad design before anything is simulated.
    ``progress`` (:mod:`deskorg.experiments.progress`: a callback or an iterator
    wrapper) hears of each simulated study, then of each evaluation job.
    """
    from ..datasets.simulate import get_population, simulate_study

    pop = get_population(population)
    counts = _check(participants, simulations, alpha, folds, scenes)
    comps = parse_comparisons(comparisons)
    mods = tuple(dict.fromkeys(m for pair in comps for m in pair))
    largest = counts[-1]
    params = dict(model_params or {})
    if DECODES in capabilities(make_model(model)):
        params.setdefault("decode", POWER_DECODE)

    from .progress import as_wrapper

    data = []
    for i in as_wrapper(progress)(range(simulations), "simulating studies", total=simulations):
        # one seed per simulation: any simulation can be rerun on its own
        study = simulate_study(largest, scenes, objects, seed=derive_seed(seed, "power", i), population=pop,
                               catalogue=catalogue)
        data += [replace(s, scene=f"sim{i:03d}-{s.scene}", person=f"sim{i:03d}-{s.person}") for s in study]
    t0 = time.perf_counter()
    res = run_experiment(data, "tailored", (model,), modalities=list(mods), folds=folds, seed=seed, n_jobs=n_jobs,
                         backend=backend, scheduler=scheduler, progress=progress, comparisons=[],
                         model_params={model: params} if params else None,
                         source=f"deskorg power ({pop.name})")
    if res.skipped:
        first = res.skipped[0]
        raise UnsupportedConditionError(f"{len(res.skipped)} fits failed; the first: {first['model']} {first['modalities']} "
                           f"{first['person']}: {first['error']}")
    # accuracy per (simulation, person index) and modality set, each a list over folds
    acc: dict[tuple[int, int, str], list[float]] = {}
    for r in res.folds:
        sim, person = r["person"].split("-", 1)
        acc.setdefault((int(sim[3:]), int(person[1:]), r["modalities"]), []).append(r["accuracy"])

    rows = []
    for n in counts:
        for a, b in comps:
            gains, hits, ps = [], 0, []
            for i in range(simulations):
                xa = [v for p in range(1, n + 1) for v in acc[(i, p, a)]]
                xb = [v for p in range(1, n + 1) for v in acc[(i, p, b)]]
                w = welch(xa, xb)
                gain = w.mean_b - w.mean_a
                gains.append(gain)
                ps.append(w.p)
                hits += bool(gain > 0 and not math.isnan(w.p) and w.p < alpha)
            ci = mean_ci(gains)
            rows.append({"participants": n, "comparison": f"{a}:{b}", "power": hits / simulations,
                         "mean_gain": ci.mean, "gain_ci95": None if math.isnan(ci.low) else [ci.low, ci.high],
                         "simulations": simulations, "detections": hits,
                         "median_p": _nan_none(float(np.nanmedian(ps))) if not all(map(math.isnan, ps)) else None})
    config = {"population": pop.name, "participants": counts, "scenes": scenes, "objects": objects,
              "model": model, "model_params": params, "comparisons": [f"{a}:{b}" for a, b in comps],
              "simulations": simulations, "alpha": alpha, "seed": seed, "folds": folds, "protocol": "tailored",
              "test": "Welch's t-test, two-sided, over pooled person x fold accuracies; detected when gain > 0 "
                      "and p < alpha",
              "note": "simulated data: shows what the population assumes, not evidence about real people"}
    return {"version": version(), "config": config, "rows": rows,
            "run": {"backend": backend, "n_jobs": n_jobs, "fits": res.run["fits"],
                    "seconds": time.perf_counter() - t0}}


def plot_power(result: Mapping[str, Any]) -> bytes:
    """PNG bytes: power against participants, one line per comparison, alpha-level reference at 0.8.

    The lines are in the model's colour (:func:`deskorg.experiments.palette.model_colour`, as in every
    figure), told apart by line style and marker; the x axis has a tick at each participant count run.
    """
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .palette import model_colour

    cfg = result["config"]
    fig = Figure(figsize=(6, 4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    styles, markers = ("-", "--", "-.", ":"), ("o", "s", "^", "D")
    for i, comp in enumerate(cfg["comparisons"]):
        pts = [(r["participants"], r["power"]) for r in result["rows"] if r["comparison"] == comp]
        ax.plot([p for p, _ in pts], [v for _, v in pts], marker=markers[i % 4], ls=styles[i % 4], markersize=6,
                color=model_colour(cfg["model"]), label=f"{cfg['model']} {comp.replace(':', ' -> ')}")
    ax.axhline(0.8, color="grey", linestyle=":", linewidth=1, label="power 0.8")
    counts = sorted({r["participants"] for r in result["rows"]})
    ax.set_xticks(counts, [str(c) for c in counts])  # counts of people: whole numbers only
    ax.set_xlabel("participants")
    ax.set_ylabel(f"power (p < {cfg['alpha']:g}, gain > 0)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"{cfg['population']} population, {cfg['scenes']} scenes x {cfg['objects']} objects, "
                 f"{cfg['simulations']} simulations", fontsize=9)
    ax.legend(fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return buf.getvalue()


def write_power(result: Mapping[str, Any], outdir: str | Path) -> list[Path]:
    """Write ``power.json`` and ``power.png`` into ``outdir`` (each atomically); return their paths."""
    import json
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / POWER_FILE, out / PLOT_FILE]
    atomic_write_text(paths[0], json.dumps(result, indent=2, allow_nan=False) + "\n")
    atomic_write_bytes(paths[1], plot_power(result))
    return paths
