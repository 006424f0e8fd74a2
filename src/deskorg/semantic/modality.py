"""The semantic modality ``S`` for the desk models: each object's name embedding, reduced by PCA.

A desk model that uses ``S`` fits a :class:`SemanticReducer` on the names of its training objects (their
MiniLM embeddings, averaged over :data:`~deskorg.semantic.places.TEMPLATES`, centred on the training mean,
projected on the first ``n_components`` principal directions) and adds those numbers to each object's
features.  The reducer's state (which encoder, the weights' SHA-256, the mean and the directions) goes into
the model file, so a loaded model embeds new names exactly as it was trained to, and refuses other weights.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from deskorg.errors import InputError

__all__ = ["SemanticReducer"]


class SemanticReducer:
    """Names -> ``n_components`` numbers: PCA of their MiniLM embeddings, fitted on training names."""

    def __init__(self, n_components: int = 8, *, encoder=None):
        self.n_components = n_components
        self.encoder = encoder

    def _encoder(self):
        if self.encoder is None:
            from .encoder import get_encoder

            # a loaded model embeds with the encoder that fitted it (its file names it); a new one with the
            # chosen one ($DESKORG_ENCODER, else the default)
            self.encoder = get_encoder(name=getattr(self, "encoder_name_", None))
        return self.encoder

    def _embed(self, names: Sequence[str]) -> np.ndarray:
        from .places import embed_names

        return embed_names(list(names), encoder=self._encoder(), templates=self.templates_)

    def fit(self, names: Sequence[str]) -> SemanticReducer:
        """Fit on the training objects' names (repeats count as often as they occur)."""
        from .places import TEMPLATES

        names = list(names)
        if not names:
            raise InputError("the S modality needs at least one named object to learn from")
        self.templates_ = tuple(TEMPLATES)
        enc = self._encoder()
        self.encoder_name_, self.weights_sha256_ = enc.name, enc.weights_hash
        S = self._embed(names).astype(np.float64)
        self.mean_ = S.mean(0)
        _, _, vt = np.linalg.svd(S - self.mean_, full_matrices=False)
        k = max(1, min(self.n_components, len(names) - 1 if len(names) > 1 else 1))
        # the directions' signs are fixed (largest component positive) so a refit gives the same features
        vt = vt[:k] * np.sign(vt[:k][np.arange(k), np.abs(vt[:k]).argmax(1)])[:, None]
        self.components_ = vt.astype(np.float32)
        # the training names at each end of each direction, so `explain` can say what a direction means
        unique = list(dict.fromkeys(names))
        proj = (self._embed(unique) - self.mean_) @ vt.T
        self.ends_ = [[[unique[i] for i in np.argsort(proj[:, c])[:2]],
                       [unique[i] for i in np.argsort(-proj[:, c])[:2]]] for c in range(k)]
        if self.components_.shape[0] < self.n_components:  # fewer names than components: pad with zeros
            pad = np.zeros((self.n_components - self.components_.shape[0], S.shape[1]), dtype=np.float32)
            self.components_ = np.vstack([self.components_, pad])
        return self

    def transform(self, names: Sequence[str]) -> np.ndarray:
        """The (n, n_components) S features of ``names``."""
        enc = self._encoder()
        if enc.weights_hash != self.weights_sha256_:
            raise InputError(f"the S modality was trained with {self.encoder_name_} weights "
                             f"{self.weights_sha256_[:16]}..., but the installed ones are "
                             f"{enc.weights_hash[:16]}...: install the same weights or retrain")
        S = self._embed(names)
        return ((S - self.mean_) @ self.components_.T).astype(np.float32)

    def feature_names(self) -> list[str]:
        return [f"S{i + 1}" for i in range(self.n_components)]

    def describe(self, i: int) -> str:
        """What the ``i``-th direction (0-based) separates, in training names: ``from 'mug' to 'pen'``."""
        ends = getattr(self, "ends_", None) or []
        if i >= len(ends):
            return "an unused direction"
        low, high = ends[i]
        return f"from {' / '.join(low)} to {' / '.join(high)}"

    def to_state(self, prefix: str = "semantic") -> tuple[dict, dict[str, np.ndarray]]:
        """JSON-able state and arrays for a model file."""
        state = {"encoder": self.encoder_name_, "weights_sha256": self.weights_sha256_,
                 "templates": list(self.templates_), "n_components": self.n_components,
                 "ends": getattr(self, "ends_", [])}
        return state, {f"{prefix}_mean": self.mean_.astype(np.float32), f"{prefix}_components": self.components_}

    @classmethod
    def from_state(cls, state: dict, arrays: dict[str, np.ndarray], prefix: str = "semantic",
                   encoder=None) -> SemanticReducer:
        """The reducer a model file describes (the weights are checked when it is first used)."""
        r = cls(int(state["n_components"]), encoder=encoder)
        r.templates_ = tuple(state["templates"])
        r.encoder_name_, r.weights_sha256_ = str(state["encoder"]), str(state["weights_sha256"])
        ends = state.get("ends", [])
        r.ends_ = [[[str(n) for n in low], [str(n) for n in high]] for low, high in ends]
        r.mean_ = np.asarray(arrays[f"{prefix}_mean"], dtype=np.float64)
        r.components_ = np.asarray(arrays[f"{prefix}_components"], dtype=np.float32)
        return r
