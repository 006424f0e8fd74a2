"""The world-knowledge table on a check list written apart from it: coverage and accuracy per field.

The check list (``tests/semantic/data/knowledge_check.tsv``) holds 220 everyday objects of homes, offices,
kitchens, garages, labs, wardrobes, bathrooms and children's rooms with the true value of each knowledge
field, written by hand before the table was changed and not taken from TidyBot's unseen objects or the
blind attribute set.  Its train half (``zlib.crc32`` of the name even) is for choosing; the held-out half
is only scored.  Each name is read as the placer reads it (the table, then what the name states: ``frozen
lasagna`` is frozen).  For each half it prints how many names the table reaches (coverage), and per field
the share right of the names with a true value (a name not reached counts as wrong) and of those given a
value (precision): the table as shipped; then with each name's own entry masked (the same engineer wrote
the list and then the table, so only masked does the list measure names the table lacks); then masked
with the nearest-entries fallback (``deskorg.semantic.knowledge.infer_many``) at its shipped settings.

Targets (issue 30, this benchmark's own), on the held-out half with the fallback: coverage >= 90% and the
precision of every field but frequency >= 80% (the table must be right where it speaks, not only speak
often).  Frequency is printed, not a target: how often a thing is used is the person's own (the check
list and the table, written by one engineer, agree on it 56-64% of the time).

Run: ``python benchmarks/run.py knowledge`` (``--quick``: the table alone, no encoder, the precision target
only; ``--field`` prints each wrong value of the train half; ``--choose`` the fallback's grid).
"""

from __future__ import annotations

import argparse
import sys
import zlib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, load, quick_args

from deskorg.semantic.attributes import KNOWN_KEYS, known, own_entries, stated

CHECK = Path(__file__).resolve().parents[1] / "tests" / "semantic" / "data" / "knowledge_check.tsv"
TARGET_COVERAGE, TARGET_PRECISION = 0.90, 0.80


def read_check(path: Path = CHECK) -> list[tuple[str, dict[str, str], bool]]:
    """(name, {field: true value}, in the train half) for each line of the check list."""
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        name, *values = line.split("\t")
        truth = {k: v for k, v in zip(KNOWN_KEYS, values) if v != "-"}
        out.append((name, truth, zlib.crc32(name.encode()) % 2 == 0))
    return out


def read(name: str, exclude=frozenset()) -> dict[str, str]:
    """The knowledge fields a placer reads of ``name`` (``attributes``' order: the table, then what the name
    states wins: ``frozen lasagna`` is frozen, ``rubber gloves`` rubber), the table without ``exclude``."""
    out = known(name, exclude=exclude)
    out.update({k: v for k, v in stated(name).items() if k in KNOWN_KEYS})
    return out


def masked(name: str) -> dict[str, str]:
    """:func:`read` as if the table lacked ``name``'s own entry (singular or plural)."""
    return read(name, own_entries(name))


def score(rows, lookup) -> dict:
    """Coverage and, per field, (right, with a true value, given a value) for ``lookup(name) -> dict``."""
    known_n, per = 0, {k: [0, 0, 0] for k in KNOWN_KEYS}
    wrong = []
    for name, truth, _ in rows:
        got = lookup(name)
        known_n += bool(got)
        for k, v in truth.items():
            per[k][1] += 1
            if k in got:
                per[k][2] += 1
                per[k][0] += got[k] == v
                if got[k] != v:
                    wrong.append((name, k, got[k], v))
    return {"n": len(rows), "known": known_n, "per": per, "wrong": wrong}


def report(label: str, s: dict, show_wrong: bool = False) -> None:
    print(f"{label}: {s['known']}/{s['n']} names known = {s['known'] / s['n']:.1%}")
    for k, (right, total, given) in s["per"].items():
        prec = f"{right / given:6.1%}" if given else "   -  "
        print(f"    {k:12s} right {right:3d}/{total:3d} = {right / max(total, 1):6.1%}   precision {prec} "
              f"({given} given)")
    if show_wrong:
        for w in s["wrong"]:
            print(f"      wrong: {w[0]!r} {w[1]} = {w[2]} (true {w[3]})")


