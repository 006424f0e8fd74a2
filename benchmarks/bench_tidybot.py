"""The semantic place learners on the TidyBot benchmark: 96 people's rules, 672 unseen placements.

Prints every method's accuracy on the 672 unseen placements, overall and per tag, beside the published
figures (Wu et al. 2023: LLM summarisation 91.2%, CLIP text-embedding nearest neighbour 83.7%, LLM with the
examples only 78.5%) and a knowledge-free floor measured in this run (character n-gram TF-IDF, nearest seen
object); then how the defaults were chosen (leave-one-out on the SEEN placements only), the cold start of
``deskorg tidy`` on one scenario, the time per scenario uncached and cached, and peak RSS.

Targets (issue 30): the default method (``explained``) >= 91.2% of the 672 placements (the LLM's figure),
>= 88% with each object placed alone (without the names of the scenario's other objects to place); a set
given with ``--set PATH`` (a YAML file in the TidyBot schema, e.g. benchmarks/data/attribute-scenarios/)
>= 90%; cold start <= 1.5 s; <= 0.25 s per uncached scenario; <= 10 ms per cached scenario; peak RSS
<= 400 MB.  A missed target prints ``MISSED`` and the script exits 1.  Nothing here is chosen by looking
at the unseen placements of any set.

Run: ``python benchmarks/run.py tidybot`` (one BLAS thread; the embedding cache goes to a temporary directory;
``--quick``: the first 16 scenarios, prototype and nearest, the timing targets only, ~30 s; ``--no-unseen``:
the seen leave-one-out tables and the timings, nothing scored on the unseen placements, for development;
``--timing-only``: the four timing targets alone, as the CLI runs (benchmarks/tidybot_timing.py: whole
``deskorg`` processes, wall and CPU, the load; ``python benchmarks/run.py tidybot --timing-only``, about a
minute at low load; ``--instructions`` adds callgrind's instruction counts).
"""

from __future__ import annotations

import argparse
import collections
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

#: the environment the CLI processes are timed in (tidybot_timing): the user's, before this process limits
#: its own threads below (the CLI limits its threads itself)
USER_ENV = dict(os.environ)
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, load, quick_args

from deskorg.semantic.encoder import ENCODER_ENV, ENCODERS, MiniLMEncoder, encoder_name, make_encoder
from deskorg.semantic.places import TEMPLATES, embed_names, load_vocabulary
from deskorg.semantic.tidybot import METHODS, benchmark_scenarios, tidy

PUBLISHED = {"LLM summarisation (published)": 0.912, "CLIP nearest seen object (published)": 0.837,
             "LLM examples only (published)": 0.785}
TARGET_ACC, TARGET_COLD, TARGET_UNCACHED, TARGET_CACHED, TARGET_RSS_MB = 0.912, 1.5, 0.25, 0.010, 400
TARGET_ALONE, TARGET_SET = 0.88, 0.90


def _row(name, hits_by_tag, total_by_tag, correct, total):
    tags = " ".join(f"{t}={hits_by_tag[t] / total_by_tag[t]:.3f}" for t in sorted(total_by_tag))
    return f"{name:38s} {correct:4d}/{total} = {correct / total:6.1%}   {tags}"


def _score(result, scenarios):
    hits, tot = collections.Counter(), collections.Counter()
    for s, r in zip(scenarios, result["scenarios"]):
        for t in s.tags:
            hits[t] += r["correct"]
            tot[t] += r["total"]
    return hits, tot


def tfidf_floor(scenarios):
    """Nearest seen object by cosine of character 2-4-gram TF-IDF vectors (fitted per scenario on its names)."""
    from sklearn.feature_extraction.text import TfidfVectorizer

    out = []
    for s in scenarios:
        seen = [o for o, _ in s.seen]
        vec = TfidfVectorizer(analyzer="char_wb", ngram_range=(2, 4), lowercase=True).fit(seen + list(s.unseen_objects))
        sims = (vec.transform(list(s.unseen_objects)) @ vec.transform(seen).T).toarray()
        preds = [s.seen[j][1] for j in sims.argmax(1)]
        c = sum(p == a for p, a in zip(preds, s.answers))
        out.append({"correct": c, "total": len(preds)})
    return {"scenarios": out, "correct": sum(r["correct"] for r in out), "total": sum(r["total"] for r in out)}


