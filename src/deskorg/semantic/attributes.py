"""What an object's name says about it, and what everyone knows about it when the name is silent.

:func:`stated` reads the attributes a name states, from the words of the shipped lexicon
(``deskorg/data/attributes.tsv``): colour (``blue pen`` -> ``color=blue``, ``tone`` light or dark),
material (``stainless steel fork`` -> ``material=metal``), size (``large bag of flour`` -> ``size=large``),
weight, state (``used pipette tips`` -> ``state=used``; ``muddy jeans`` -> ``state=dirty``), packaging
(``canned tuna`` -> ``packaging=can``) and an owner's possessive (``Tom's soccer cleats`` -> ``owner=tom``).

:func:`known` looks the object up in the shipped world knowledge (``deskorg/data/knowledge.tsv``: size,
weight, where it is kept - frozen, cold, room -, fragility, hazard, how often it is used, usual material)
by the longest tail of its name that the table holds (``stainless steel pot`` -> ``pot``), singular or
plural.  :func:`attributes` joins the two (what the name states wins) with any attributes the object
carries itself (the study's colour, shape, size, weight, rigidity, utility, given in a mapping: they win).

Both tables were written for deskorg from general knowledge; docs/semantic.md says how and under which
licence.  Everything here is pure (no encoder, no I/O beyond reading the package's two tables once).
"""

from __future__ import annotations

import functools
import re
from collections.abc import Mapping, Sequence
from importlib import resources

__all__ = ["KEYS", "KNOWN_KEYS", "STATED_KEYS", "attributes", "describe_key", "knowledge_table", "known", "stated"]

#: keys a name can state (the lexicon's, plus ``owner``)
STATED_KEYS = ("color", "tone", "material", "size", "weight", "state", "packaging", "temperature", "owner")
#: keys of the world-knowledge table
KNOWN_KEYS = ("size", "weight", "temperature", "fragility", "hazard", "frequency", "material")
#: every key, in the order explanations are tried (a tie goes to the earlier key)
KEYS = ("color", "tone", "material", "size", "weight", "owner", "state", "packaging", "temperature",
        "fragility", "hazard", "frequency", "shape", "rigidity", "utility")

_WORDS = {"color": "colour", "tone": "light or dark colour", "material": "material", "size": "size",
          "weight": "weight", "owner": "owner", "state": "state (clean, used, new, spare, broken, ...)",
          "packaging": "packaging", "temperature": "temperature (frozen, cold, room)", "fragility": "fragility",
          "hazard": "hazard", "frequency": "how often it is used", "shape": "shape", "rigidity": "rigidity",
          "utility": "utility"}
#: words before a colour that make it light or dark
_TONE_WORDS = {"light": "light", "pale": "light", "bright": "light", "dark": "dark", "deep": "dark"}
#: lower-case possessives that name an owner (a capitalised one always does: ``Tom's``)
_FAMILY = {"mom", "mum", "mother", "dad", "father", "grandma", "grandpa", "sister", "brother", "husband", "wife",
           "son", "daughter", "baby", "kid", "kids", "guest", "guests", "roommate", "partner", "boss", "my", "his",
           "her", "their", "our", "your", "child", "children", "teacher", "student"}
_TOKEN = re.compile(r"[a-z0-9]+(?:[-'][a-z0-9]+)*'?")
_POSSESSIVE = re.compile(r"\b([A-Za-z]+)(?:'s|')(?=\s)")


def describe_key(key: str) -> str:
    """The attribute ``key`` in words, for an explanation (``"colour"``)."""
    return _WORDS.get(key, key)


def _tokens(text: str) -> list[str]:
    return _TOKEN.findall(text.lower().replace("\u2019", "'"))


@functools.lru_cache(maxsize=1)
def _lexicon() -> tuple[dict[tuple[str, ...], list[tuple[str, str]]], int]:
    """phrase (tuple of words) -> [(key, value)], and the longest phrase's length."""
    text = resources.files("deskorg").joinpath("data/attributes.tsv").read_text(encoding="utf-8")
    table: dict[tuple[str, ...], list[tuple[str, str]]] = {}
    for line in text.splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        key, value, phrases = line.split("\t")
        for phrase in phrases.split("|"):
            table.setdefault(tuple(_tokens(phrase)), []).append((key, value))
    return table, max(len(p) for p in table)