def choose(train, thresholds=(0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8), ks=(1, 3, 5, 9)) -> tuple:
    """The fallback's (threshold, k) with the most values right on ``train`` (each name's own entry left out),
    among those right >= 80% where they give one; prints the grid."""
    from deskorg.semantic.knowledge import nearest_entries, vote

    names = [r[0] for r in train]
    silent = [n for n in names if not masked(n)]
    near = dict(zip(silent, nearest_entries(silent, k=max(ks), exclude=[own_entries(n) for n in silent])))
    best = None
    print(f"fallback grid, train half, own entries masked ({len(silent)} of {len(names)} names the table does not "
          "reach then): threshold k -> right / given / with a true value")
    for k in ks:
        for th in thresholds:
            got = {n: masked(n) or vote(near[n][:k], th) for n in names}
            s = score(train, got.__getitem__)
            right = sum(p[0] for p in s["per"].values())
            given = sum(p[2] for p in s["per"].values())
            total = sum(p[1] for p in s["per"].values())
            ok = given and right / given >= TARGET_PRECISION
            print(f"    {th:4.2f} {k}: {right:4d} / {given:4d} / {total}  precision {right / max(given, 1):6.1%}"
                  f"  names known {s['known']}/{s['n']}{'' if ok else '  (under 80%)'}")
            if ok and (best is None or right > best[0]):
                best = (right, th, k)
    print(f"chosen: threshold {best[1]}, k {best[2]}" if best else "chosen: none meets 80%")
    if best:
        rows = [r for r in train if r[0] in near]
        s = score(rows, lambda n: vote(near[n][:best[2]], best[1]))
        keys = [k for k, (r, _, g) in s["per"].items() if g and r / g >= TARGET_PRECISION]
        report(f"the neighbours alone on the {len(rows)} train names the table does not reach", s)
        print(f"chosen fields (right >= {TARGET_PRECISION:.0%} there): {', '.join(keys)}")
    return best


def main(argv=None) -> int:
    ap = quick_args(argparse.ArgumentParser(description=__doc__.splitlines()[0]), "the table alone, no encoder")
    ap.add_argument("--field", action="store_true", help="print each wrong value (train half only)")
    ap.add_argument("--choose", action="store_true",
                    help="the fallback's grid on the train half, each name's own entry left out (how THRESHOLD "
                         "and K were chosen)")
    args = ap.parse_args(argv)
    print(load())
    rows = read_check()
    train = [r for r in rows if r[2]]
    held = [r for r in rows if not r[2]]
    t = Targets()
    print(f"check list: {len(rows)} objects, {len(train)} train, {len(held)} held out")
    report("the table as shipped, train half", score(train, read))
    report("the table as shipped, held-out half", score(held, read))
    print("each name looked up as if the table lacked it (its own entry masked): the head reader's reach")
    report("table, train half", score(train, masked), args.field)
    s_held = score(held, masked)
    report("table, held-out half", s_held)
    final = s_held
    if args.choose:
        choose(train)
    if not args.quick:
        from deskorg.semantic.knowledge import infer_many

        def with_fallback(part):
            names = [r[0] for r in part]
            inferred = infer_many(names, exclude=[own_entries(n) for n in names])
            return score(part, lambda n: {**inferred[n], **masked(n)})
        report("table + nearest in meaning, train half", with_fallback(train))
        final = with_fallback(held)
        report("table + nearest in meaning, held-out half", final)
    if not args.quick:
        t.check(f"held-out coverage >= {TARGET_COVERAGE:.0%}", final["known"] / final["n"] >= TARGET_COVERAGE,
                f"{final['known']}/{final['n']}")
    worst = min(((r / g, k) for k, (r, _, g) in final["per"].items() if g and k != "frequency"), default=(1.0, "-"))
    t.check(f"held-out precision of every field but frequency >= {TARGET_PRECISION:.0%}",
            worst[0] >= TARGET_PRECISION, f"worst {worst[1]} {worst[0]:.1%}")
    return t.exit_code()


if __name__ == "__main__":
    sys.exit(main())
