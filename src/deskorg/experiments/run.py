"""Experiments: the study's protocols over a grid of models x modality sets x people x folds.

Protocols (``docs/results.md`` documents the output):

``tailored``
    for each person separately, k-fold cross-validation over that person's scenes.
``generalized``
    everyone's scenes pooled, k-fold over scenes (``person`` is ``None``).
``lopo``
    leave one person out: train on everyone else, test on that person (one fold per person).
``noise``
    the study's synthetic data (:func:`deskorg.datasets.simulate_synthetic`) at each
    stochasticity p, k-fold over scenes.  Given data instead, its attributes are
    corrupted at each p (:func:`deskorg.datasets.corrupt`) and its relations kept.

Every grid cell (a *fit*) trains a fresh model on the training scenes and predicts
the test scenes *unplaced* (positions and relations removed), then scores them with
:mod:`deskorg.core.metrics` twice: ``accuracy`` (and ``quad_``/``rel_accuracy``) scores
the decoded, consistent scene a user gets; ``independent_accuracy`` (and
``independent_quad_``/``independent_rel_accuracy``) scores each classifier's
argmax on its own, before any decoding, as the study scored its models
(:func:`deskorg.organize.decoding.argmax_relations`).  A model without
per-label probabilities (``random``) gets the same figure for both.
:data:`SCORINGS` names the two; ``scoring`` picks the one the t-tests use.  Folds are drawn from ``seed`` and the group they split, so
every model and modality set sees the same folds; each model's ``random_state`` is
drawn from ``seed`` and the (protocol, group, fold, model), so results do not depend
on the order the grid runs in, the number of jobs or the backend.

A model that raises :class:`deskorg.errors.UnsupportedConditionError` for a
condition (e.g. the fixed-K ``forest`` on 6-9-object synthetic scenes) does not
stop the grid: the fit is recorded in :attr:`Results.skipped` with the reason and
has no aggregate.  Any other exception is a bug (or bad data) and stops the run
with its traceback.

Conflicts: a model may offer ``decode_scenes(scenes)`` (as the forests do) returning
objects with ``.relations``, ``.conflicts`` and ``.resolved`` (:mod:`deskorg.organize.decoding`'s
result; each an int or a collection, counted); then it is used instead of ``predict``
and the fold records the totals, otherwise ``None``.

The core never prints: pass ``progress`` (a callback that gets a
:class:`deskorg.experiments.progress.ProgressUpdate` after every job, with an
estimate of the time left, or an iterator wrapper such as
``deskorg.cli._common.progress``) to watch the grid.
"""

from __future__ import annotations

import hashlib
import time
import zlib
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .._version import version
from ..core.domain import Scene, parse_modalities
from ..core.metrics import score_scenes
from ..core.scenefile import dumps_scene
from ..errors import ClusterError, DeskorgError, InputError, MissingExtraError, UnsupportedConditionError
from ..models.base import DECODES, capabilities
from .comparisons import default_comparisons, score_field, welch_tests
from .results import FOLD_FIELDS, SCORE_FIELD, Results, aggregate_folds, load_results, write_results
from .specs import (
    BASELINE,
    MODALITY_TESTS,
    NOISE_LEVELS,
    PROTOCOLS,
    QUICK,
    SCORINGS,
    parse_condition,
    parse_modality_list,
    parse_model_list,
    parse_protocols,
)

# The module runs the grid; the grid's vocabulary and the CLI's parsers are in specs.py, the results and their
# files in results.py, the comparisons and Welch tests in comparisons.py (all importable from here too).
__all__ = ["BASELINE", "CONDITION_ERRORS", "FOLD_FIELDS", "MODALITY_TESTS", "NOISE_LEVELS", "PROTOCOLS", "QUICK",
           "SCORE_FIELD", "SCORINGS", "Results", "aggregate_folds", "annotate_placed", "default_comparisons",
           "derive_seed", "kfold_indices", "load_results", "parse_condition", "parse_modality_list",
           "parse_model_list", "parse_protocols", "run_experiment", "welch_tests", "write_results"]

#: the one error that means "this model cannot handle this condition": recorded as skipped, the grid goes on.
#: Anything else (ValueError, TypeError, ...) stops the run with its traceback.
CONDITION_ERRORS: tuple[type[BaseException], ...] = (UnsupportedConditionError,)

Progress = Callable[..., Any]  # a callback or an iterator wrapper: deskorg.experiments.progress

# --- configuration -----------------------------------------------------------------------

