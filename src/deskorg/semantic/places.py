"""Place learners: from a few (object name -> place) examples of one person, the place of a new object.

Each is a scikit-learn style estimator (hyper-parameters in ``__init__``, ``fit(X, y)``, ``predict``,
``predict_proba``, ``classes_``).  ``X`` is a list of objects: a name (``"banana"``) or a mapping with a
``"name"`` and any attributes (``{"name": "mug", "material": "metal", "weight": 0.3}``; only the forest
uses attributes).  ``y`` is the place of each.

All work on ``S``, the MiniLM embedding of the name (averaged over a few prompt templates, see
:data:`TEMPLATES`).  ``fit(..., unlabeled=names)`` takes the names of the other objects of the same scene
(the ones to place): they are inputs, not answers, and the learners use them only to centre the embeddings
(subtract the mean of every name in the scene, so what all the objects share, e.g. "clothing", stops
dominating the similarity and what tells them apart, e.g. "socks" against "shirt", counts).

- :class:`PrototypePlacer`: the place whose mean embedding is nearest.
- :class:`TransductivePlacer`: the prototypes refined with the scene's objects to place (soft assignments).
- :class:`NearestPlacer`: the place of the nearest example.
- :class:`ForestPlacer`: a random forest on S (reduced by PCA fitted on the scene's names) plus attributes.
- :class:`RulePlacer`: for each place a short readable rule, the category words of the vocabulary the
  package ships (``deskorg/data/categories.txt``) nearest its examples; new objects go to the place whose
  words they are most like.  ``rules_`` / :meth:`RulePlacer.describe` say the rules.
- :class:`CombinedPlacer`: a weighted mix of the others' probabilities, the weights chosen by leave-one-out
  on the examples given to ``fit`` (or given, e.g. chosen by :func:`loo_weights` over many scenes' examples).

How each default was chosen is in docs/semantic.md: by leave-one-out on the seen placements of the
TidyBot benchmark, never on its unseen ones.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Mapping, Sequence
from importlib import resources

import numpy as np

from deskorg.core.params import NONE, Constraint, check_param, integer, number, positive_number
from deskorg.errors import InvalidParameterError

__all__ = [
    "PLACERS",
    "TEMPLATES",
    "encoder_templates",
    "CombinedPlacer",
    "ForestPlacer",
    "NearestPlacer",
    "PlaceLearner",
    "PrototypePlacer",
    "RulePlacer",
    "TransductivePlacer",
    "embed_names",
    "load_vocabulary",
    "loo_probs",
    "loo_weights",
    "object_name",
    "softmax",
    "unit",
    "word_vectors",
]

#: prompt templates whose embeddings are averaged for each name
TEMPLATES = ("{}", "a photo of a {}.", "This is a {}.", "an object: {}")


def object_name(x) -> str:
    """The name of an object given as a name or as a mapping with a ``"name"``."""
    return x["name"] if isinstance(x, Mapping) else str(x)


def unit(v: np.ndarray) -> np.ndarray:
    """``v``'s rows scaled to length 1 (a zero row stays zero)."""
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def encoder_templates(encoder) -> tuple[str, ...]:
    """The prompt templates chosen for ``encoder`` (its class's ``templates``; :data:`TEMPLATES` where it names
    none), the default of a placer whose ``templates`` is None."""
    if encoder is None:
        from .encoder import get_encoder

        encoder = get_encoder()
    return tuple(getattr(encoder, "templates", None) or TEMPLATES)


def embed_names(names: Sequence[str], *, encoder=None, templates: Sequence[str] | None = TEMPLATES) -> np.ndarray:
    """Unit-length S vectors of ``names``: the mean of their embeddings under each template (``None``: the
    encoder's own, :func:`encoder_templates`)."""
    if encoder is None:
        from .encoder import get_encoder

        encoder = get_encoder()
    if templates is None:
        templates = encoder_templates(encoder)
    names = list(names)
    if not names:
        return np.zeros((0, encoder.dim), dtype=np.float32)
    texts = [t.format(n) for t in templates for n in names]
    vecs = encoder.encode(texts).reshape(len(templates), len(names), -1)
    return unit(vecs.mean(0))