def _normalise(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def loo_prototype(scenarios, encoder, templates, center):
    """Leave-one-out accuracy of the prototype learner on the SEEN placements (answers never used)."""
    hits = n = 0
    for s in scenarios:
        names = [o for o, _ in s.seen]
        y = np.array([r for _, r in s.seen])
        S = embed_names(names + list(s.unseen_objects), encoder=encoder, templates=templates)
        Z = _normalise(S - S.mean(0)) if center else S
        Z = Z[:len(names)]
        for i in range(len(names)):
            rest = np.arange(len(names)) != i
            places = [p for p in dict.fromkeys(y[rest])]
            if y[i] not in places:
                continue
            C = _normalise(np.stack([Z[rest][y[rest] == p].mean(0) for p in places]))
            hits += places[int((Z[i] @ C.T).argmax())] == y[i]
            n += 1
    return hits, n


def loo_member(scenarios, encoder, member, params):
    """Leave-one-out accuracy of one learner on the SEEN placements (answers never used): each seen object
    placed by the learner fitted on the scenario's other seen objects (it and the unseen objects are the
    scene's unlabeled names)."""
    from deskorg.semantic.places import loo_probs

    hits = n = 0
    for s in scenarios:
        X, y = [o for o, _ in s.seen], [r for _, r in s.seen]
        P, keep, places = loo_probs(member, X, y, list(s.unseen_objects), encoder, {member: params})
        hits += int((np.array(places)[P.argmax(1)] == np.array([y[i] for i in keep])).sum()) if len(keep) else 0
        n += len(keep)
    return hits, n


def _encoder_arg(value: str) -> str:
    """``--encoder``'s value as an encoder's full name; argparse shows the choices for a bad one."""
    from deskorg.errors import InputError

    try:
        return encoder_name(value)
    except InputError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def main(argv: list[str]) -> int:
    import shutil

    ap = quick_args(argparse.ArgumentParser(description=__doc__.splitlines()[0]),
                    "the first 16 scenarios, prototype and nearest only, no leave-one-out tables, "
                    "no accuracy target (it is for all 672 placements)")
    ap.add_argument("--no-unseen", action="store_true",
                    help="development: the leave-one-out tables on the SEEN placements and the timing targets "
                         "only; nothing is scored on the unseen placements")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="PATH",
                    help="also score the default on this file of scenarios (TidyBot schema, read and checked by "
                         "deskorg's reader; a directory means its scenarios.yml), per tag; repeatable")
    ap.add_argument("--loo-forest", action="store_true",
                    help="also the forest's leave-one-out on the seen placements (672 forests: minutes)")
    ap.add_argument("--timing-only", action="store_true",
                    help="only the timing targets (cold start, per scenario uncached and cached, peak RSS), as the "
                         "CLI runs; with --quick on 12 scenarios")
    ap.add_argument("--encoder", default=None, metavar="NAME", type=_encoder_arg,
                    help=f"the sentence encoder ({', '.join(ENCODERS)}; default ${ENCODER_ENV} or the first); the "
                         "CLI timings run `deskorg` with it too")
    ap.add_argument("--instructions", action="store_true",
                    help="with the timings, count instructions under callgrind where perf cannot (about 30 s of CPU)")
    args = ap.parse_args(argv)
    quick = args.quick
    targets = Targets()
    name = encoder_name(args.encoder)
    USER_ENV[ENCODER_ENV] = name  # the timed `deskorg tidy` processes embed with the same encoder
    scenarios = benchmark_scenarios()
    if quick:
        scenarios = scenarios[:16]
    n_total = sum(len(s.unseen_objects) for s in scenarios)
    print(f"TidyBot: {len(scenarios)} scenarios{' (--quick)' if quick else ''}, {n_total} unseen placements; "
          f"{load()}; encoder {name}")
    cache_dir = Path(tempfile.mkdtemp(prefix="deskorg-bench-tidybot-"))
    try:
        encoder = make_encoder(name, cache=cache_dir)
        if args.timing_only:
            timings(scenarios, encoder, cache_dir, targets, quick, args.instructions)
            return targets.exit_code()
        if args.no_unseen:
            if not quick:
                loo_tables(scenarios, encoder, forest=args.loo_forest)
            timings(scenarios, encoder, cache_dir, targets, quick, args.instructions)
            return targets.exit_code()
        print(f"\n{'method':38s} {'correct':>10s}            per tag")
        for name, acc in PUBLISHED.items():
            print(f"{name:38s} {'':>10s}   {acc:6.1%}")
        floor = tfidf_floor(scenarios)
        print(_row("char n-gram TF-IDF floor (this run)", *_score(floor, scenarios), floor["correct"], floor["total"]))
        results = {}
        for m in (("prototype", "nearest") if quick else METHODS):
            t0 = time.perf_counter()
            r = tidy(scenarios, method=m, encoder=encoder)
            results[m] = r
            label = f"deskorg {m}" + (" (default)" if m == METHODS[0] else "")
            print(_row(label, *_score(r, scenarios), r["correct"], r["total"]) + f"   [{time.perf_counter() - t0:.1f} s]")
        alone = {}
        for m in (("prototype",) if quick else (METHODS[0], "combined")):
            alone[m] = r = tidy(scenarios, method=m, encoder=encoder, alone=True)
            print(_row(f"deskorg {m} (each object alone)", *_score(r, scenarios), r["correct"], r["total"]) +
                  "   (without the other objects' names)")
        for m in (("prototype",) if quick else (METHODS[0], "combined", "transductive", "prototype")):
            r = tidy(scenarios, method=m, encoder=encoder, balanced=True)
            print(_row(f"deskorg {m} --balanced", *_score(r, scenarios), r["correct"], r["total"]) +
                  "   (assumes the seen proportions)")
        default = "prototype" if quick else METHODS[0]
        if not quick:
            explained = collections.Counter(s["explanation"] for s in results[default]["scenarios"])
            print(f"{default}: the explanations it chose from the seen placements: " +
                  "; ".join(f"{n} x {e}" for e, n in explained.most_common()))
            loo_tables(scenarios, encoder, forest=args.loo_forest)

        acc = results[default]["accuracy"]
        if quick:
            print(f"(--quick: {default} {acc:.1%} on these {n_total} placements; the {TARGET_ACC:.1%} target is "
                  f"checked on all 672 in the full run)")
        else:
            targets.check(f"{default} (default) places >= {TARGET_ACC:.1%} of the {n_total} unseen placements",
                          acc >= TARGET_ACC, f"{acc:.1%}")
            a = alone[default]["accuracy"]
            targets.check(f"{default} (default), each object alone, places >= {TARGET_ALONE:.0%} of them",
                          a >= TARGET_ALONE, f"{a:.1%}")
        for path in args.sets:
            score_set(path, encoder, targets)
        # where it fails is said per tag (the rows above); per-scenario unseen results are not printed, so
        # nobody developing against this benchmark is shown which held-out placements fail
        timings(scenarios, encoder, cache_dir, targets, quick, args.instructions)
    finally:
        shutil.rmtree(cache_dir, ignore_errors=True)
    return targets.exit_code()


