"""deskorg's Markov logic network engine (numpy/scipy); it depends on :mod:`deskorg.core` alone.

* :mod:`.parse`: the .mln/.db text formats (``docs/mln-format.md``);
* :mod:`.ground`: vectorised grounding into independent query blocks;
* :mod:`.learn`: exact conditional log-likelihood (or pseudo-log-likelihood) + Gaussian prior, L-BFGS;
* :mod:`.infer`: exact block marginals, MAP by integer programming, Gibbs sampling;
* :mod:`.export`: learned MLNs and scene sets as pracmln-readable .mln/.db files.

The study's desk MLN and the ``mln`` organizer built on this engine live in
:mod:`deskorg.models.mln`.
"""

from .._deprecated import moved as _moved
from .export import (
    expanded_mln,
    pracmln_db_text,
    pracmln_mln_text,
    write_pracmln,
    write_pracmln_db,
)
from .ground import Compiled, GroundNetwork, ground
from .infer import by_predicate, gibbs_marginals, map_state, marginals
from .learn import LearnResult, learn
from .parse import MLN, MLNParseError, parse_db, parse_mln, read_db, read_mln
from .syntax import Evidence

__all__ = [
    "MLN", "Compiled", "Evidence", "GroundNetwork", "LearnResult", "MLNParseError",
    "by_predicate", "expanded_mln", "gibbs_marginals", "ground", "learn", "map_state",
    "marginals", "parse_db", "parse_mln", "pracmln_db_text", "pracmln_mln_text", "read_db",
    "read_mln", "write_pracmln", "write_pracmln_db",
]

# moved to deskorg.models.mln; importable from here, with a DeprecationWarning, for one release
_old = _moved(__name__, {n: "deskorg.models.mln" for n in ("MLNOrganizer", "desk_mln", "desk_mln_text",
                                                            "organizer_from_mln", "scene_database")})


def __getattr__(name: str):
    if name == "Database":  # renamed: beside deskorg.web.db.Database the old name misled
        import warnings

        from .._deprecated import REMOVED_IN

        warnings.warn(f"deskorg.mln.Database is now deskorg.mln.Evidence; the old name goes in deskorg {REMOVED_IN}",
                      DeprecationWarning, stacklevel=2)
        return Evidence
    return _old(name)