def load_vocabulary() -> list[str]:
    """The category words the rule learner chooses from (``deskorg/data/categories.txt``), in file order."""
    return list(_vocabulary())


@functools.lru_cache(maxsize=1)
def _vocabulary() -> tuple[str, ...]:
    text = resources.files("deskorg").joinpath("data/categories.txt").read_text(encoding="utf-8")
    return tuple(line.strip() for line in text.splitlines() if line.strip() and not line.startswith("#"))


#: the vocabulary's S vectors, per (weights hash, words, template): encoded once per process, not per
#: scene (228 words cost about three scenes' worth of encoding; each encoder's own cache would redo it)
_WORD_VECTORS: dict[tuple, np.ndarray] = {}


def word_vectors(words: tuple[str, ...], encoder, template: str) -> np.ndarray:
    """The S vectors of a fixed list of words under one template, encoded once per process and encoder."""
    if encoder is None:
        from .encoder import get_encoder

        encoder = get_encoder()
    key = (encoder.name, encoder.weights_hash, words, template)
    if key not in _WORD_VECTORS:
        _WORD_VECTORS[key] = embed_names(words, encoder=encoder, templates=(template,))
    return _WORD_VECTORS[key]


def softmax(s: np.ndarray, temperature: float) -> np.ndarray:
    """Softmax of ``s / temperature`` over the last axis (row-wise for a matrix, per row of each matrix of a stack)."""
    z = s / temperature
    z = z - z.max(-1, keepdims=True)
    p = np.exp(z)
    return p / p.sum(-1, keepdims=True)


def _is_templates(v) -> bool:
    return (isinstance(v, (tuple, list)) and len(v) > 0
            and all(isinstance(t, str) and t.count("{}") == 1 for t in v))


#: constraints every place learner shares
TEMPLATES_PARAM = [Constraint("a non-empty sequence of templates, each with one {}", _is_templates)]
BOOL = [Constraint("True or False", lambda v: isinstance(v, bool))]
ENCODER = [NONE, Constraint("an encoder (with encode, name and weights_hash)",
                            lambda v: all(hasattr(v, a) for a in ("encode", "name", "weights_hash")))]