def score_set(path, encoder, targets) -> None:
    """The default and the previous default on another set of scenarios, overall and per tag (scored once)."""
    from deskorg.semantic.tidybot import read_scenarios

    p = Path(path)
    scenarios = read_scenarios(p / "scenarios.yml" if p.is_dir() else p)
    n = sum(len(s.unseen_objects) for s in scenarios)
    print(f"\nthe set {path}: {len(scenarios)} scenarios, {n} placements to score")
    results = {}
    for m in (METHODS[0], "combined"):
        for alone in (False, True):
            r = tidy(scenarios, method=m, encoder=encoder, alone=alone)
            results[m, alone] = r
            print(_row(f"deskorg {m}{' (default)' if m == METHODS[0] else ''}{' alone' if alone else ''}",
                       *_score(r, scenarios), r["correct"], r["total"]))
    acc = results[METHODS[0], False]["accuracy"]
    targets.check(f"{METHODS[0]} (default) places >= {TARGET_SET:.0%} of the set {path}", acc >= TARGET_SET,
                  f"{acc:.1%}")


#: the explained placer's variants tried (nested leave-one-out on the seen placements); the first row is
#: the package default, chosen as the best of these (a tie goes to the earlier row)
EXPLAINED_GRID = [
    {}, {"strength": 0.0}, {"strength": 1.0}, {"strength": 4.0}, {"margin": 1}, {"ties": "kind"}, {"ties": "likelihood"},
    {"name_weight": 0.0}, {"name_mix": 0.0}, {"name_mix": 0.05}, {"name_mix": 0.2}, {"name_mix": 0.35},
    {"rule_center": "scene"}, {"knowledge": False}, {"knowledge": True}, {"knowledge_margin": 0},
    {"knowledge_margin": 1}, {"neighbours": 0.5}, {"neighbours": 0.6}, {"neighbours": 0.7},
    {"weights": (0.75, 0, 0, 0.25)}, {"weights": (0.25, 0, 0, 0.75)}, {"weights": (0.5, 0, 0, 0.5)},
    {"weights": (0.5, 0, 0.25, 0.25)}, {"strength": 3.0}, {"smoothing": 0.05}, {"smoothing": 0.3},
    {"empty_scale": 0.25}, {"name_weight": 2.0},
    # a thing with no value of a key as a value of its own, a value no example has to the places that take
    # others, at least 2 examples stating a value (mixtures; the last stop's default is the fourth row)
    {"absent": ()}, {"unknown": "kind"}, {"support": 1}, {"absent": (), "unknown": "kind", "support": 1},
    {"support": 3}, {"absent": ("color", "tone", "owner", "state")},
    {"absent": ("color", "owner", "state", "size", "material")},
    # the table's size, weight, ... also where a place is named for one (the last stop's default)
    {"named_knowledge": True},
    # the per-person choice's own leave-one-out leaving the held-out example's place light (before this stop)
    {"loo": "plain"},
    # the table's typical colour and formality (read where the name states none): neither, or one of them
    {"knowledge": ("fragility", "hazard", "frequency")}, {"knowledge": ("fragility", "hazard", "frequency", "color")},
    {"knowledge": ("fragility", "hazard", "frequency", "formality")},
    # a tie won only by a key every example states (the last default), not also by one that explains the places it
    # speaks of
    {"ties": "pure"},
    # the prompt templates: the four averaged (places.TEMPLATES) or the bare name; the default is the encoder's own
    # (MiniLMEncoder.templates, MPNetEncoder.templates)
    {"templates": TEMPLATES}, {"templates": ("{}",)},
    # the kind part's weights a quarter away from the default (0.5, 0.25, 0, 0.25; before the MPNet default:
    # (0.5, 0, 0, 0.5), above)
    {"weights": (0.75, 0.25, 0, 0)}, {"weights": (0.25, 0.5, 0, 0.25)}, {"weights": (0.5, 0.5, 0, 0)},
    {"weights": (0.25, 0.25, 0, 0.5)}, {"weights": (0.25, 0.25, 0.25, 0.25)}, {"weights": (0.5, 0.25, 0.25, 0)},
]

