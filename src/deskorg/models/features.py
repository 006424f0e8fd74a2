"""Feature encodings of objects, scenes and pairs for the forest models.

Every attribute a modality set uses (:func:`deskorg.core.domain.modality_attributes`)
becomes a one-hot block over its domain, in :data:`deskorg.core.domain.DOMAINS`
order.  Two scene encodings build on it:

* fixed-K (the study's): an object's row is its own one-hot vector followed by
  those of the other objects in scene order; a pair (i, j)'s row is i's, j's,
  then the others'.  Row length depends on K.
* any-K (permutation-invariant): own vector(s), then the mean and the count of
  the other objects' one-hot vectors, then K.  Row length does not depend on K,
  and reordering the other objects does not change a row.
"""

from __future__ import annotations

import hashlib
from typing import Sequence

import numpy as np

from ..core.domain import DOMAINS, Scene, modality_attributes, parse_modalities
from ..core.scenefile import dumps_scene
from ..errors import InputError

#: how many principal components of the name embeddings the S modality adds to each object's features
SEMANTIC_COMPONENTS = 8


def semantic_names(modalities: str) -> list[str]:
    """Names of the S columns (``S1`` ... ``S8``) when ``modalities`` has S, else none."""
    return [f"S{i + 1}" for i in range(SEMANTIC_COMPONENTS)] if "S" in parse_modalities(modalities) else []


def one_hot_names(modalities: str) -> list[str]:
    """Names of the one-hot columns for ``modalities``, e.g. ``["color=red", ..., "utility=7"]``."""
    return [f"{a}={v}" for a in modality_attributes(modalities) for v in DOMAINS[a]]


def check_attributes(scenes: Sequence[Scene], modalities: str) -> None:
    """Raise ``ValueError`` naming, per scene, the attributes ``modalities`` need that objects lack.

    E.g. ``scene s1: objects o2, o5 have no weight, which modalities HV need``.
    """
    mods = parse_modalities(modalities)
    attrs = modality_attributes(mods) + (("name",) if "S" in mods else ())
    problems = []
    for s in scenes:
        for a in attrs:
            lacking = [o.id for o in s.objects if getattr(o, a) is None]
            if lacking:
                noun = "object" if len(lacking) == 1 else "objects"
                verb = "has" if len(lacking) == 1 else "have"
                problems.append(f"scene {s.scene}: {noun} {', '.join(lacking)} {verb} no {a}, "
                                f"which modalities {mods} need" + (" (S embeds it)" if a == "name" else ""))
    if problems:
        more = f"; and {len(problems) - 10} more" if len(problems) > 10 else ""
        raise InputError("; ".join(problems[:10]) + more)


def encode_objects(scene: Scene, modalities: str, semantic=None) -> np.ndarray:
    """The (K, D) feature matrix of the scene's objects (rows in scene order): one-hot attributes, then,
    with S, the :data:`SEMANTIC_COMPONENTS` numbers ``semantic`` (a fitted
    :class:`deskorg.semantic.modality.SemanticReducer`) gives each object's name.

    Raises :class:`InputError` (see :func:`check_attributes`) when an attribute is missing.
    """
    check_attributes([scene], modalities)
    attrs = modality_attributes(modalities)
    width = sum(len(DOMAINS[a]) for a in attrs)
    out = np.zeros((scene.k, width), dtype=np.float32)
    for i, o in enumerate(scene.objects):
        col = 0
        for a in attrs:
            dom = DOMAINS[a]
            out[i, col + dom.index(getattr(o, a))] = 1.0
            col += len(dom)
    if "S" in parse_modalities(modalities):
        if semantic is None:
            raise InputError("modality S needs a fitted semantic reducer (the model's semantic_)")
        out = np.hstack([out, semantic.transform([o.name for o in scene.objects])])
    return out


def ordered_pairs(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays (I, J) of all ordered pairs i != j, row-major: (0,1), (0,2), ..., (1,0), ..."""
    i, j = np.nonzero(~np.eye(k, dtype=bool))
    return i, j


def fixed_quad_rows(e: np.ndarray) -> np.ndarray:
    """Fixed-K object rows: own vector, then the others' in scene order; shape (K, K*D)."""
    k = e.shape[0]
    idx = np.array([[i] + [m for m in range(k) if m != i] for i in range(k)], dtype=int).reshape(k, k)
    return e[idx].reshape(k, -1)


def fixed_pair_rows(e: np.ndarray) -> np.ndarray:
    """Fixed-K pair rows for :func:`ordered_pairs`: i's vector, j's, then the others' in order; (K(K-1), K*D)."""
    k = e.shape[0]
    pi, pj = ordered_pairs(k)
    if len(pi) == 0:
        return np.zeros((0, k * e.shape[1]), dtype=e.dtype)
    idx = np.array([[a, b] + [m for m in range(k) if m != a and m != b] for a, b in zip(pi, pj)], dtype=int)
    return e[idx.reshape(len(pi), k)].reshape(len(pi), -1)


def anyk_quad_rows(e: np.ndarray) -> np.ndarray:
    """Any-K object rows: own vector, mean and count of the others' vectors, K; shape (K, 3D+1)."""
    k = e.shape[0]
    others = e.sum(axis=0, keepdims=True) - e
    mean = others / max(k - 1, 1)
    return np.hstack([e, mean, others, np.full((k, 1), k, dtype=e.dtype)])


def anyk_pair_rows(e: np.ndarray) -> np.ndarray:
    """Any-K pair rows: i's vector, j's, mean and count of the remaining vectors, K; shape (K(K-1), 4D+1)."""
    k = e.shape[0]
    pi, pj = ordered_pairs(k)
    rest = e.sum(axis=0, keepdims=True) - e[pi] - e[pj]
    mean = rest / max(k - 2, 1)
    return np.hstack([e[pi], e[pj], mean, rest, np.full((len(pi), 1), k, dtype=e.dtype)])


def fixed_feature_names(modalities: str, k: int, pair: bool = False) -> list[str]:
    """Column names of the fixed-K rows: ``self:color=red``, ``other1:...`` (``a:``, ``b:`` for pairs)."""
    base = one_hot_names(modalities) + semantic_names(modalities)
    heads = (["a", "b"] + [f"other{n}" for n in range(1, k - 1)]) if pair \
        else (["self"] + [f"other{n}" for n in range(1, k)])
    return [f"{h}:{b}" for h in heads for b in base]


def anyk_feature_names(modalities: str, pair: bool = False) -> list[str]:
    """Column names of the any-K rows."""
    base = one_hot_names(modalities) + semantic_names(modalities)
    heads = ["a", "b", "rest_mean", "rest_count"] if pair else ["self", "others_mean", "others_count"]
    return [f"{h}:{b}" for h in heads for b in base] + ["k"]


def fingerprint(scenes: Sequence[Scene]) -> str:
    """SHA-256 (hex) of the scenes' canonical JSON lines, in order: identifies a training set."""
    h = hashlib.sha256()
    for s in scenes:
        h.update(dumps_scene(s).encode("utf-8"))
        h.update(b"\n")
    return h.hexdigest()