class PlaceLearner:
    """The place learners' protocol (scikit-learn's estimator conventions, as :class:`deskorg.models.base.Organizer`
    follows them): hyper-parameters only in ``__init__``, each declared in ``_parameter_constraints`` and
    checked at ``fit`` (:class:`~deskorg.errors.InvalidParameterError` naming a bad one); learned state in
    trailing-underscore attributes; ``predict`` before ``fit`` raises scikit-learn's ``NotFittedError``.

    ``fit(X, y, *, unlabeled=(), places=None)``, ``predict``, ``predict_proba`` (columns ``classes_``),
    ``decision_function``.  The embedding learners below share fit/predict: S vectors of the names, centred
    on the scene's names, then the learner's scores.
    """

    _parameter_constraints: dict[str, list[Constraint]] = {
        "templates": TEMPLATES_PARAM, "center": BOOL, "encoder": ENCODER}

    #: softmax temperature turning scores into probabilities (set so a typical margin gives ~0.9)
    temperature = 0.05

    def __init__(self, *, templates: Sequence[str] = TEMPLATES, center: bool = True, encoder=None):
        self.templates = templates
        self.center = center
        self.encoder = encoder

    @classmethod
    def _get_param_names(cls) -> list[str]:
        import inspect

        return [p for p in inspect.signature(cls.__init__).parameters if p != "self"]

    def get_params(self, deep: bool = True) -> dict:
        """The hyper-parameters (``__init__`` arguments) and their values."""
        return {k: getattr(self, k) for k in self._get_param_names()}

    def set_params(self, **params):
        """Set hyper-parameters by name (:class:`~deskorg.errors.InvalidParameterError` naming an unknown one)."""
        for k, v in params.items():
            if k not in self._get_param_names():
                raise InvalidParameterError(f"{type(self).__name__} has no parameter {k!r}; "
                                            f"it has {', '.join(self._get_param_names())}")
            setattr(self, k, v)
        return self

    def __repr__(self) -> str:
        import inspect

        defaults = {p.name: p.default for p in inspect.signature(type(self).__init__).parameters.values()}
        changed = [f"{k}={v!r}" for k, v in self.get_params().items() if defaults.get(k) is not v and defaults.get(k) != v]
        return f"{type(self).__name__}({', '.join(changed)})"

    def check_params(self) -> None:
        """Check every declared hyper-parameter (:class:`~deskorg.errors.InvalidParameterError` naming a bad one)."""
        for name, constraints in self._parameter_constraints.items():
            check_param(name, getattr(self, name), constraints)

    def __sklearn_is_fitted__(self) -> bool:
        return hasattr(self, "classes_")

    def check_is_fitted(self) -> None:
        """Raise scikit-learn's ``NotFittedError`` (a ValueError) unless ``fit`` has run."""
        if not self.__sklearn_is_fitted__():
            from sklearn.exceptions import NotFittedError

            raise NotFittedError(f"This {type(self).__name__} instance is not fitted yet: call 'fit' with "
                                 "examples before using it")

    def _embed(self, names: Sequence[str]) -> np.ndarray:
        return embed_names(names, encoder=self.encoder, templates=self.templates)

    def _transform(self, S: np.ndarray) -> np.ndarray:
        return unit(S - self.mean_) if self.center else S

    def fit(self, X: Sequence, y: Sequence[str], *, unlabeled: Sequence = (), places: Sequence[str] | None = None):
        """Learn from objects ``X`` placed at ``y``; ``unlabeled`` are the scene's other objects (centring only).

        ``places`` (every place objects may go) is accepted for the protocol; these learners predict only
        places with an example (:class:`~deskorg.semantic.evidence.ExplainedPlacer` reaches the others)."""
        self.check_params()
        X, y = list(X), [str(p) for p in y]
        if not X or len(X) != len(y):
            raise InvalidParameterError(f"fit needs one place per object and at least one object "
                                        f"(got {len(X)} objects, {len(y)} places)")
        self.classes_ = np.array(sorted(set(y)))
        yi = np.searchsorted(self.classes_, y)
        names = [object_name(x) for x in X]
        extra = [object_name(x) for x in unlabeled]
        S = self._embed(names + extra)
        self.mean_ = S.mean(0) if self.center else np.zeros(S.shape[1], dtype=S.dtype)
        self._fit(X, self._transform(S[:len(names)]), yi, self._transform(S[len(names):]))
        return self

    def decision_function(self, X: Sequence) -> np.ndarray:
        """Scores, one column per place in ``classes_`` (larger is likelier)."""
        self.check_is_fitted()
        X = list(X)
        return self._scores(X, self._transform(self._embed([object_name(x) for x in X])))

    def _proba(self, X, Z) -> np.ndarray:
        # probabilities from transformed vectors Z (leave-one-out reuses one embedding of the scene)
        return softmax(self._scores(X, Z), self.temperature)

    def predict_proba(self, X: Sequence) -> np.ndarray:
        """Probabilities, one column per place in ``classes_``."""
        self.check_is_fitted()
        X = list(X)
        return self._proba(X, self._transform(self._embed([object_name(x) for x in X])))

    def predict(self, X: Sequence) -> np.ndarray:
        """The likeliest place of each object."""
        self.check_is_fitted()
        return self.classes_[self.predict_proba(X).argmax(1)]


class PrototypePlacer(PlaceLearner):
    """The place whose examples' mean (centred) S vector has the largest cosine with the object's."""

    def _fit(self, X, Z, yi, U):
        self.prototypes_ = unit(np.stack([Z[yi == j].mean(0) for j in range(len(self.classes_))]))

    def _scores(self, X, Z):
        return Z @ self.prototypes_.T