#: the protocols the grid is scored under: "plain" leave-one-out (the held-out example's place one example
#: light) and "matched" (that place kept at the others' weight, as every place is when new objects are placed)
PROTOCOLS = ("plain", "matched")


def loo_explained(scenarios, encoder) -> None:
    """The explained placer's defaults: nested leave-one-out on the SEEN placements (answers never used), under
    each protocol of :data:`PROTOCOLS`; the default must be the best row (a tie goes to the earlier row)."""
    from deskorg.semantic.evidence import ExplainedPlacer, apply_rules, loo_accuracy

    scenes = [([o for o, _ in s.seen], [r for _, r in s.seen], s.unseen_objects, s.receptacles) for s in scenarios]
    for protocol in PROTOCOLS:
        print(f"The explained placer: nested leave-one-out on the SEEN placements only, protocol {protocol!r} (each "
              "seen object placed by the placer fitted on its scenario's other seen objects, the explanation chosen "
              "on those alone" + ("; its place kept at the weight of the others" if protocol == "matched" else "") + ")")
        best = None
        for g in EXPLAINED_GRID:
            h, n, chosen = loo_accuracy(scenes, ExplainedPlacer(encoder=encoder, **g), protocol)
            if best is None or h > best[0]:
                best = (h, g)
            print(f"  {str(g) if g else 'the default':40s} seen LOO {h}/{n} = {h / n:.1%}   chosen: " +
                  ", ".join(f"{k} {v}" for k, v in sorted(chosen.items(), key=lambda kv: -kv[1])))
        print(f"  best: {best[1] or 'the default'}" + ("" if not best[1] else "  (NOT the package default: update it)"))
    # the printed rules alone, applied to the seen objects they were read from
    hits = n = 0
    for X, y, unlabeled, places in scenes:
        est = ExplainedPlacer(encoder=encoder).fit(X, y, unlabeled=unlabeled, places=places)
        got = apply_rules(est.rules_, X, encoder=encoder)
        hits += sum(a == b for a, b in zip(got, y))
        n += len(y)
    print(f"  the printed rules alone (deskorg.semantic.evidence.apply_rules) put {hits}/{n} = {hits / n:.1%} of "
          f"the seen objects where their examples say")
    knowledge_coverage(scenarios, encoder)
    loo_bias(scenarios, encoder)
    seen_misses(scenarios, encoder)


