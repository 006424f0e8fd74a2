"""Random-forest organizers: the study's fixed-K ``forest`` and the permutation-invariant ``forest-anyk``.

Both train two scikit-learn random forests (Gini, fully grown, as in the study; 100 trees on
study-sized data, see :func:`auto_trees`; ``n_estimators=20`` is the study's own): one predicts
each object's quadrant, the other each ordered pair's relation.  Their probabilities (:class:`deskorg.core.domain.RelationProbs`)
go through a decoder (:mod:`deskorg.organize.decoding`, ``decode="joint"`` or
``"study"``) to consistent relations, and through :mod:`deskorg.organize.layouts` to
positions.

After fitting, each forest is compiled into a :class:`TreeEnsemble` (plain
node arrays) and prediction always runs on that, so a model loaded from a file
(:mod:`deskorg.models.registry`; no pickle) predicts exactly what the freshly trained
one did.  Features: :mod:`deskorg.models.features`.
"""

from __future__ import annotations

import functools
from typing import Sequence

import numpy as np

from ..core.domain import (
    QUAD_INDEX,
    QUADRANTS,
    REL_INDEX,
    RELATIONS,
    RelationProbs,
    Scene,
)
from ..errors import InputError, UnsupportedConditionError
from ..organize.decoding import DECODERS, QUAD_SLACK, argmax_relations  # noqa: F401 - re-exported: the study's scoring
from . import features as F
from .base import (
    MAX_STORED_K,
    MAX_TREES,
    MODALITIES,
    QUAD_SLACK_PARAM,
    SEED,
    TREES,
    Constraint,
    DecodingOrganizer,
    as_scenes,
    integer,
    learn_places,
    one_of,
    truth_scenes,
)

#: weight of the uniform distribution mixed into the trees' mean, so that no label has probability
#: exactly 0, while the forest's argmax stays exactly the plain scikit-learn forest's, ties included.
#: Tried first and dropped: leaf-count smoothing (a pseudo-samples per leaf, which weighs small leaves
#: less) and mixing in the label frequencies both changed the argmax (ties went to the frequent NONE):
#: on the bundled data (six people, tailored HUV) a = 1 cost 1 point of combined accuracy
#: (0.774 -> 0.764), a = 0.01 0.7 point of relations.  ``python benchmarks/run.py calibration``
#: measures Brier scores, calibration error and argmax accuracy for 0, this and 0.1.
SMOOTHING = 0.001
#: a smoothing weight: a number in [0, 1)
WEIGHT = Constraint("a weight in [0, 1) for the uniform distribution",
                    lambda v: isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
                    and 0 <= v < 1)




#: training rows per unit of min_samples_leaf: up to this many rows every leaf may hold one sample (the
#: study's 330 scenes give 13,860 pair rows: unchanged); 20,000 scenes of 7 objects (840,000 pair rows)
#: grow leaves of at least 9, which keeps the model a fraction of the file bound (benchmarks/bench_scale.py)
LEAF_ROWS = 100_000


def leaf_rows(n_rows: int) -> int:
    """The least number of training rows a leaf holds, for ``n_rows`` rows (1 up to :data:`LEAF_ROWS`)."""
    return 1 + n_rows // LEAF_ROWS