class TransductivePlacer(PlaceLearner):
    """Prototypes refined with the scene's objects to place (their names are inputs, not answers).

    Start from :class:`PrototypePlacer`'s prototypes; then ``iters`` times: give each unlabeled object of
    the scene a soft assignment to the places (softmax of its cosines at ``assign_temperature``) and
    recompute each prototype as the sum of its examples plus ``weight`` times its assigned share of the
    unlabeled objects.  So a place whose examples are "socks" and "shirt" also takes in the scene's
    "trousers" before the scores are read, and what the new objects have in common shapes the places.
    With no unlabeled objects it is the prototype learner.  ``iters``, ``weight`` and
    ``assign_temperature`` were chosen by leave-one-out on the TidyBot benchmark's seen placements
    (docs/semantic.md).
    """

    _parameter_constraints = {**PlaceLearner._parameter_constraints, "iters": [integer(0, 1000)],
                              "weight": [number(0)], "assign_temperature": [positive_number()]}

    def __init__(self, *, iters: int = 10, weight: float = 0.5, assign_temperature: float = 0.2,
                 templates: Sequence[str] = TEMPLATES, center: bool = True, encoder=None):
        super().__init__(templates=templates, center=center, encoder=encoder)
        self.iters = iters
        self.weight = weight
        self.assign_temperature = assign_temperature

    def _fit(self, X, Z, yi, U, full=None):
        # ``full`` (optional, per place): how many examples each place has in the whole scene.  A leave-one-out
        # fold holds one out, so its place's sum is lighter and the unlabeled objects (the held-out one among
        # them) pull it harder than any place is pulled when new objects are placed; a place short of its
        # count is scaled to the mean length of the others' sums (by count when every place is short)
        k = len(self.classes_)
        own = np.stack([Z[yi == j].sum(0) for j in range(k)])
        if full is not None:
            counts = np.bincount(yi, minlength=k).astype(own.dtype)
            full = np.asarray(full, dtype=own.dtype)
            short = counts < full
            if short.any():
                norms = np.sqrt(np.einsum("ij,ij->i", own, own))
                if short.all():
                    own = own * (full / np.maximum(counts, 1))[:, None]
                else:
                    own[short] *= (norms[~short].mean() / np.maximum(norms[short], 1e-12))[:, None]
        P = unit(own)
        for _ in range(self.iters if len(U) else 0):
            q = softmax(U @ P.T, self.assign_temperature)
            P = unit(own + self.weight * (q.T @ U))
        self.prototypes_ = P

    def _scores(self, X, Z):
        return Z @ self.prototypes_.T


class NearestPlacer(PlaceLearner):
    """The place of the example whose (centred) S vector has the largest cosine with the object's."""

    def _fit(self, X, Z, yi, U):
        self.examples_, self.example_places_ = Z, yi

    def _scores(self, X, Z):
        sims = Z @ self.examples_.T
        return np.stack([sims[:, self.example_places_ == j].max(1) for j in range(len(self.classes_))], 1)


