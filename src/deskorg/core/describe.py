"""Summaries of scene sets: counts, objects per scene, quadrant and relation frequencies."""

from __future__ import annotations

from collections import Counter
from typing import Any, Sequence

from .domain import QUADRANTS, RELATIONS, Scene


def summarize(scenes: Sequence[Scene]) -> dict[str, Any]:
    """A JSON-ready summary of ``scenes`` (relations counted over annotated scenes only)."""
    persons = Counter(s.person for s in scenes)
    ks = Counter(s.k for s in scenes)
    quads: Counter = Counter()
    rels: Counter = Counter()
    items: Counter = Counter()
    annotated = 0
    for s in scenes:
        items.update(o.extra.get("item", o.label) for o in s.objects)
        if s.relations is None:
            continue
        annotated += 1
        quads.update(s.relations.quad.values())
        # unordered pairs i < j, as the study counts relations
        ids = s.ids
        rels.update(s.relations.dir[(a, b)] for i, a in enumerate(ids) for b in ids[i + 1:]
                    if (a, b) in s.relations.dir)
    return {
        "scenes": len(scenes),
        "annotated": annotated,
        "persons": {str(p): n for p, n in sorted(persons.items(), key=lambda kv: str(kv[0]))},
        "objects_per_scene": {str(k): n for k, n in sorted(ks.items())},
        "objects": sum(s.k for s in scenes),
        "quadrants": {str(q): quads.get(q, 0) for q in QUADRANTS},
        "relations": {r: rels.get(r, 0) for r in RELATIONS},
        "items": dict(items.most_common()),
    }


def summary_markdown(summary: dict[str, Any], title: str = "Data summary") -> str:
    """The summary as a short Markdown report."""
    lines = [f"# {title}", "",
             f"- scenes: {summary['scenes']} ({summary['annotated']} annotated)",
             f"- persons: {len(summary['persons'])}",
             f"- objects: {summary['objects']} "
             f"(per scene: {', '.join(f'{k}: {n}' for k, n in summary['objects_per_scene'].items())})", "",
             "| quadrant | objects |", "|---|---|"]
    lines += [f"| {q} | {n} |" for q, n in summary["quadrants"].items()]
    total = sum(summary["relations"].values()) or 1
    lines += ["", "| relation (pairs i < j) | count | share |", "|---|---|---|"]
    lines += [f"| {r} | {n} | {100 * n / total:.1f}% |" for r, n in summary["relations"].items()]
    return "\n".join(lines) + "\n"