def derive_seed(seed: int, *parts: Any) -> int:
    """A 31-bit seed drawn from ``seed`` and a key, independent of call order."""
    key = zlib.crc32("|".join(map(str, parts)).encode())
    return int(np.random.SeedSequence([int(seed), key]).generate_state(1)[0] & 0x7FFFFFFF)


def kfold_indices(n: int, folds: int, seed: int, *key: Any) -> list[np.ndarray]:
    """``folds`` disjoint, sorted index arrays covering ``range(n)``, shuffled by ``seed`` and ``key``.

    Sizes differ by at most one.  Raises ``ValueError`` when ``n < folds`` or ``folds < 2``.
    """
    if folds < 2:
        raise InputError(f"folds {folds!r}: expected at least 2")
    if n < folds:
        if n < 2:  # no --folds can help: cross-validation trains on some scenes and tests on others
            raise InputError(f"{n} scene{'s' if n != 1 else ''} cannot be cross-validated: expected at least 2 "
                             "scenes (each fold is tested on a model trained on the others)")
        raise InputError(f"{n} scenes cannot be split into {folds} folds; use --folds {n} or fewer")
    perm = np.random.default_rng(derive_seed(seed, "folds", *key)).permutation(n)
    return [np.sort(f) for f in np.array_split(perm, folds)]


# --- the grid ------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Job:
    """One (protocol, group, fold, model) cell: trains one model per modality set on the same split."""

    protocol: str
    group: str
    person: str | None
    noise: float | None
    fold: int
    model: str
    modalities: tuple[str, ...]
    train: tuple[int, ...]
    test: tuple[int, ...]
    random_state: int


def _build(name: str, prototype, modalities: str, random_state: int):
    """A fresh model: from the registry (``prototype`` = its extra parameters, a dict) or a clone of an estimator."""
    if prototype is None or isinstance(prototype, Mapping):
        from ..models.registry import make_model
        return make_model(name, **(prototype or {}), modalities=modalities, random_state=random_state)
    from sklearn.base import clone
    return clone(prototype).set_params(modalities=modalities, random_state=random_state)


def _count(v) -> int:
    return int(v) if isinstance(v, (bool, int, np.integer)) else len(v)


def _predict(model, scenes: list[Scene]):
    """(decoded predictions, independent argmax predictions, conflicts, resolved).

    A model that decodes (``capabilities``) and has ``predict_proba`` is asked for probabilities once: one
    with ``decode_probs`` (every :class:`~deskorg.models.base.DecodingOrganizer`: its decoder with its fitted
    quadrant budget) decodes them, without a second inference; others go through ``decode_scenes``.  A model
    without them gives its predictions for both scorings.
    """
    if DECODES in capabilities(model) and hasattr(model, "predict_proba"):
        from ..organize.decoding import argmax_relations

        probs = model.predict_proba(scenes)
        if hasattr(model, "decode_probs"):
            res = model.decode_probs(probs, scenes)
        else:
            res = model.decode_scenes(scenes)
        return ([r.relations for r in res], [argmax_relations(p) for p in probs],
                sum(_count(r.conflicts) for r in res), sum(_count(r.resolved) for r in res))
    if DECODES in capabilities(model):
        res = model.decode_scenes(scenes)
        preds = [r.relations for r in res]
        return preds, preds, sum(_count(r.conflicts) for r in res), sum(_count(r.resolved) for r in res)
    preds = model.predict(scenes)
    return preds, preds, None, None


def _run_job(job: _Job, train: list[Scene], test: list[Scene], prototype) -> list[dict]:
    """Fit and score every modality set of ``job``; a model error becomes a ``skipped`` record."""
    blind = [s.unplaced() for s in test]  # the model sees attributes only, never the answer
    out = []
    for mods in job.modalities:
        base = {"protocol": job.protocol, "model": job.model, "modalities": mods, "person": job.person,
                "noise": job.noise, "fold": job.fold}
        try:
            model = _build(job.model, prototype, mods, job.random_state)
            c0 = time.process_time()  # this worker's CPU: on a loaded machine wall time says little
            t0 = time.perf_counter()
            model.fit(train)
            t1 = time.perf_counter()
            preds, independent, conflicts, resolved = _predict(model, blind)
            t2 = time.perf_counter()
            cpu = time.process_time() - c0
            tal = score_scenes(test, preds)
            ind = score_scenes(test, independent)
        except CONDITION_ERRORS as e:  # recorded and reported, see the module docstring
            out.append({**base, "error": f"{type(e).__name__}: {e}"})
            continue
        out.append({**base, "n": len(test), "train": len(train), "accuracy": tal.accuracy,
                    "quad_accuracy": tal.quad_accuracy, "rel_accuracy": tal.rel_accuracy,
                    "exact_accuracy": tal.exact_accuracy, "quad_correct": tal.quad_correct,
                    "quad_total": tal.quad_total, "rel_correct": tal.rel_correct, "rel_total": tal.rel_total,
                    "exact": tal.exact, "independent_accuracy": ind.accuracy,
                    "independent_quad_accuracy": ind.quad_accuracy, "independent_rel_accuracy": ind.rel_accuracy,
                    "conflicts": conflicts, "resolved": resolved,
                    "random_state": job.random_state, "fit_seconds": t1 - t0, "predict_seconds": t2 - t1,
                    "cpu_seconds": cpu})
    return out


