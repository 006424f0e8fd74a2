"""deskorg's Markov logic network engine (numpy/scipy) and the study's desk MLN.

* :mod:`.parse`: the .mln/.db text formats (``docs/mln-format.md``);
* :mod:`.ground`: vectorised grounding into independent query blocks;
* :mod:`.learn`: exact conditional log-likelihood (or pseudo-log-likelihood) + Gaussian prior, L-BFGS;
* :mod:`.infer`: exact block marginals, MAP by integer programming, Gibbs sampling;
* :mod:`.desk`: the desk MLN per modality set and the ``mln`` organizer;
* :mod:`.export`: learned MLNs and scene sets as pracmln-readable .mln/.db files.
"""

from .desk import (
    MLNOrganizer,
    desk_mln,
    desk_mln_text,
    organizer_from_mln,
    scene_database,
)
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
from .parse import MLN, Database, MLNParseError, parse_db, parse_mln, read_db, read_mln

__all__ = [
    "MLN", "Compiled", "Database", "GroundNetwork", "LearnResult", "MLNOrganizer", "MLNParseError",
    "by_predicate", "desk_mln", "desk_mln_text", "expanded_mln", "gibbs_marginals", "ground", "learn", "map_state",
    "marginals", "organizer_from_mln", "parse_db", "parse_mln", "pracmln_db_text", "pracmln_mln_text", "read_db",
    "read_mln", "scene_database", "write_pracmln", "write_pracmln_db",
]