def seen_misses(scenarios, encoder) -> None:
    """Where the default fails on the SEEN placements (matched protocol), per tag and by what decided: the
    failure analysis that may be read (the unseen placements' failures are never printed)."""
    from deskorg.semantic.evidence import KIND, ExplainedPlacer, loo_accuracy

    scenes = [([o for o, _ in s.seen], [r for _, r in s.seen], s.unseen_objects, s.receptacles) for s in scenarios]
    misses: list = []
    loo_accuracy(scenes, ExplainedPlacer(encoder=encoder), "matched", misses)
    per_tag, total = collections.Counter(), collections.Counter()
    for s in scenarios:
        for t in s.tags:
            total[t] += len(s.seen)
    by_key = collections.Counter()
    for k, _, _, key in misses:
        by_key[key or KIND] += 1
        for t in scenarios[k].tags:
            per_tag[t] += 1
    print("  the default's seen misses (matched protocol), per tag: " +
          ", ".join(f"{t} {total[t] - per_tag[t]}/{total[t]} = {1 - per_tag[t] / total[t]:.1%}" for t in sorted(total)) +
          "; decided by: " + ", ".join(f"{k} {v}" for k, v in by_key.most_common()))


def loo_bias(scenarios, encoder) -> None:
    """How far the seen leave-one-out flatters the embedding: the held-out example's place is the only one an
    example short, and the held-out name is among the scene's unlabeled names (the transductive prototypes
    and the centring take it in).  The default placed each held-out seen example four ways (answers of the
    unseen placements never used): with or without its name among the unlabeled, and with every other place
    one example short too (its last example dropped) or not; then the matched protocol (its place kept at the
    others' weight) for the default and its two embedding members alone."""
    from deskorg.semantic.evidence import ExplainedPlacer, loo_accuracy

    print("  how far the seen leave-one-out flatters (the default; each held-out seen example placed by the placer "
          "fitted on the others):")
    for short in (False, True):
        for with_self in (True, False):
            hits = n = 0
            for s in scenarios:
                X, y = [o for o, _ in s.seen], [r for _, r in s.seen]
                for i in range(len(X)):
                    keep = [j for j in range(len(X)) if j != i]
                    if short:
                        last = {y[j]: j for j in keep if y[j] != y[i]}
                        keep = [j for j in keep if j not in last.values() or sum(y[k] == y[j] for k in keep) < 2]
                    unlabeled = ([X[i]] if with_self else []) + list(s.unseen_objects)
                    est = ExplainedPlacer(encoder=encoder).fit([X[j] for j in keep], [y[j] for j in keep],
                                                               unlabeled=unlabeled, places=s.receptacles)
                    hits += int(est.predict([X[i]])[0] == y[i])
                    n += 1
            print(f"    {'every place one short' if short else 'its place alone one short'}, held-out name "
                  f"{'among' if with_self else 'not among'} the unlabeled: {hits}/{n} = {hits / n:.1%}")
    scenes = [([o for o, _ in s.seen], [r for _, r in s.seen], s.unseen_objects, s.receptacles) for s in scenarios]
    for label, g in (("the default", {}), ("transductive member alone", {"weights": (1, 0, 0, 0)}),
                     ("prototype member alone", {"weights": (0, 1, 0, 0)})):
        row = []
        for protocol in PROTOCOLS:
            h, n, _ = loo_accuracy(scenes, ExplainedPlacer(encoder=encoder, **g), protocol)
            row.append(f"{protocol} {h}/{n} = {h / n:.1%}")
        print(f"    {label:28s} " + ", ".join(row))


