"""World knowledge for names the table does not reach: the nearest entries in meaning.

:func:`infer_many` gives each name what :func:`deskorg.semantic.attributes.known` says of it, and for a name
the table does not reach (a brand, ``Cheetos``; a word it lacks, ``machete``) the values of the table's
entries nearest it in the encoder's space (MiniLM, the name alone, cosine): the ``k`` nearest whose
similarity is at least ``threshold``, each field by their similarity-weighted vote.  A name with no entry
that near gets nothing (the caller then knows nothing of it, as before).

How ``THRESHOLD`` and ``K`` were chosen: on the train half of the check list
(``tests/semantic/data/knowledge_check.tsv``, ``zlib.crc32`` of the name even), each name looked up as if
the table lacked it (its own entry masked, for the table and for the neighbours), the pair with the most
values right among those right at least 80% of the time where they give one, then the fields right at least
80% of the time on the names the table does not reach (``benchmarks/bench_knowledge.py --choose`` prints
both); the held-out half is only scored (docs/semantic.md).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from .attributes import KNOWN_KEYS, knowledge_table, known

__all__ = ["INFERRED_KEYS", "K", "THRESHOLD", "infer_many", "nearest_entries", "vote"]

#: the least cosine similarity of an entry to be taken (chosen on the check list's train half)
THRESHOLD = 0.4
#: how many of the nearest entries vote
K = 9
#: the fields the neighbours give: those right >= 80% of the time on the train half's names the table does
#: not reach (28 of them: weight 85%, temperature 96%, fragility 93%, hazard 82%; size 63%, frequency 72% and
#: material 48% were not)
INFERRED_KEYS = ("weight", "temperature", "fragility", "hazard")


@functools.lru_cache(maxsize=1)
def _table() -> dict[str, dict[str, str]]:
    return knowledge_table()


def _entry_vectors(encoder) -> tuple[tuple[str, ...], np.ndarray]:
    from .places import word_vectors

    entries = tuple(_table())
    return entries, word_vectors(entries, encoder, "{}")


def nearest_entries(names: Sequence[str], *, encoder=None, k: int = K,
                    exclude: Sequence[Sequence[str]] = ()) -> list[list[tuple[str, float]]]:
    """For each name, its ``k`` nearest table entries and their cosine similarities, best first
    (``exclude[i]``: entries not to return for name ``i``, for a leave-own-entry-out measurement)."""
    from .places import embed_names

    if not names:
        return []
    entries, W = _entry_vectors(encoder)
    index = {e: j for j, e in enumerate(entries)}
    Q = embed_names(list(names), encoder=encoder, templates=("{}",))
    sims = Q @ W.T
    out = []
    for i in range(len(names)):
        row = sims[i].copy()
        for e in (exclude[i] if i < len(exclude) else ()):
            e = e if isinstance(e, str) else " ".join(e)
            if e in index:
                row[index[e]] = -np.inf
        top = np.argsort(-row, kind="stable")[:k]
        out.append([(entries[j], float(row[j])) for j in top])
    return out


def vote(neighbours: Sequence[tuple[str, float]], threshold: float,
         keys: Sequence[str] = KNOWN_KEYS) -> dict[str, str]:
    """Each field of ``keys``: its value by the similarity-weighted vote of the ``neighbours`` at least
    ``threshold`` near."""
    table = _table()
    near = [(e, s) for e, s in neighbours if s >= threshold]
    out: dict[str, str] = {}
    for key in keys:
        score: dict[str, float] = {}
        for e, s in near:
            v = table[e].get(key)
            if v is not None:
                score[v] = score.get(v, 0.0) + s
        if score:
            out[key] = max(sorted(score), key=score.__getitem__)
    return out


def infer_many(names: Sequence[str], *, encoder=None, threshold: float = THRESHOLD, k: int = K,
               keys: Sequence[str] = INFERRED_KEYS,
               exclude: Sequence[Sequence[tuple[str, ...]]] = ()) -> dict[str, dict[str, str]]:
    """``{name: its known attributes}``: the table's (:func:`known`), else, for ``keys``, the vote of its ``k``
    nearest entries at least ``threshold`` near in meaning (empty when none is).  ``exclude[i]``: entries not
    to use for ``names[i]`` (to measure names the table lacks)."""
    names = list(names)
    ex = [frozenset(tuple(e) for e in (exclude[i] if i < len(exclude) else ())) for i in range(len(names))]
    out = {n: known(n, exclude=e) for n, e in zip(names, ex)}
    silent = [i for i, n in enumerate(names) if not out[n]]
    near = nearest_entries([names[i] for i in silent], encoder=encoder, k=k, exclude=[ex[i] for i in silent])
    for i, nb in zip(silent, near):
        out[names[i]] = vote(nb, threshold, keys)
    return out