def _run_indexed(n: int, job: _Job, train: list[Scene], test: list[Scene], prototype) -> tuple[int, list[dict]]:
    return n, _run_job(job, train, test, prototype)


def _run_job_in_group(job: _Job, group: list[Scene], prototype) -> list[dict]:
    return _run_job(job, [group[i] for i in job.train], [group[i] for i in job.test], prototype)


def _check_scenes(scenes: Sequence[Scene], need_person: bool) -> None:
    bad = [s.scene for s in scenes if s.relations is None]
    if bad:
        more = f" and {len(bad) - 5} more" if len(bad) > 5 else ""
        raise InputError(f"scene {', '.join(bad[:5])}{more}: no relations to score against "
                         "(run `deskorg annotate` first)")
    if need_person:
        bad = [s.scene for s in scenes if s.person is None]
        if bad:
            more = f" and {len(bad) - 5} more" if len(bad) > 5 else ""
            raise InputError(f"scene {', '.join(bad[:5])}{more}: no person, which the tailored and "
                             "leave-one-person-out protocols need")


def _noise_data(scenes: Sequence[Scene] | None, p: float, seed: int, n_scenes: int) -> list[Scene]:
    from ..datasets.simulate import corrupt, simulate_synthetic
    if scenes is None:
        return simulate_synthetic(n_scenes, noise=p, seed=seed)
    rng = np.random.default_rng(derive_seed(seed, "noise", p))
    return [s.with_objects([corrupt(o, p, rng) for o in s.objects], s.relations) for s in scenes]


def _plan(scenes: Sequence[Scene] | None, protocols: Sequence[str], models: Sequence[str],
         modalities: Sequence[str], folds: int, seed: int, noise_levels: Sequence[float] = NOISE_LEVELS,
         noise_scenes: int = 30, people: int | Sequence[str] | None = None, source: str | None = None
         ) -> tuple[list[_Job], dict[str, list[Scene]]]:
    """The grid's jobs and the scene groups they index, checked whole before anything runs.

    A group too small for ``folds`` is refused naming ``source`` (the data's file) and the person."""
    groups: dict[str, list[Scene]] = {}
    jobs: list[_Job] = []
    data = list(scenes) if scenes is not None else None
    if data is not None:
        _check_scenes(data, any(p in ("tailored", "lopo") for p in protocols))
        if people is not None:
            persons = sorted({s.person for s in data if s.person is not None})
            keep = set(persons[:people]) if isinstance(people, int) else set(people)
            missing = sorted(set(keep) - set(persons))
            if missing:
                raise InputError(f"people: {', '.join(missing)} not in the data; it has {', '.join(persons)}")
            data = [s for s in data if s.person in keep]
    elif any(p != "noise" for p in protocols):
        raise InputError("the tailored, generalized and lopo protocols need scenes (a DATA file)")

    def split(n, *key, who=""):
        try:
            return kfold_indices(n, folds, seed, *key)
        except InputError as e:  # the file and the person, so the user knows which data to fix
            if folds < 2:  # about the option, not the data
                raise
            where = "".join(f"{part}: " for part in (source, who) if part)
            raise InputError(f"{where}{e}") from None

    def add(protocol, group, person, noise, fold, train, test):
        for model in models:
            rs = derive_seed(seed, "model", protocol, group, fold, model)
            jobs.append(_Job(protocol, group, person, noise, fold, model, tuple(modalities),
                             tuple(int(i) for i in train), tuple(int(i) for i in test), rs))

    for protocol in protocols:
        if protocol == "tailored":
            for person in sorted({s.person for s in data}):
                key = f"person:{person}"
                groups[key] = [s for s in data if s.person == person]
                for f, test in enumerate(split(len(groups[key]), protocol, person, who=f"person {person}")):
                    add(protocol, key, person, None, f, np.setdiff1d(np.arange(len(groups[key])), test), test)
        elif protocol == "generalized":
            groups["all"] = data
            for f, test in enumerate(split(len(data), protocol)):
                add(protocol, "all", None, None, f, np.setdiff1d(np.arange(len(data)), test), test)
        elif protocol == "lopo":
            groups["all"] = data
            persons = sorted({s.person for s in data})
            if len(persons) < 2:
                raise InputError(f"leave-one-person-out needs at least 2 people; the data has {len(persons)}")
            who = np.array([s.person for s in data])
            for f, person in enumerate(persons):
                add(protocol, "all", person, None, f, np.flatnonzero(who != person), np.flatnonzero(who == person))
        elif protocol == "noise":
            for p in noise_levels:
                if not 0.0 <= float(p) <= 1.0:
                    raise InputError(f"noise level {p!r} is not a probability in [0, 1]")
                key = f"noise:{float(p):g}"
                groups[key] = _noise_data(data, float(p), seed, noise_scenes)
                for f, test in enumerate(kfold_indices(len(groups[key]), folds, seed, protocol, p)):
                    add(protocol, key, None, float(p), f, np.setdiff1d(np.arange(len(groups[key])), test), test)
        else:
            raise InputError(f"protocol {protocol!r} is not known; expected one of {', '.join(PROTOCOLS)}")
    return jobs, groups