def knowledge_coverage(scenarios, encoder) -> None:
    """How much the world-knowledge table covers, and how well its entries' nearest neighbours (in S) agree."""
    from deskorg.semantic.attributes import KNOWN_KEYS, knowledge_table, known, stated

    names = list(dict.fromkeys(o for s in scenarios for o, _ in s.seen))
    hit = sum(bool(known(n)) for n in names)
    says = sum(bool(stated(n)) for n in names)
    print(f"  the knowledge table knows {hit}/{len(names)} = {hit / len(names):.0%} of the seen object names; "
          f"{says}/{len(names)} = {says / len(names):.0%} state an attribute in words")
    table = knowledge_table()
    entries = list(table)
    W = embed_names(entries, encoder=encoder, templates=("{}",))
    sims = W @ W.T
    np.fill_diagonal(sims, -np.inf)
    nearest = sims.argmax(1)
    agree = []
    for k in KNOWN_KEYS:
        pairs = [(table[e].get(k), table[entries[j]].get(k)) for e, j in zip(entries, nearest)]
        pairs = [(a, b) for a, b in pairs if a is not None and b is not None]
        agree.append(f"{k} {sum(a == b for a, b in pairs) / max(len(pairs), 1):.0%}")
    print("  the table's own entries, each given its nearest other entry's value (the 'neighbours' option): " +
          ", ".join(agree))


def loo_tables(scenarios, encoder, forest: bool = False) -> None:
    """How the defaults were chosen: leave-one-out tables on the seen placements."""
    print("\nHow the prototype's defaults were chosen: leave-one-out on the SEEN placements only")
    best = None
    for templates in [(t,) for t in TEMPLATES] + [TEMPLATES]:
        for center in (False, True):
            h, n = loo_prototype(scenarios, encoder, templates, center)
            if best is None or h > best[0]:
                best = (h, templates, center)
            print(f"  templates={'all four' if len(templates) > 1 else templates[0]!r:24s} center={center!s:5s} "
                  f"seen LOO {h}/{n} = {h / n:.1%}")
    print(f"  chosen (best seen LOO): templates={'all four' if len(best[1]) > 1 else best[1][0]!r}, "
          f"center={best[2]}; the package default is all four templates, centred")

    print("The rule learner's number of words: leave-one-out on the SEEN placements only")
    for n_words in (1, 2, 3, 4, 5):
        h, n = loo_member(scenarios, encoder, "rule", {"n_words": n_words})
        print(f"  n_words={n_words}: seen LOO {h}/{n} = {h / n:.1%}")

    print("The transductive prototype's refinement: leave-one-out on the SEEN placements only (the grid was "
          "fixed before any run)")
    best = None
    for iters in (1, 3, 10):
        for temp in (0.05, 0.1, 0.2):
            row = []
            for weight in (0.25, 0.5, 1.0):
                h, n = loo_member(scenarios, encoder, "transductive",
                                  {"iters": iters, "assign_temperature": temp, "weight": weight})
                row.append(f"weight {weight}: {h / n:.1%}")
                if best is None or h > best[0]:
                    best = (h, iters, temp, weight)
            print(f"  iters={iters:2d} assign_temperature={temp:4}  " + "  ".join(row))
    print(f"  chosen (best seen LOO, first in grid order on a tie): iters={best[1]}, assign_temperature={best[2]}, "
          f"weight={best[3]}; the package default is iters=10, assign_temperature=0.2, weight=0.5")

    print("The default method: each learner's leave-one-out on the SEEN placements" +
          ("" if forest else " (the forest with --loo-forest: 672 forests)"))
    for m in ("transductive", "prototype", "nearest", "rule") + (("forest",) if forest else ()):
        h, n = loo_member(scenarios, encoder, m, {})
        print(f"  {m:12s} seen LOO {h}/{n} = {h / n:.1%}")
    from deskorg.semantic.places import DEFAULT_WEIGHTS, MEMBERS, loo_weights

    w, acc = loo_weights([([o for o, _ in s.seen], [r for _, r in s.seen], s.unseen_objects) for s in scenarios],
                         encoder=encoder)
    print(f"  combined     seen LOO {acc:.1%} with the weights it chooses on them ({dict(zip(MEMBERS, w))}); "
          f"the weights every embedding mix uses (combined, and explained's kind part)")
    same = tuple(w) == tuple(DEFAULT_WEIGHTS)
    print(f"  the package's DEFAULT_WEIGHTS {DEFAULT_WEIGHTS} {'are' if same else 'ARE NOT'} these weights" +
          ("" if same else ": update deskorg.semantic.places.DEFAULT_WEIGHTS"))
    loo_explained(scenarios, encoder)