def max_nodes(n_rows: int) -> int:
    """The most nodes one tree can have on ``n_rows`` rows: a bootstrap sample holds about 63.2% of the
    distinct rows (64% with margin), each leaf at least :func:`leaf_rows` of them, and a binary tree
    has fewer than twice as many nodes as leaves."""
    return 2 * max(1, -(-(64 * n_rows // 100) // leaf_rows(n_rows)))


def node_bytes(n_classes: int) -> int:
    """Bytes a node takes in the model file: left, right, feature (int32), threshold and class values (float64)."""
    return 3 * 4 + 8 + 8 * n_classes


#: ``n_estimators="auto"`` (the default) grows this many trees per forest where the data allows:
#: scikit-learn's own default, and what nested cross-validation chose on the bundled study data (HUV,
#: tailored: 100 trees in 20 of 30 outer folds, 50 in 10, 20 in none, each choice made on the outer
#: fold's training scenes alone; ``python benchmarks/bench_references.py --choose-trees``).  The study's
#: 20 trees scored 1.4 / 1.8 / 4.1 points (V / HV / HUV) below it after joint decoding on the bundled data,
#: tailored (``python benchmarks/bench_references.py``), the decoder gaining from the better-estimated
#: probabilities more than the argmax does (0.3-1.2 points).
AUTO_TREES = 100
#: ... and never fewer than this (the study's 20)
MIN_AUTO_TREES = 20
#: ... nor more than fit this worst-case model size (:func:`max_nodes`): a third of the model file's bound,
#: which keeps 20,010 scenes of 7 objects at about the 20 trees whose fit was measured (issue 24: a 225 MB
#: model, 2.6 GiB peak) instead of a model the file could not hold
AUTO_BYTES = (1 << 30) // 3


def forest_bytes(n_trees: int, quad_rows: int, rel_rows: int) -> int:
    """The most bytes ``n_trees`` trees per forest take on ``quad_rows`` object rows and ``rel_rows`` pair rows."""
    return n_trees * (max_nodes(quad_rows) * node_bytes(len(QUADRANTS)) + max_nodes(rel_rows) * node_bytes(len(RELATIONS)))


def auto_trees(quad_rows: int, rel_rows: int) -> int:
    """The trees per forest ``n_estimators="auto"`` grows: :data:`AUTO_TREES`, fewer where their worst-case size
    would pass :data:`AUTO_BYTES`, never fewer than :data:`MIN_AUTO_TREES`."""
    return max(MIN_AUTO_TREES, min(AUTO_TREES, AUTO_BYTES // max(1, forest_bytes(1, quad_rows, rel_rows))))


@functools.lru_cache(maxsize=1)
def _tree_builder():
    """scikit-learn's tree builder and its bootstrap draw, or None where this scikit-learn does not offer them
    as :func:`grow_forest` calls them (then it grows a ``RandomForestClassifier``)."""
    try:
        import inspect

        from sklearn.ensemble._forest import _generate_sample_indices
        from sklearn.tree._criterion import Gini
        from sklearn.tree._splitter import BestSplitter
        from sklearn.tree._tree import DepthFirstTreeBuilder, Tree

        takes_weight = "sample_weight" in inspect.signature(_generate_sample_indices).parameters
    except (ImportError, TypeError, ValueError):
        return None
    return Gini, BestSplitter, DepthFirstTreeBuilder, Tree, _generate_sample_indices, takes_weight


def _new_tree(Tree, n_features: int, counts: np.ndarray):
    """An empty single-output classification tree of this scikit-learn."""
    try:
        return Tree(n_features, counts, 1)
    except TypeError:
        # scikit-learn 1.10 (the lock's release on Python >= 3.12) also takes each feature's category count,
        # -1 for a feature that is not categorical, as its own DecisionTreeClassifier passes for ours
        return Tree(n_features, counts, 1, np.full(n_features, -1, dtype=np.intp))


def grow_forest(x: np.ndarray, y: np.ndarray, n_trees: int, min_samples_leaf: int, random_state,
                n_classes: int, smoothing: float = 0.0) -> "TreeEnsemble":
    """Exactly ``RandomForestClassifier(n_trees, min_samples_leaf=min_samples_leaf, random_state=random_state)``
    fitted on ``x``, ``y`` (integer labels in ``range(n_classes)``), compiled to a :class:`TreeEnsemble`.

    The trees are grown by scikit-learn's own builder, splitter and Gini criterion with the seeds and bootstrap
    draws the forest would use, so the node arrays are the forest's (tested against it); what is skipped is the
    forest's per-tree Python work (cloning an estimator and re-validating the same targets, about 3 ms a tree,
    more than growing one on the study's few hundred rows).  Falls back to the forest itself where the builder's
    interface differs (``TypeError``/``ImportError``), so a scikit-learn release that moved it still fits.
    """
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.utils import check_random_state

    x = np.ascontiguousarray(x, dtype=np.float32)
    y = np.asarray(y)
    parts = _tree_builder()
    if parts is not None:
        Gini, BestSplitter, DepthFirstTreeBuilder, Tree, draw, takes_weight = parts
        classes, encoded = np.unique(y, return_inverse=True)
        yy = np.ascontiguousarray(encoded.reshape(-1, 1), dtype=np.float64)
        counts = np.array([len(classes)], dtype=np.intp)
        n, n_features = x.shape
        max_features = max(1, int(np.sqrt(n_features)))  # the classifier's "sqrt"
        seeds = check_random_state(random_state)
        try:
            trees = []
            for _ in range(int(n_trees)):
                seed = seeds.randint(np.iinfo(np.int32).max)  # what the forest gives each tree
                state = np.random.RandomState(seed)
                if takes_weight:  # the bootstrap draw of this scikit-learn's _generate_sample_indices, unweighted
                    idx = state.randint(0, n, n)
                    state.seed(seed)  # the splitter starts from the tree's seed too
                else:
                    idx = draw(seed, n, n)
                weight = np.bincount(idx, minlength=n).astype(np.float64)
                splitter = BestSplitter(Gini(1, counts), max_features, min_samples_leaf, 0.0, state, None)
                tree = _new_tree(Tree, n_features, counts)
                DepthFirstTreeBuilder(splitter, max(2, 2 * min_samples_leaf), min_samples_leaf, 0.0,
                                      np.iinfo(np.int32).max, 0.0).build(tree, x, yy, weight, None)
                trees.append(tree)
        except TypeError:
            pass  # this scikit-learn's builder takes other arguments: the forest itself is grown below
        else:
            return TreeEnsemble.from_trees(trees, classes, n_features, n_classes, smoothing)
    forest = RandomForestClassifier(n_estimators=int(n_trees), criterion="gini", max_depth=None,
                                    min_samples_leaf=min_samples_leaf, random_state=random_state).fit(x, y)
    return TreeEnsemble.from_forest(forest, n_classes, smoothing)


class TreeEnsemble:
    """A fitted forest as node arrays; ``predict_proba`` averages the trees' leaf distributions.

    All trees' nodes are concatenated: ``roots[t]`` is tree t's root; for a
    split node ``feature >= 0`` and the sample goes ``left`` when
    ``x[feature] <= threshold`` (as scikit-learn, on float32 inputs); leaves
    have ``feature < 0``.  ``value[n]`` is the leaf's class distribution over
    *all* ``n_classes`` labels (labels absent from training have 0).
    """

    FIELDS = ("roots", "left", "right", "feature", "threshold", "value")

    def __init__(self, roots, left, right, feature, threshold, value, n_features: int, smoothing: float = 0.0):
        self.roots, self.left, self.right = roots, left, right
        self.feature, self.threshold, self.value = feature, threshold, value
        self.n_features = int(n_features)
        self.smoothing = float(smoothing)

    @classmethod
    def from_forest(cls, forest, n_classes: int, smoothing: float = 0.0) -> "TreeEnsemble":
        """Compile a fitted forest whose class labels are integers in ``range(n_classes)``.

        ``smoothing`` = e in [0, 1): :meth:`predict_proba` returns (1 - e) p + e / n_classes, so a
        label no tree saw keeps a little probability instead of exactly 0; mixed after the trees'
        mean, so equal probabilities stay exactly equal and the argmax is the plain forest's.
        """
        return cls.from_trees([est.tree_ for est in forest.estimators_], forest.classes_, forest.n_features_in_,
                              n_classes, smoothing)

    @classmethod
    def from_trees(cls, trees, classes, n_features: int, n_classes: int, smoothing: float = 0.0) -> "TreeEnsemble":
        """Compile scikit-learn ``Tree`` objects whose class columns are the integer labels ``classes``."""
        classes = np.asarray(classes, dtype=int)
        parts, offset, roots = [], 0, []
        for t in trees:
            n = t.node_count
            left = np.where(t.children_left >= 0, t.children_left + offset, -1)
            right = np.where(t.children_right >= 0, t.children_right + offset, -1)
            v = t.value[:, 0, :].astype(np.float64)
            v = v / np.maximum(v.sum(axis=1, keepdims=True), 1e-300)
            full = np.zeros((n, n_classes))
            full[:, classes] = v
            parts.append((left, right, t.feature.astype(np.int64), t.threshold.astype(np.float64), full))
            roots.append(offset)
            offset += n
        cat = [np.concatenate([p[i] for p in parts]) for i in range(5)]
        return cls(np.asarray(roots, dtype=np.int64), cat[0].astype(np.int64), cat[1].astype(np.int64),
                   cat[2], cat[3], cat[4], n_features, smoothing)

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        """(n, n_classes) mean leaf distribution over the trees for rows ``x`` (n, n_features)."""
        x = np.asarray(x, dtype=np.float32)
        if x.ndim != 2 or x.shape[1] != self.n_features:
            raise InputError(f"expected rows of {self.n_features} features, got shape {x.shape}")
        if x.shape[0] == 0:
            return np.zeros((0, self.value.shape[1]))
        rows = np.arange(x.shape[0])[:, None]
        node = np.broadcast_to(self.roots, (x.shape[0], len(self.roots))).copy()
        while True:
            feat = self.feature[node]
            split = feat >= 0
            if not split.any():
                break
            xv = x[np.broadcast_to(rows, node.shape), np.where(split, feat, 0)]
            nxt = np.where(xv <= self.threshold[node], self.left[node], self.right[node])
            node = np.where(split, nxt, node)
        p = self.value[node].mean(axis=1)
        if self.smoothing > 0:  # after the mean, so that equal probabilities stay exactly equal
            p = (1.0 - self.smoothing) * p + self.smoothing / p.shape[1]
        return p

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        out = {f"{prefix}_{f}": getattr(self, f) for f in self.FIELDS}
        if len(self.left) < 2**31:  # node indices fit int32: a third less per node (readers take any integer type)
            for f in ("roots", "left", "right", "feature"):
                out[f"{prefix}_{f}"] = out[f"{prefix}_{f}"].astype(np.int32)
        out[f"{prefix}_smoothing"] = np.array([self.smoothing])
        return out

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], prefix: str, n_features: int,
                    n_classes: int) -> "TreeEnsemble":
        """Rebuild from :meth:`to_arrays` output, checking every index so that traversal is safe and ends."""
        try:
            a = {f: np.asarray(arrays[f"{prefix}_{f}"]) for f in cls.FIELDS}
        except KeyError as e:
            raise InputError(f"array {e.args[0]} is missing") from None
        for f in ("roots", "left", "right", "feature"):
            if a[f].ndim != 1 or a[f].dtype.kind not in "iu":
                raise InputError(f"array {prefix}_{f} is not a 1-d integer array")
            a[f] = a[f].astype(np.int64)
        n = len(a["left"])
        if not (len(a["right"]) == len(a["feature"]) == len(a["threshold"]) == n) or a["threshold"].ndim != 1:
            raise InputError(f"{prefix} node arrays differ in length")
        if a["value"].shape != (n, n_classes) or a["value"].dtype.kind != "f" or a["threshold"].dtype.kind != "f":
            raise InputError(f"array {prefix}_value has shape {a['value'].shape}, expected {(n, n_classes)} floats")
        if not (np.isfinite(a["value"]).all() and (a["value"] >= 0).all()):
            raise InputError(f"array {prefix}_value holds negative or non-finite probabilities")
        if len(a["roots"]) == 0 or a["roots"].min() < 0 or a["roots"].max() >= n:
            raise InputError(f"array {prefix}_roots points outside the {n} nodes")
        split = a["feature"] >= 0
        idx = np.arange(n)
        for side in ("left", "right"):
            c = a[side]
            # children come after their parent: traversal cannot loop and stays in range
            if not ((c[split] > idx[split]).all() and (c[split] < n).all() and (c[~split] == -1).all()):
                raise InputError(f"array {prefix}_{side} has child indices that are not a valid tree")
        if (a["feature"][split] >= n_features).any():
            raise InputError(f"array {prefix}_feature uses a feature beyond the {n_features} the encoding has")
        sm = np.asarray(arrays.get(f"{prefix}_smoothing", np.array([0.0])))  # absent in older files
        if sm.shape != (1,) or sm.dtype.kind != "f" or not 0.0 <= float(sm[0]) < 1.0:
            raise InputError(f"array {prefix}_smoothing is not one weight in [0, 1)")
        return cls(a["roots"], a["left"], a["right"], a["feature"], a["threshold"].astype(np.float64),
                   a["value"].astype(np.float64), n_features, float(sm[0]))


class _ForestOrganizer(DecodingOrganizer):
    """Shared machinery; subclasses choose the encoding (``_quad_rows``/``_pair_rows``) and the K rules.

    scikit-learn is imported only by :meth:`fit`: prediction runs on the compiled node arrays.
    """

    _name = "forest"
    _parameter_constraints = {"modalities": [MODALITIES], "n_estimators": [integer(1, MAX_TREES), one_of("auto")],
                              "decode": [one_of(*DECODERS)], "random_state": SEED, "smoothing": [WEIGHT],
                              "quad_slack": QUAD_SLACK_PARAM}
    provides = DecodingOrganizer.provides | {TREES}

    def __init__(self, modalities: str = "HUV", n_estimators: int | str = "auto", decode: str = "joint",
                 random_state: int | None = 0, smoothing: float = SMOOTHING, quad_slack: float = QUAD_SLACK):
        self.modalities = modalities
        self.n_estimators = n_estimators
        self.decode = decode
        self.random_state = random_state
        self.smoothing = smoothing
        self.quad_slack = quad_slack

    # -- encoding hooks -----------------------------------------------------------------------------
    def _quad_rows(self, e: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _pair_rows(self, e: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _check_fit_k(self, scenes: list[Scene]) -> None:
        raise NotImplementedError

    def _check_predict_k(self, scenes: list[Scene]) -> None:
        raise NotImplementedError

    def _feature_names(self, pair: bool) -> list[str]:
        raise NotImplementedError

    # -- fitting ------------------------------------------------------------------------------------
    def fit(self, scenes: Sequence[Scene], y=None) -> "_ForestOrganizer":
        """Learn quadrants and relations from placed, annotated ``scenes`` (``y`` is ignored)."""
        mods = self.checked_modalities()
        data = as_scenes(scenes, f"{self._name}.fit")
        if not data:
            raise InputError(f"{self._name}.fit: no scenes to learn from")
        given, data = data, truth_scenes(data, f"{self._name}.fit")
        F.check_attributes(data, mods)
        places = learn_places(given)  # off-desk objects too: truth_scenes leaves them out
        self.modalities_ = mods
        self._check_fit_k(data)
        # checked before any row is encoded or tree grown: a model too large to save is refused now, not after
        # minutes of work (the rows are one per object and one per ordered pair)
        quad_rows, rel_rows = sum(s.k for s in data), sum(s.k * (s.k - 1) for s in data)
        trees = auto_trees(quad_rows, rel_rows) if self.n_estimators == "auto" else int(self.n_estimators)
        self._check_size(len(data), quad_rows, rel_rows, trees)
        self.semantic_ = None
        if "S" in mods:  # the names' embeddings, reduced by PCA fitted on the training objects' names
            from ..semantic.modality import SemanticReducer

            self.semantic_ = SemanticReducer(F.SEMANTIC_COMPONENTS).fit([o.name for s in data for o in s.objects])
        xq, yq, xr, yr = [], [], [], []
        for s in data:
            e = F.encode_objects(s, mods, self.semantic_)
            xq.append(self._quad_rows(e))
            yq.append([QUAD_INDEX[s.relations.quad[o]] for o in s.ids])
            pi, pj = F.ordered_pairs(s.k)
            xr.append(self._pair_rows(e))
            ids = s.ids  # a property that builds its tuple on every read
            yr.append([REL_INDEX[s.relations.dir[(ids[a], ids[b])]] for a, b in zip(pi, pj)])
        xr_all = np.vstack(xr)
        if xr_all.shape[0] == 0:
            raise InputError(f"{self._name}.fit: every scene has one object, so there are no pairs to learn from")
        xq_all = np.vstack(xq)
        yr_all = np.concatenate([np.asarray(v, int) for v in yr])
        self.quad_trees_ = grow_forest(xq_all, np.concatenate(yq), trees, leaf_rows(xq_all.shape[0]),
                                       self.random_state, len(QUADRANTS), float(self.smoothing))
        self.rel_trees_ = grow_forest(xr_all, yr_all, trees, leaf_rows(xr_all.shape[0]), self.random_state,
                                      len(RELATIONS), float(self.smoothing))
        self.n_estimators_ = trees
        self.fingerprint_ = F.fingerprint(data)
        self.places_ = places
        self.n_scenes_ = len(data)
        self.feature_names_ = self._feature_names(pair=False)
        self.rel_feature_names_ = self._feature_names(pair=True)
        return self

    def _check_size(self, n_scenes: int, quad_rows: int, rel_rows: int, trees: int) -> None:
        """Refuse (:class:`InputError`) a fit whose trees could exceed the model file's bound, before it starts."""
        from .persistence import MAX_MODEL_BYTES

        most = forest_bytes(trees, quad_rows, rel_rows)
        if most > MAX_MODEL_BYTES:
            fit = max(1, int(trees * MAX_MODEL_BYTES / most))
            raise InputError(f"{self._name}: {trees} trees on {n_scenes:,} scenes could make a model of "
                             f"up to {most / 1e6:,.0f} MB, more than the {MAX_MODEL_BYTES / 1e6:,.0f} MB a model "
                             f"file may hold; use at most n_estimators={fit} or fewer scenes")

    # -- prediction ---------------------------------------------------------------------------------
    def predict_proba(self, scenes: Sequence[Scene]) -> list[RelationProbs]:
        """Per scene, P(quadrant) per object and P(relation) per ordered pair (positions are ignored)."""
        self.check_is_fitted()
        data = as_scenes(scenes, f"{self._name}.predict_proba")
        self._check_predict_k(data)
        F.check_attributes(data, self.modalities_)
        encoded = [F.encode_objects(s, self.modalities_, getattr(self, "semantic_", None)) for s in data]
        # One traversal for all scenes: far cheaper than one per scene.
        pq = self.quad_trees_.predict_proba(np.vstack([self._quad_rows(e) for e in encoded])) if data else None
        rows = [self._pair_rows(e) for e in encoded]
        pr = self.rel_trees_.predict_proba(np.vstack(rows)) if data else None
        out, oq, orr = [], 0, 0
        for s in data:
            k = s.k
            q = pq[oq:oq + k]
            d = np.zeros((k, k, len(RELATIONS)))
            pi, pj = F.ordered_pairs(k)
            d[pi, pj] = pr[orr:orr + len(pi)]
            oq += k
            orr += len(pi)
            out.append(RelationProbs(s.ids, q, d))
        return out

    # -- persistence hooks (deskorg.models.registry) ---------------------------------------------------------
    def _to_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        self.check_is_fitted()
        state = {"modalities": self.modalities_, "n_scenes": self.n_scenes_, "fingerprint": self.fingerprint_,
                 "quad_features": self.quad_trees_.n_features, "rel_features": self.rel_trees_.n_features,
                 **self._k_state()}
        arrays = {**self.quad_trees_.to_arrays("quad"), **self.rel_trees_.to_arrays("rel")}
        if getattr(self, "semantic_", None) is not None:  # which encoder and weights S was trained with
            state["semantic"], sem_arrays = self.semantic_.to_state("semantic")
            arrays.update(sem_arrays)
        return state, arrays

    def _from_state(self, state: dict, arrays: dict[str, np.ndarray]) -> None:
        mods = self.checked_modalities()
        if state.get("modalities") != mods:
            raise InputError(f"state modalities {state.get('modalities')!r} differ from the parameter {mods!r}")
        self.modalities_ = mods
        self.semantic_ = None
        if "S" in mods:
            from ..semantic.modality import SemanticReducer

            sem = state.get("semantic")
            if not isinstance(sem, dict) or not {"semantic_mean", "semantic_components"} <= set(arrays):
                raise InputError("modality S: the model file lacks the semantic encoder's state")
            try:
                self.semantic_ = SemanticReducer.from_state(sem, arrays, "semantic")
            except (KeyError, TypeError, ValueError) as e:
                raise InputError(f"modality S: the semantic state is not valid ({e})") from None
            if self.semantic_.components_.shape[0] != F.SEMANTIC_COMPONENTS:
                raise InputError(f"modality S: {self.semantic_.components_.shape[0]} components stored, "
                                 f"expected {F.SEMANTIC_COMPONENTS}")
        # bounded before use: the feature names of K = 10**30 would never finish allocating
        for key, v in (("k", state.get("k")), *(("ks", x) for x in (state.get("ks") or []
                                                                      if isinstance(state.get("ks"), list) else []))):
            if isinstance(v, int) and not isinstance(v, bool) and v > MAX_STORED_K:
                raise InputError(f"{key} {v} is more objects than a scene may have (at most {MAX_STORED_K})")
        self._set_k_state(state)
        nq, nr = len(self._feature_names(False)), len(self._feature_names(True))
        if state.get("quad_features") != nq or state.get("rel_features") != nr:
            raise InputError(f"feature counts {state.get('quad_features')}/{state.get('rel_features')} do not match "
                             f"the encoding ({nq}/{nr})")
        self.quad_trees_ = TreeEnsemble.from_arrays(arrays, "quad", nq, len(QUADRANTS))
        self.rel_trees_ = TreeEnsemble.from_arrays(arrays, "rel", nr, len(RELATIONS))
        nq, nr = len(self.quad_trees_.roots), len(self.rel_trees_.roots)
        if nq != nr:  # both forests are grown with one n_estimators: a file that differs was not written by fit
            raise InputError(f"array quad_roots holds {nq} trees but rel_roots {nr}; the quadrant and relation "
                             "forests of one model have the same number of trees")
        self.n_estimators_ = nr
        for what, t in (("quad", self.quad_trees_), ("rel", self.rel_trees_)):
            split = t.feature >= 0
            # a NaN threshold sends every input right; an all-zero leaf predicts no class at all
            if not np.isfinite(t.threshold[split]).all():
                raise InputError(f"array {what}_threshold holds NaN or infinite split thresholds")
            if not (t.value[~split].sum(axis=1) > 0).all():
                raise InputError(f"array {what}_value has leaves whose class distribution is all zero")
        fp = state.get("fingerprint")
        if not (isinstance(fp, str) and len(fp) == 64):
            raise InputError("fingerprint is not a SHA-256 hex digest")
        self.fingerprint_ = fp
        n = state.get("n_scenes")
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise InputError(f"n_scenes {n!r} is not a positive integer")
        self.n_scenes_ = n
        self.feature_names_ = self._feature_names(pair=False)
        self.rel_feature_names_ = self._feature_names(pair=True)

    def _k_state(self) -> dict:
        raise NotImplementedError

    def _set_k_state(self, state: dict) -> None:
        raise NotImplementedError


class ForestOrganizer(_ForestOrganizer):
    """The study's random forests (model ``"forest"``): fixed-K encoding.

    An object's input is its one-hot vector followed by those of the other
    objects in scene order (a pair's: both objects', then the rest), so a model
    trained on K-object scenes accepts only K-object scenes; ``forest-anyk``
    (:class:`AnyKForestOrganizer`) handles any K.

    Parameters: ``modalities`` (any of H, U, V), ``n_estimators`` (trees per
    forest: ``"auto"``, 100 where the data allows (:func:`auto_trees`); 20 is the study's), ``decode`` (one of
    :data:`~deskorg.organize.decoding.DECODERS`), ``random_state``, ``smoothing``
    (the uniform distribution's weight in the probabilities, :data:`SMOOTHING`; 0 gives the
    study's raw leaf frequencies), ``quad_slack`` (the joint decoder's quadrant budget,
    :data:`~deskorg.organize.decoding.QUAD_SLACK`: 0 keeps the argmax quadrants).  Learned: ``k_``, ``modalities_``,
    ``n_estimators_`` (the trees grown per forest), ``quad_trees_``,
    ``rel_trees_``, ``feature_names_``, ``rel_feature_names_``,
    ``fingerprint_``, ``n_scenes_``.
    """

    _name = "forest"

    def _quad_rows(self, e):
        return F.fixed_quad_rows(e)

    def _pair_rows(self, e):
        return F.fixed_pair_rows(e)

    def _feature_names(self, pair):
        return F.fixed_feature_names(self.modalities_, self.k_, pair)

    def _check_fit_k(self, scenes):
        ks = sorted({s.k for s in scenes})
        if len(ks) > 1:
            raise UnsupportedConditionError(
                f"forest: the training scenes have {', '.join(map(str, ks))} objects; the study's forest feeds "
                "every object of a scene in a fixed order, so all scenes need the same number of objects. "
                "Use model 'forest-anyk' for scenes of mixed sizes")
        if ks[0] < 2:
            raise InputError("forest: the training scenes have 1 object; at least 2 are needed to learn relations")
        self.k_ = ks[0]

    def _check_predict_k(self, scenes):
        bad = [s for s in scenes if s.k != self.k_]
        if bad:
            s = bad[0]
            more = f" (and {len(bad) - 1} more scenes)" if len(bad) > 1 else ""
            raise UnsupportedConditionError(
                f"scene {s.scene} has {s.k} objects{more}, but this forest was trained on {self.k_}-object scenes "
                f"and accepts only {self.k_}: its input for an object is its own one-hot vector followed by those "
                f"of the other {self.k_ - 1} objects. Use model 'forest-anyk' to organise scenes of any size")

    def _k_state(self):
        return {"k": self.k_}

    def _set_k_state(self, state):
        k = state.get("k")
        if isinstance(k, bool) or not isinstance(k, int) or k < 2:
            raise InputError(f"k {k!r} is not an integer >= 2")
        self.k_ = k


class AnyKForestOrganizer(_ForestOrganizer):
    """Random forests on a permutation-invariant encoding (model ``"forest-anyk"``).

    An object's input is its own one-hot vector plus the mean and the count of
    the other objects' vectors and K (a pair's: both objects', then the same
    summary of the rest), so one model trains on scenes of mixed sizes and
    organises scenes of any size (tested from 2 to 40 objects).  Parameters
    as :class:`ForestOrganizer`; learned ``ks_`` (the sizes trained on) instead
    of ``k_``.
    """

    _name = "forest-anyk"

    def _quad_rows(self, e):
        return F.anyk_quad_rows(e)

    def _pair_rows(self, e):
        return F.anyk_pair_rows(e)

    def _feature_names(self, pair):
        return F.anyk_feature_names(self.modalities_, pair)

    def _check_fit_k(self, scenes):
        self.ks_ = tuple(sorted({s.k for s in scenes}))

    def _check_predict_k(self, scenes):
        pass

    def _k_state(self):
        return {"ks": list(self.ks_)}

    def _set_k_state(self, state):
        ks = state.get("ks")
        if not isinstance(ks, list) or not ks or not all(isinstance(k, int) and k >= 1 for k in ks):
            raise InputError(f"ks {ks!r} is not a list of scene sizes")
        self.ks_ = tuple(ks)