class ForestPlacer(PlaceLearner):
    """A random forest on S reduced by PCA (fitted on the scene's names, examples and unlabeled) plus attributes.

    Attributes are the keys other than ``name`` of mapping objects (strings one-hot, numbers as they are).
    """

    _parameter_constraints = {**PlaceLearner._parameter_constraints, "n_components": [integer(1, 384)],
                              "n_estimators": [integer(1, 10_000)], "random_state": [integer(0, 2**32 - 1), NONE]}

    def __init__(self, *, n_components: int = 8, n_estimators: int = 100, random_state: int = 0,
                 templates: Sequence[str] = TEMPLATES, center: bool = True, encoder=None):
        super().__init__(templates=templates, center=center, encoder=encoder)
        self.n_components = n_components
        self.n_estimators = n_estimators
        self.random_state = random_state

    def _features(self, X, Z):
        parts = [Z @ self.components_.T]
        if self.vectorizer_ is not None:
            rows = [{k: v for k, v in x.items() if k != "name"} if isinstance(x, Mapping) else {} for x in X]
            parts.append(self.vectorizer_.transform(rows))
        return np.hstack(parts)

    def _fit(self, X, Z, yi, U):
        from sklearn.ensemble import RandomForestClassifier

        A = np.vstack([Z, U])
        k = max(1, min(self.n_components, A.shape[0] - 1))
        # principal directions of the scene's names (what varies among them), by SVD
        _, _, vt = np.linalg.svd(A - A.mean(0), full_matrices=False)
        self.components_ = vt[:k]
        rows = [{k: v for k, v in x.items() if k != "name"} for x in X if isinstance(x, Mapping)]
        self.vectorizer_ = None
        if any(rows):
            from sklearn.feature_extraction import DictVectorizer

            self.vectorizer_ = DictVectorizer(sparse=False).fit(rows)
        self.forest_ = RandomForestClassifier(n_estimators=self.n_estimators, random_state=self.random_state,
                                              n_jobs=1).fit(self._features(X, Z), yi)

    def _scores(self, X, Z):
        p = np.zeros((len(X), len(self.classes_)))
        p[:, self.forest_.classes_] = self.forest_.predict_proba(self._features(X, Z))
        return p

    def _proba(self, X, Z):
        return self._scores(X, Z)


class RulePlacer(PlaceLearner):
    """For each place a rule of ``n_words`` category words from the shipped vocabulary, said in words.

    The words of a place are the vocabulary words nearest (cosine) to the mean of its examples, words and
    examples both centred on the scene's names (so "fruit" is chosen for a banana and an apple because it
    is what sets them apart from the scene's toys, not because everything is food).  A new object goes to
    the place with the highest cosine between the object and any of its words.  ``rules_`` maps each place
    to its words; :meth:`describe` joins them (``"toy or stuffed toy"``).
    """

    temperature = 0.05
    _parameter_constraints = {**PlaceLearner._parameter_constraints, "n_words": [integer(1, 50)],
                              "vocabulary": [NONE, Constraint("a non-empty sequence of words", lambda v: isinstance(
                                  v, (list, tuple)) and len(v) > 0 and all(isinstance(w, str) and w for w in v))],
                              "word_template": [Constraint("a template with one {}", lambda v: isinstance(v, str)
                                                           and v.count("{}") == 1)]}

    def __init__(self, *, n_words: int = 3, vocabulary: Sequence[str] | None = None, word_template: str = "{}",
                 templates: Sequence[str] = TEMPLATES, center: bool = True, encoder=None):
        super().__init__(templates=templates, center=center, encoder=encoder)
        self.n_words = n_words
        self.vocabulary = vocabulary
        self.word_template = word_template

    def _centred_vocabulary(self) -> tuple[list[str], np.ndarray]:
        """The vocabulary and its vectors centred on ``mean_`` (kept while ``mean_`` is the same object)."""
        words = list(self.vocabulary) if self.vocabulary is not None else load_vocabulary()
        memo = getattr(self, "_centred_words", None)
        if memo is None or memo[0] is not self.mean_ or memo[1] != words:
            # leave-one-out refits with the same centre: the words' vectors are the same
            W = self._transform(word_vectors(tuple(words), self.encoder, self.word_template))
            self._centred_words = memo = (self.mean_, words, W, {})
        return words, memo[2]

    def _place_words(self, rows: np.ndarray) -> list[int]:
        """The indices of the ``n_words`` vocabulary words nearest the mean of one place's example vectors
        ``rows``; call :meth:`_centred_vocabulary` first."""
        W, known = self._centred_words[2], self._centred_words[3]
        # a place's words depend only on its examples' vectors: the leave-one-out folds that keep all of a
        # place's examples ask for the same words again (the same bytes give the same words)
        key = (self.n_words, rows.shape, rows.dtype.str, rows.tobytes())
        if key not in known:
            centre = unit(rows.mean(0))
            known[key] = [int(i) for i in np.argsort(-(W @ centre), kind="stable")[:self.n_words]]
        return list(known[key])

    def _fit(self, X, Z, yi, U):
        words, W = self._centred_vocabulary()
        chosen = [self._place_words(Z[yi == j]) for j in range(len(self.classes_))]
        self.word_vectors_ = W
        self.word_index_ = chosen
        self.rules_ = {str(c): [words[i] for i in chosen[j]] for j, c in enumerate(self.classes_)}

    def _scores(self, X, Z):
        S = Z @ self.word_vectors_.T
        return np.stack([S[:, c].max(1) for c in self.word_index_], 1)

    def describe(self) -> dict[str, str]:
        """Each place's rule in words, e.g. ``{"coffee table": "fruit or snack", "storage box": "toy or doll"}``."""
        return {place: " or ".join(words) for place, words in self.rules_.items()}


