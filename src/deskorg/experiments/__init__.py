"""Experiments: the study's evaluation protocols, their statistics, reports and power analyses.

* :func:`run_experiment` (:mod:`.run`) runs models x modality sets x protocols and returns :class:`Results`;
  :func:`write_results` / :func:`load_results` keep them; :func:`write_report` (:mod:`.report`) draws them;
* :func:`power_analysis` (:mod:`.power`): how many participants a comparison needs;
* :func:`mean_ci`, :func:`welch` (:mod:`.stats`): the intervals and tests the reports print.

Names load on first use (matplotlib only with the report and the power plot).
"""

from .._deprecated import lazy as _lazy

_RUN, _POWER, _STATS = "deskorg.experiments.run", "deskorg.experiments.power", "deskorg.experiments.stats"
_LAZY = {
    "run_experiment": _RUN,
    **{n: "deskorg.experiments.specs" for n in ("PROTOCOLS", "SCORINGS")},
    **{n: "deskorg.experiments.results" for n in ("Results", "load_results", "write_results")},
    **{n: _POWER for n in ("plot_power", "power_analysis", "write_power")},
    **{n: _STATS for n in ("MeanCI", "WelchResult", "mean_ci", "welch")},
    "ProgressUpdate": "deskorg.experiments.progress",
    "write_report": "deskorg.experiments.report",
}
__all__ = sorted(_LAZY)
__getattr__, __dir__ = _lazy(__name__, _LAZY, __all__)