# --- running -------------------------------------------------------------------------------

def dispatch_order(jobs: Sequence[_Job]) -> list[int]:
    """The order jobs are started in: each (protocol, model) kind spread evenly over the run (the k-th of a
    kind's n jobs at (k + 1/2) / n of the way), so that the jobs finished at any moment are a fair sample of
    all of them and the progress bar's time left, from the rate so far, holds for slow jobs (an MLN fit, a
    pooled generalized fold) and fast ones (random, one person's fold) alike."""
    kinds: dict[tuple[str, str], list[int]] = {}
    for n, j in enumerate(jobs):
        kinds.setdefault((j.protocol, j.model), []).append(n)
    at = {n: (k + 0.5) / len(ns) for ns in kinds.values() for k, n in enumerate(ns)}
    return sorted(range(len(jobs)), key=lambda n: (at[n], n))


def _execute(jobs: list[_Job], groups: dict[str, list[Scene]], prototypes: Mapping[str, Any], n_jobs: int,
             backend: str, scheduler: str | None, progress: Progress | None) -> list[list[dict]]:
    """Run every job and return their records in job order (whatever order they finished in)."""
    from .progress import as_wrapper

    wrap = as_wrapper(progress)
    desc = f"evaluating {len(jobs)} jobs x {len(jobs[0].modalities) if jobs else 0} modality sets"
    if backend == "local":
        from joblib import Parallel, delayed
        calls = (delayed(_run_indexed)(n, jobs[n], [groups[jobs[n].group][i] for i in jobs[n].train],
                                       [groups[jobs[n].group][i] for i in jobs[n].test], prototypes.get(jobs[n].model))
                 for n in dispatch_order(jobs))
        # Unordered, so that the progress bar moves as jobs finish; put back in job order after.
        runner = Parallel(n_jobs=n_jobs, return_as="generator_unordered")
        out: list[list[dict] | None] = [None] * len(jobs)
        for n, recs in wrap(runner(calls), desc, total=len(jobs)):
            out[n] = recs
        return out  # type: ignore[return-value]
    if backend == "dask":
        return _execute_dask(jobs, groups, prototypes, scheduler, wrap, desc)
    raise InputError(f"backend {backend!r} is not known; expected local or dask")


def _cluster_failure(e: BaseException) -> bool:
    """Whether ``e``, raised by a dask future's result, is the cluster's failure rather than the job's own
    error: distributed's own (a killed worker, a lost connection), a cancellation, or a worker that cannot
    import what the job needs (deskorg's own MissingExtraError is the job's)."""
    if isinstance(e, DeskorgError):
        return False
    root = type(e).__module__.partition(".")[0]
    return root in ("distributed", "asyncio", "concurrent", "tornado") or isinstance(e, (ImportError, OSError))


