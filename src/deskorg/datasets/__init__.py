"""Data sets: the bundled study data and the generators of study-shaped and synthetic scenes.

* loaders (:mod:`.study`): :func:`load_study`, :func:`study_path` and the shape the bundled file was made with;
* generators (:mod:`.simulate`): :func:`simulate_study` (people drawn from a :class:`Population`),
  :func:`simulate_synthetic` (the paper's rule-based data), :func:`corrupt` (annotation noise).

Names load on first use, so ``import deskorg.datasets`` costs nothing until one is used.
"""

from .._deprecated import lazy as _lazy

_SIM, _STUDY = "deskorg.datasets.simulate", "deskorg.datasets.study"
_LAZY = {
    "POPULATIONS": _SIM, "Population": _SIM, "Preference": _SIM, "SYNTHETIC_RULES": _SIM, "corrupt": _SIM,
    "draw_person": _SIM, "get_population": _SIM, "simulate_study": _SIM, "simulate_synthetic": _SIM,
    "STUDY_POPULATION": _STUDY, "STUDY_SEED": _STUDY, "STUDY_SHAPE": _STUDY, "load_study": _STUDY,
    "study_path": _STUDY,
}
__all__ = sorted(_LAZY)
__getattr__, __dir__ = _lazy(__name__, _LAZY, __all__)