def _padded_forward(enc, ids):
    """The baseline: the forward pass as first written (every text padded to the batch's longest, one small
    matrix product per text, the polynomial erf with temporaries), to time the encoder against."""
    from deskorg.semantic.encoder import _HEADS

    def erf(x):
        z = np.abs(x)
        t = np.float32(1.0) / (np.float32(1.0) + np.float32(0.5) * z)
        poly = np.float32(0.17087277)
        for c in (-0.82215223, 1.48851587, -1.13520398, 0.27886807, -0.18628806, 0.09678418, 0.37409196,
                  1.00002368, -1.26551223):
            poly = poly * t + np.float32(c)
        r = t * np.exp(poly - z * z)
        return np.where(x >= 0, np.float32(1.0) - r, r - np.float32(1.0))

    def ln(x, w, b):
        mu = x.mean(-1, keepdims=True)
        return (x - mu) / np.sqrt(((x - mu) ** 2).mean(-1, keepdims=True) + 1e-12) * w + b

    n, T = len(ids), max(len(s) for s in ids)
    tok = np.zeros((n, T), dtype=np.int64)
    mask = np.zeros((n, T), dtype=np.float32)
    for i, s in enumerate(ids):
        tok[i, :len(s)] = s
        mask[i, :len(s)] = 1.0
    x = ln(enc._word[tok] + enc._pos[:T][None] + enc._type[0], *enc._emb_ln)
    bias = ((1.0 - mask) * np.finfo(np.float32).min)[:, None, None, :]
    hd = enc.dim // _HEADS
    for qkv_w, qkv_b, ao_w, ao_b, ln1_w, ln1_b, i_w, i_b, o_w, o_b, ln2_w, ln2_b in enc._layers:
        qkv = (x @ qkv_w + qkv_b).reshape(n, T, 3, _HEADS, hd).transpose(2, 0, 3, 1, 4)
        scores = qkv[0] @ qkv[1].transpose(0, 1, 3, 2) / np.float32(np.sqrt(hd)) + bias
        p = np.exp(scores - scores.max(-1, keepdims=True))
        p /= p.sum(-1, keepdims=True)
        x = ln((p @ qkv[2]).transpose(0, 2, 1, 3).reshape(n, T, enc.dim) @ ao_w + ao_b + x, ln1_w, ln1_b)
        h = x @ i_w + i_b
        x = ln(0.5 * h * (1.0 + erf(h * np.float32(1 / np.sqrt(2)))) @ o_w + o_b + x, ln2_w, ln2_b)
    pooled = (x * mask[..., None]).sum(1) / mask.sum(1, keepdims=True)
    return pooled / np.linalg.norm(pooled, axis=1, keepdims=True)