def _execute_dask(jobs, groups, prototypes, scheduler, wrap, desc) -> list[list[dict]]:
    if not scheduler:
        raise InputError("the dask backend needs a scheduler address, e.g. --scheduler tcp://127.0.0.1:8786")
    try:
        from distributed import Client, as_completed
    except ImportError as e:  # pragma: no cover - depends on the install
        raise MissingExtraError("the dask backend", "cluster", e.name) from None
    try:
        client = Client(scheduler, set_as_default=False, timeout="10s")
    except (OSError, TimeoutError) as e:
        raise InputError(f"cannot reach the dask scheduler at {scheduler}: {e}") from None
    with client:
        # Ship each scene group to the workers once; jobs carry only indices.
        shipped = client.scatter({k: v for k, v in groups.items()}, broadcast=True, hash=False)
        futures = [client.submit(_run_job_in_group, j, shipped[j.group], prototypes.get(j.model), pure=False)
                   for j in jobs]
        index = {f.key: i for i, f in enumerate(futures)}
        out: list[list[dict] | None] = [None] * len(jobs)
        for fut in wrap(as_completed(futures, loop=client.loop, raise_errors=False), desc, total=len(futures)):
            try:
                out[index[fut.key]] = fut.result()
            except Exception as e:
                if not _cluster_failure(e):
                    raise  # the job's own error, as on one machine (a bug keeps its traceback)
                raise ClusterError(f"dask job {index[fut.key]} failed on the cluster: {type(e).__name__}: {e}") from e
    return out  # type: ignore[return-value]


def annotate_placed(scenes: Sequence[Scene]) -> tuple[list[Scene], int]:
    """Scenes with relations: placed scenes without relations are annotated from their positions
    (as ``train`` does); returns them and how many were annotated.  Scenes with neither are left
    for :func:`run_experiment` to reject by name."""
    from ..core.annotation import annotate

    out, n = [], 0
    for s in scenes:
        if s.relations is None and s.objects and all(o.placed or o.polygon is not None for o in s.objects):
            s = annotate(s)
            n += 1
        out.append(s)
    return out, n


def _fingerprint(scenes: Sequence[Scene] | None) -> str | None:
    if scenes is None:
        return None
    h = hashlib.sha256()
    for s in scenes:
        h.update(dumps_scene(s).encode())
        h.update(b"\n")
    return h.hexdigest()


def _resolve_models(models, model_params) -> tuple[tuple[str, ...], dict[str, Any]]:
    """(model names, prototype per name): registry names with their extra parameters, or estimators."""
    if isinstance(models, Mapping):
        prototypes = dict(models)
        names = tuple(prototypes)
    else:
        names = parse_model_list(models)
        prototypes = {}
    for name, params in (model_params or {}).items():
        if name not in names or name in prototypes:
            raise InputError(f"model parameters for {name!r}: it is not a registry model of this run "
                             f"({', '.join(names)})")
        bad = sorted(set(params) & {"modalities", "random_state"})
        if bad:
            raise InputError(f"model parameters for {name!r}: {', '.join(bad)} is set by the grid, not by hand")
        prototypes[name] = dict(params)
    return names, prototypes


def _resolve_comparisons(comparisons, names: Sequence[str], mods: Sequence[str]) -> list:
    if comparisons is None:
        return default_comparisons(names, mods)
    comps = [tuple(parse_condition(c) if isinstance(c, str) else (c[0], parse_modalities(c[1])) for c in pair)
             for pair in comparisons]
    bad = [f"{m}:{s}" for pair in comps for m, s in pair if m not in names or s not in mods]
    if bad:
        raise InputError(f"comparison condition {', '.join(bad)} is not in the run "
                         f"(models {', '.join(names)}; modalities {', '.join(mods)})")
    return comps


def _split_records(done: list[list[dict]]) -> tuple[list[dict], list[dict], list[dict]]:
    """(fold records, their timings, skipped fits) from the jobs' records; raises if every fit failed."""
    fold_recs, timings, skipped = [], [], []
    for recs in done:
        for r in recs:
            if "error" in r:
                skipped.append(r)
            else:
                fold_recs.append({k: r[k] for k in FOLD_FIELDS})
                timings.append({"fit_seconds": r["fit_seconds"], "predict_seconds": r["predict_seconds"],
                                "cpu_seconds": r["cpu_seconds"]})
    if not fold_recs:
        first = skipped[0] if skipped else {"error": "the grid is empty"}
        raise UnsupportedConditionError(f"every fit failed; the first: {first['model']} {first['modalities']}: {first['error']}"
                           if skipped else first["error"])
    return fold_recs, timings, skipped


