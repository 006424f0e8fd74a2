"""Learned MLNs and scene sets as .mln/.db files that pracmln reads, and such files read back.

pracmln (and ProbCog) want constants that start with an upper-case letter or
are integers, so :func:`pracmln_constant` writes ``red`` as ``Red`` and ``o1``
as ``O1``; :func:`desk_organizer_from_mln` maps them back case-insensitively.
The learned MLN is written with every ``+?`` expanded: one weighted formula a
line, which any MLN tool reads.
"""

from __future__ import annotations

import hashlib
import re
from typing import Sequence

import numpy as np

from ..core.files import atomic_write_text
from ..errors import InputError
from .ground import Compiled
from .syntax import (
    MLN,
    And,
    Atom,
    Const,
    Equal,
    Evidence,
    Formula,
    Node,
    Not,
    Or,
    map_terms,
    substitute,
)


def expanded_mln(compiled: Compiled, weights: np.ndarray) -> MLN:
    """``compiled``'s MLN with every ``+?`` expanded and the weights filled in (hard formulas stay hard)."""
    mln = compiled.mln
    out = MLN({t: list(cs) for t, cs in mln.domains.items() if cs}, dict(mln.predicates), [], mln.source)
    for f in range(compiled.n_formulas):
        t, subst = compiled.expansion(f)
        node = substitute(t.formula.node, subst)
        out.formulas.append(Formula(node, None if t.formula.hard else float(weights[f]), t.formula.line))
    return out


def pracmln_constant(c: str) -> str:
    """A constant as pracmln accepts it: integers as they are, otherwise starting upper-case, [A-Za-z0-9_-'].

    A constant that is already such a name, or one but for a lower-case first letter (``red`` -> ``Red``), is
    written as it is; any other (a character pracmln does not take, a leading digit or underscore, a ``--``) is
    written readably with ``--`` and a hash of the whole constant after it (``o.x`` -> ``O_x--3c9a...``), so
    that two constants are never written as one (``o.x`` and ``o_x``, ``o\0x`` and ``o_x``).  Only two
    constants that differ in the case of their first letter (``o1`` and ``O1``) can meet; the writers refuse
    those, naming both.
    """
    if re.fullmatch(r"-?[0-9]+", c):  # ASCII: pracmln reads no other digits
        return c
    if _PLAIN.fullmatch(c) and "--" not in c:
        return c[0].upper() + c[1:]
    s = re.sub(r"[^A-Za-z0-9_\-']", "_", c).replace("--", "-_")
    if not s[:1].isalpha():
        s = "C" + s
    digest = hashlib.sha256(c.encode("utf-8", "surrogatepass")).hexdigest()[:16]
    return s[0].upper() + s[1:] + "--" + digest


_PLAIN = re.compile(r"[A-Za-z][A-Za-z0-9_\-']*")


def _map_consts(node: Node, fn) -> Node:
    """``node`` with every constant's value ``v`` replaced by ``fn(v)``."""
    return map_terms(node, lambda t: Const(fn(t.value)) if isinstance(t, Const) else t)


def _checked_map(values: Sequence[str], what: str) -> dict[str, str]:
    out, back = {}, {}
    for v in values:
        p = pracmln_constant(v)
        if p in back and back[p] != v:
            raise InputError(f"{what}: constants {back[p]!r} and {v!r} would both be written as {p!r} for pracmln")
        out[v], back[p] = p, v
    return out


def pracmln_mln_text(mln: MLN) -> str:
    """``mln`` in pracmln's syntax (constants renamed by :func:`pracmln_constant`)."""
    names = _checked_map([c for cs in mln.domains.values() for c in cs] +
                         [a.value for f in mln.formulas for a in _consts(f.node)], "MLN")
    lines = [f"// written by deskorg for pracmln: {mln.source}", ""]
    lines += [f"{t} = {{{', '.join(names[c] for c in cs)}}}" for t, cs in mln.domains.items() if cs]
    lines += [""] + [p.text() for p in mln.predicates.values()] + [""]
    for f in mln.formulas:
        lines.append(Formula(_map_consts(f.node, names.__getitem__), f.weight).text())
    return "\n".join(lines) + "\n"


def _consts(node: Node):
    if isinstance(node, Atom):
        yield from (a for a in node.args if isinstance(a, Const))
    elif isinstance(node, Equal):
        yield from (a for a in (node.left, node.right) if isinstance(a, Const))
    elif isinstance(node, Not):
        yield from _consts(node.child)
    elif isinstance(node, (And, Or)):
        for c in node.children:
            yield from _consts(c)
    else:
        yield from _consts(node.left)
        yield from _consts(node.right)


def pracmln_db_text(dbs: Sequence[Evidence]) -> str:
    """Databases in pracmln's .db syntax, separated by ``---``."""
    parts = []
    for db in dbs:
        names = _checked_map(list(dict.fromkeys(a for (_, args) in db.atoms for a in args)), db.name)
        parts.append("".join(f"{'' if v else '!'}{p}({', '.join(names[a] for a in args)})\n"
                             for (p, args), v in db.atoms.items()))
    return "---\n".join(parts)


def write_pracmln(mln: MLN, path) -> None:
    """Write ``mln`` as a pracmln .mln file (atomically)."""
    atomic_write_text(path, pracmln_mln_text(mln))


def write_pracmln_db(dbs: Sequence[Evidence], path) -> None:
    """Write databases as a pracmln .db file (atomically)."""
    atomic_write_text(path, pracmln_db_text(dbs))


def canonical_constants(mln: MLN, canonical: dict[str, Sequence[str]]) -> MLN:
    """``mln`` with constants renamed to ``canonical[type]`` values that match them ignoring case
    (how files written for pracmln come back); others are kept."""
    lookup = {v.lower(): v for vs in canonical.values() for v in vs}
    fn = (lambda c: lookup.get(c.lower(), c))
    doms = {t: [fn(c) for c in cs] for t, cs in mln.domains.items()}
    return MLN(doms, dict(mln.predicates), [Formula(_map_consts(f.node, fn), f.weight, f.line) for f in mln.formulas],
               mln.source)


__all__ = ["canonical_constants", "expanded_mln", "pracmln_constant", "pracmln_db_text", "pracmln_mln_text",
           "write_pracmln", "write_pracmln_db"]