def encoding_baseline(sample, encoder) -> None:
    """The encoder alone on the sample's texts (every name under every template), against the baseline."""
    from threadpoolctl import threadpool_limits

    texts = [[t.format(o) for t in TEMPLATES for o in [o for o, _ in s.seen] + list(s.unseen_objects)] for s in sample]
    batches = []
    for tx in texts:
        ids = [encoder.tokenizer.encode(t) for t in tx]
        order = sorted(range(len(ids)), key=lambda i: len(ids[i]))
        batches.append([[ids[i] for i in chunk] for chunk in encoder._batches(order, [len(ids[i]) for i in order])])
    with threadpool_limits(limits=1, user_api="blas"):
        took = {}
        for label, fn in (("baseline (padded)", lambda b: _padded_forward(encoder, b)), ("packed", encoder._forward)):
            t0 = time.perf_counter()
            for bs in batches:
                for b in bs:
                    fn(b)
            took[label] = (time.perf_counter() - t0) / len(batches)
        a = np.vstack([_padded_forward(encoder, b) for b in batches[0]])
        c = np.vstack([encoder._forward(b) for b in batches[0]])
    tokens = np.mean([sum(len(i) for b in bs for i in b) for bs in batches])
    print(f"encoding alone, per scenario ({np.mean([len(t) for t in texts]):.0f} texts, {tokens:.0f} tokens, "
          f"one BLAS thread): baseline {took['baseline (padded)'] * 1000:.0f} ms, packed "
          f"{took['packed'] * 1000:.0f} ms ({took['baseline (padded)'] / took['packed']:.1f}x faster); "
          f"min cosine between the two {float((a * c).sum(1).min()):.7f}")


def timings(scenarios, encoder, cache_dir, targets, quick, instructions=False) -> None:
    """The timing targets as the CLI runs them (benchmarks/tidybot_timing.py: whole ``deskorg`` processes, wall
    and CPU), after the library's own per-scenario figures and the encoder against its baseline."""
    from tidybot_timing import cli_timings

    # in-process, the library: tidy() per scenario with one encoder, uncached (a fresh cache, every name
    # encoded) and cached (its memory), for the default method and the prototype; the vocabulary is encoded
    # once per process, by the warm-up call
    sample = scenarios[:6] if quick else scenarios[:12]
    tidy(scenarios[:1], encoder=type(encoder)(encoder.weights, cache=cache_dir / "warm-up"))
    print(f"\n{load()}")
    for m in (METHODS[0], "prototype"):
        fresh = type(encoder)(encoder.weights, cache=cache_dir / f"fresh-{m}")
        took, cpu = {}, {}
        for label in ("uncached", "cached"):
            t0, c0 = time.perf_counter(), time.process_time()
            for s in sample:
                tidy([s], method=m, encoder=fresh)
            took[label] = (time.perf_counter() - t0) / len(sample)
            cpu[label] = (time.process_time() - c0) / len(sample)
        print(f"in-process tidy() per scenario ({m}{' (default)' if m == METHODS[0] else ''}, {len(sample)} "
              f"scenarios; the {len(load_vocabulary())}-word vocabulary encoded before): uncached "
              f"{took['uncached'] * 1000:.0f} ms (CPU {cpu['uncached'] * 1000:.0f} ms), cached in memory "
              f"{took['cached'] * 1000:.1f} ms (CPU {cpu['cached'] * 1000:.1f} ms)")
    if type(encoder) is MiniLMEncoder:  # the baseline is MiniLM's first forward pass
        encoding_baseline(sample, encoder)
    src = Path(__file__).resolve().parents[1] / "src" / "deskorg" / "data" / "tidybot" / "scenarios.yml"
    folder = cache_dir / "cli"
    folder.mkdir()
    cli_timings(src, folder, targets, user_env=USER_ENV, quick=quick, instr=instructions, target_cold=TARGET_COLD,
                target_uncached=TARGET_UNCACHED, target_cached=TARGET_CACHED, target_rss=TARGET_RSS_MB, load=load)
    me = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS of this benchmark process: {me:.0f} MB")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