#: the learners by method name (``deskorg tidy --method``)
PLACERS = {"prototype": PrototypePlacer, "transductive": TransductivePlacer, "nearest": NearestPlacer,
           "forest": ForestPlacer, "rule": RulePlacer}

#: the combination's default members
MEMBERS = ("transductive", "prototype", "nearest", "rule")

#: the members' weights ``deskorg tidy`` uses unless told to choose them on its own examples: the ones
#: :func:`loo_weights` chooses on the 672 seen placements of the TidyBot benchmark (never its unseen ones;
#: ``python benchmarks/run.py tidybot`` recomputes the choice and says whether it still is this)
DEFAULT_WEIGHTS = (0.5, 0.0, 0.0, 0.5)


def _weight_grid(m: int, steps: int = 4) -> list[tuple[float, ...]]:
    return [tuple(c / steps for c in combo) for combo in itertools.product(range(steps + 1), repeat=m)
            if sum(combo) == steps]


def loo_probs(member: str, X, y, unlabeled, encoder, params) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Each example's probabilities from the member fitted on the other examples (columns: sorted places).

    The same as fitting the member afresh for each held-out example with that example among the scene's
    unlabeled objects (it is an input): the scene's names, so their centre and every vector, are then the
    same in every fold, and are embedded once.
    """
    places = sorted(set(y))
    est = PLACERS[member](encoder=encoder, **params.get(member, {}))
    names = [object_name(x) for x in X] + [object_name(u) for u in unlabeled]
    S = est._embed(names)
    est.mean_ = S.mean(0) if est.center else np.zeros(S.shape[1], dtype=S.dtype)
    Z = est._transform(S)
    n = len(X)
    out, keep = [], []
    for i in range(n):
        rest = [j for j in range(n) if j != i]
        rest_y = [y[j] for j in rest]
        if y[i] not in rest_y:  # its place has no other example: no learner could place it
            continue
        est.classes_ = np.array(sorted(set(rest_y)))
        est._fit([X[j] for j in rest], Z[rest], np.searchsorted(est.classes_, rest_y), np.vstack([Z[i:i + 1], Z[n:]]))
        p = np.zeros(len(places))
        p[np.searchsorted(places, est.classes_)] = est._proba([X[i]], Z[i:i + 1])[0]
        out.append(p)
        keep.append(i)
    return np.array(out).reshape(len(out), len(places)), np.array(keep, dtype=int), places


def loo_weights(scenes: Sequence[tuple[Sequence, Sequence[str], Sequence]], *, members: Sequence[str] = MEMBERS,
                encoder=None, params: Mapping | None = None, steps: int = 4) -> tuple[tuple[float, ...], float]:
    """The members' weights with the best leave-one-out accuracy over the examples of ``scenes``.

    ``scenes`` are ``(X, y, unlabeled)`` triples; only their examples (``X``, ``y``) are scored.  Weights
    are on a simplex grid of ``steps`` steps; ties go to the larger mean log-probability of the truth.
    Returns ``(weights, loo_accuracy)``.
    """
    params = dict(params or {})
    per_scene = []
    for X, y, unlabeled in scenes:
        X, y = list(X), [str(p) for p in y]
        probs, truth = [], None
        for m in members:
            p, keep, places = loo_probs(m, X, y, list(unlabeled), encoder, params)
            probs.append(p)
            truth = np.searchsorted(places, [y[i] for i in keep])
        if truth is not None and len(truth):
            per_scene.append((np.stack(probs), truth))
    best, best_key = None, None
    for w in _weight_grid(len(members), steps):
        hits, ll, n = 0, 0.0, 0
        for P, truth in per_scene:
            mix = np.tensordot(np.array(w), P, axes=1)
            hits += int((mix.argmax(1) == truth).sum())
            ll += float(np.log(mix[np.arange(len(truth)), truth] + 1e-9).sum())
            n += len(truth)
        key = (hits, ll / max(n, 1))
        if best_key is None or key > best_key:
            best, best_key = w, key
    n_total = sum(len(t) for _, t in per_scene)
    return best, (best_key[0] / n_total if n_total else float("nan"))


class CombinedPlacer(PlaceLearner):
    """A weighted mean of the members' probabilities.

    ``weights=None`` chooses them by leave-one-out on the examples given to ``fit`` (:func:`loo_weights`
    on this one scene); pass weights (e.g. chosen by :func:`loo_weights` over many scenes' examples) to fix
    them.  ``weights_`` holds the ones used.
    """

    _parameter_constraints = {
        "members": [Constraint("a non-empty sequence of member names (prototype, transductive, nearest, forest, "
                               "rule)", lambda v: isinstance(v, (list, tuple)) and len(v) > 0
                               and all(isinstance(m, str) and m in PLACERS and m != "combined" for m in v))],
        "weights": [NONE, Constraint("a sequence of numbers >= 0", lambda v: isinstance(v, (list, tuple)) and all(
            number(0).test(w) for w in v))],
        "params": [NONE, Constraint("a mapping of member name -> parameters", lambda v: isinstance(v, Mapping))],
        "encoder": ENCODER}

    def __init__(self, *, members: Sequence[str] = MEMBERS, weights: Sequence[float] | None = None,
                 params: Mapping | None = None, encoder=None):
        self.members = members
        self.weights = weights
        self.params = params
        self.encoder = encoder

    def fit(self, X, y, *, unlabeled=(), places=None):
        self.check_params()
        X, y = list(X), [str(p) for p in y]
        params = dict(self.params or {})
        if self.weights is None:
            self.weights_, self.loo_accuracy_ = loo_weights([(X, y, unlabeled)], members=self.members,
                                                            encoder=self.encoder, params=params)
        else:
            if len(self.weights) != len(self.members):
                raise InvalidParameterError(f"CombinedPlacer weights {list(self.weights)} must give one weight per "
                                            f"member {list(self.members)}")
            self.weights_ = tuple(float(w) for w in self.weights)
        self.estimators_ = [PLACERS[m](encoder=self.encoder, **params.get(m, {})).fit(X, y, unlabeled=unlabeled)
                            for m in self.members]
        self.classes_ = self.estimators_[0].classes_
        return self

    def predict_proba(self, X):
        """The members' probabilities, mixed by ``weights_`` (columns ``classes_``)."""
        self.check_is_fitted()
        X = list(X)
        return sum(w * e.predict_proba(X) for w, e in zip(self.weights_, self.estimators_) if w)

    def decision_function(self, X):
        """The same as :meth:`predict_proba`."""
        return self.predict_proba(X)

    def describe(self) -> dict[str, str]:
        """The rule member's rules, when it is a member."""
        for m, e in zip(self.members, self.estimators_):
            if m == "rule":
                return e.describe()
        return {}


PLACERS["combined"] = CombinedPlacer
