"""The experiment grid's vocabulary: protocols, scorings, the study's noise levels and comparisons, and the
parsers that turn the CLI's strings (``forest,random``, ``V,HV``, ``forest:HV``) into them."""

from __future__ import annotations

from typing import Any, Mapping, Sequence

from ..core.domain import MODALITY_SETS, parse_modalities
from ..errors import InputError

PROTOCOLS: tuple[str, ...] = ("tailored", "generalized", "lopo", "noise")
#: the study's stochasticities
NOISE_LEVELS: tuple[float, ...] = (0.0, 0.05, 0.15, 0.25)
#: the study's default comparisons between modality sets (a -> b), run for every learned model
MODALITY_TESTS: tuple[tuple[str, str], ...] = (("V", "HV"), ("HV", "HUV"), ("U", "HU"))
#: the two scorings of a fold: the decoded scene, or each classifier's argmax on its own (the study's)
SCORINGS: tuple[str, ...] = ("decoded", "independent")
#: the baseline every other model is compared with
BASELINE = "random"
#: a cheap grid for demos and tests: ``run_experiment(scenes, ..., **QUICK)``
QUICK: Mapping[str, Any] = {"modalities": ("V", "HV", "HUV"), "folds": 2, "people": 2}

def parse_model_list(spec: str | Sequence[str]) -> tuple[str, ...]:
    """``"forest,random"`` -> ("forest", "random"), checked against the model registry."""
    names = [s.strip() for s in spec.split(",")] if isinstance(spec, str) else [str(s).strip() for s in spec]
    names = list(dict.fromkeys(n for n in names if n))
    if not names:
        raise InputError("models: expected at least one model name")
    known = registry_names()
    bad = [n for n in names if n not in known]
    if bad:
        raise InputError(f"model {', '.join(map(repr, bad))} is not known; expected one of {', '.join(known)}")
    return tuple(names)


def parse_modality_list(spec: str | Sequence[str]) -> tuple[str, ...]:
    """``"all"`` -> the study's seven sets; ``"V,HV,huv"`` -> ("V", "HV", "HUV") (order kept, duplicates dropped)."""
    if isinstance(spec, str):
        if spec.strip().lower() == "all":
            return MODALITY_SETS
        items = spec.split(",")
    else:
        items = list(spec)
    out = list(dict.fromkeys(parse_modalities(s) for s in items if str(s).strip()))
    if not out:
        raise InputError("modalities: expected 'all' or a comma-separated list such as V,HV,HUV")
    return tuple(out)


def parse_protocols(spec: str | Sequence[str]) -> tuple[str, ...]:
    """``"tailored,generalized"`` -> a tuple of known protocol names."""
    items = spec.split(",") if isinstance(spec, str) else list(spec)
    out = list(dict.fromkeys(s.strip().lower() for s in items if s.strip()))
    bad = [p for p in out if p not in PROTOCOLS]
    if bad or not out:
        raise InputError(f"protocol {', '.join(map(repr, bad)) or repr(spec)} is not known; "
                         f"expected one of {', '.join(PROTOCOLS)}")
    return tuple(out)


def parse_condition(spec: str) -> tuple[str, str]:
    """``"forest:HV"`` -> ("forest", "HV") (a model and a modality set)."""
    model, sep, mods = spec.partition(":")
    if not sep or not model.strip():
        raise InputError(f"condition {spec!r}: expected MODEL:MODALITIES, e.g. forest:HV")
    return model.strip(), parse_modalities(mods)


def registry_names() -> tuple[str, ...]:
    try:
        from ..models import registry as models
    except ImportError as e:  # pragma: no cover - only while the model registry is being built
        raise InputError(f"the model registry (deskorg.models.registry) cannot be imported: {e}") from None
    return tuple(models.MODELS)