@functools.lru_cache(maxsize=1)
def _knowledge() -> dict[tuple[str, ...], dict[str, str]]:
    text = resources.files("deskorg").joinpath("data/knowledge.tsv").read_text(encoding="utf-8")
    out: dict[tuple[str, ...], dict[str, str]] = {}
    for line in text.splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        name, *values = line.split("\t")
        out.setdefault(tuple(_tokens(name)), {k: v for k, v in zip(KNOWN_KEYS, values) if v != "-"})
    return out


def stated(name: str) -> dict[str, str]:
    """The attributes ``name`` states in words of the lexicon (whole words, the longest phrase first; the
    first phrase of a key wins), plus ``owner`` from a possessive (``Tom's``, ``mom's``, ``kids'``)."""
    table, longest = _lexicon()
    words = []
    for w in _tokens(name):
        # a hyphened word the lexicon lacks is read by its last part, after a tone word before it
        # ("grass-stained" is stained, "light-blue" light blue; "open-toe" and "old-fashioned" say nothing)
        if "-" in w and (w,) not in table:
            *head, last = w.split("-")
            words += [h for h in head if h in _TONE_WORDS] + [last]
        else:
            words.append(w)
    out: dict[str, str] = {}
    i = 0
    while i < len(words):
        for n in range(min(longest, len(words) - i), 0, -1):
            hits = table.get(tuple(words[i:i + n]))
            if hits:
                for key, value in hits:
                    out.setdefault(key, value)
                i += n
                break
        else:
            if words[i] in _TONE_WORDS and i + 1 < len(words):
                nxt = table.get((words[i + 1],), ())
                if any(k == "color" for k, _ in nxt):
                    out.setdefault("tone", _TONE_WORDS[words[i]])
            i += 1
    for m in _POSSESSIVE.finditer(name.replace("\u2019", "'") + " "):
        who = m.group(1)
        if who[0].isupper() or who.lower() in _FAMILY:
            out.setdefault("owner", who.lower())
            break
    return out


def _variants(words: tuple[str, ...]) -> list[tuple[str, ...]]:
    last = words[-1]
    forms = [last]
    if last.endswith("ies"):
        forms.append(last[:-3] + "y")
    if last.endswith("es"):
        forms.append(last[:-2])
    if last.endswith("s"):
        forms.append(last[:-1])
    else:
        forms += [last + "s", last + "es"]
    return [words[:-1] + (f,) for f in forms]


def knowledge_table() -> dict[str, dict[str, str]]:
    """The world-knowledge table: object name -> its known attributes (a copy)."""
    return {" ".join(k): dict(v) for k, v in _knowledge().items()}


def known(name: str) -> dict[str, str]:
    """What the world-knowledge table says of the object ``name`` (empty when it holds no tail of it)."""
    table = _knowledge()
    words = tuple(w for w in _tokens(name) if not w.endswith("'s") and not w.endswith("'") and not w.isdigit())
    for start in range(len(words)):
        for v in _variants(words[start:]) if words[start:] else ():
            if v in table:
                return dict(table[v])
    return {}


def attributes(obj, *, knowledge: bool | Sequence[str] = True) -> dict[str, str]:
    """Every attribute of ``obj`` (a name, or a mapping with a ``name`` and attributes of its own), as strings.

    The object's own attributes win, then what its name states, then (``knowledge``: True, or the keys to
    take from it) the world knowledge.
    ``colour`` is read as the study's ``color``.
    """
    if isinstance(obj, Mapping):
        name = str(obj.get("name", ""))
        given = {("color" if k == "colour" else str(k)): str(v).lower() for k, v in obj.items()
                 if k != "name" and v is not None}
    else:
        name, given = str(obj), {}
    out = {}
    if knowledge:
        out = known(name)
        if knowledge is not True:
            out = {k: v for k, v in out.items() if k in set(knowledge)}
    out.update(stated(name))
    out.update(given)
    return out