def run_experiment(scenes: Sequence[Scene] | None, protocol: str | Sequence[str] = "tailored",
                   models: str | Sequence[str] | Mapping[str, Any] = ("forest", "random"),
                   *, modalities: str | Sequence[str] = "all", folds: int = 5, seed: int = 0, n_jobs: int = -1,
                   progress: Progress | None = None, backend: str = "local", scheduler: str | None = None,
                   noise_levels: Sequence[float] = NOISE_LEVELS, noise_scenes: int = 30,
                   people: int | Sequence[str] | None = None, comparisons=None,
                   model_params: Mapping[str, Mapping[str, Any]] | None = None,
                   source: str | None = None, scoring: str = "decoded") -> Results:
    """Run one or more protocols over the grid models x modality sets x people x folds.

    ``models`` are registry names (:mod:`deskorg.models.registry`) or a mapping ``name ->
    unfitted estimator`` (cloned per fit with ``set_params(modalities=...,
    random_state=...)``).  ``people`` keeps the first N people (sorted) or the
    named ones.  ``comparisons`` lists ``((model, mods), (model, mods))`` pairs
    or ``"model:MODS"`` strings; ``None`` runs :func:`default_comparisons`.
    ``model_params`` gives registry models extra hyper-parameters, e.g.
    ``{"forest": {"decode": "study"}}``.  ``scoring`` (:data:`SCORINGS`) picks the
    accuracy the t-tests compare; both are recorded either way.
    ``scenes`` may be ``None`` for the noise protocol alone (synthetic data).
    Raises ``ValueError`` for a bad configuration before any model is trained.
    """
    protocols = parse_protocols(protocol)
    names, prototypes = _resolve_models(models, model_params)
    mods = parse_modality_list(modalities)
    score_field(scoring)
    if backend not in ("local", "dask"):
        raise InputError(f"backend {backend!r} is not known; expected local or dask")
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs == 0:
        raise InputError(f"n_jobs {n_jobs!r}: expected a positive number of processes, or -1 for all cores")
    if noise_scenes < folds and "noise" in protocols and scenes is None:
        raise InputError(f"noise_scenes {noise_scenes}: need at least as many scenes as folds ({folds})")
    for name in names:  # fail on a bad parameter now, not in the middle of the grid
        model = _build(name, prototypes.get(name), mods[0], 0)
        if hasattr(model, "check_params"):  # a bad value too, not only a bad name (else every fit is skipped)
            model.check_params()
    comps = _resolve_comparisons(comparisons, names, mods)
    jobs, groups = _plan(scenes, protocols, names, mods, folds, seed, noise_levels, noise_scenes, people, source)

    t0 = time.perf_counter()
    done = _execute(jobs, groups, prototypes, n_jobs, backend, scheduler, progress)
    seconds = time.perf_counter() - t0
    fold_recs, timings, skipped = _split_records(done)
    persons = sorted({s.person for s in scenes if s.person is not None}) if scenes is not None else []
    config = {"protocols": list(protocols), "models": list(names),
              "model_params": {k: dict(v) for k, v in (model_params or {}).items()},
              "modalities": list(mods), "folds": folds,
              "seed": seed, "noise_levels": [float(p) for p in noise_levels] if "noise" in protocols else None,
              "noise_scenes": noise_scenes if "noise" in protocols and scenes is None else None,
              "people": (people if isinstance(people, int) or people is None else sorted(people)),
              "comparisons": [[f"{a[0]}:{a[1]}", f"{b[0]}:{b[1]}"] for a, b in comps],
              "data": {"source": source, "scenes": None if scenes is None else len(scenes),
                       "persons": len(persons), "sha256": _fingerprint(scenes)},
              "scoring": scoring,
              "ci": "t-based 95% interval over fold accuracies", "test": "Welch's t-test, two-sided"}
    run = {"backend": backend, "n_jobs": n_jobs, "scheduler": scheduler if backend == "dask" else None,
           "seconds": seconds, "fits": len(fold_recs) + len(skipped),
           "fit_seconds": sum(t["fit_seconds"] for t in timings),
           "cpu_seconds": sum(t["cpu_seconds"] for t in timings), "timings": timings}
    return Results(config=config, folds=fold_recs, aggregates=aggregate_folds(fold_recs),
                   tests=welch_tests(fold_recs, comps, scoring), skipped=skipped, run=run, version=version())

