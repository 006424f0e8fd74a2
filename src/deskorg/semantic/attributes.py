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

__all__ = ["KEYS", "KNOWN_KEYS", "STATED_KEYS", "TABLE_KEYS", "TYPICAL_KEYS", "attributes", "describe_key", "head", "knowledge_table", "known", "own_entries",
           "stated"]

#: keys a name can state (the lexicon's, plus ``owner``)
STATED_KEYS = ("color", "tone", "material", "size", "weight", "state", "packaging", "temperature", "owner",
               "fragility", "hazard", "frequency", "formality")
#: keys of the world-knowledge table (the check list's fields)
KNOWN_KEYS = ("size", "weight", "temperature", "fragility", "hazard", "frequency", "material")
#: the table's last two columns: a typical colour (a banana is yellow; only where nearly every one of a kind has
#: it, and only for a name that is the entry itself: ``chocolate milk`` is no white thing) and how formal a
#: garment is (formal or casual)
TYPICAL_KEYS = ("color", "formality")
#: every key the table gives
TABLE_KEYS = KNOWN_KEYS + TYPICAL_KEYS
#: every key, in the order explanations are tried (a tie goes to the earlier key)
KEYS = ("color", "tone", "material", "size", "weight", "owner", "state", "packaging", "temperature",
        "fragility", "hazard", "frequency", "formality", "shape", "rigidity", "utility")

_WORDS = {"color": "colour", "tone": "light or dark colour", "material": "material", "size": "size",
          "weight": "weight", "owner": "owner", "state": "state (clean, used, new, spare, broken, ...)",
          "packaging": "packaging", "temperature": "temperature (frozen, cold, room)", "fragility": "fragility",
          "hazard": "hazard", "frequency": "how often it is used",
          "formality": "how formal it is (formal or casual)", "shape": "shape", "rigidity": "rigidity",
          "utility": "utility"}
#: words before a colour that make it light or dark
_TONE_WORDS = {"light": "light", "pale": "light", "bright": "light", "dark": "dark", "deep": "dark"}
#: lower-case possessives that name an owner (a capitalised one always does: ``Tom's``)
_FAMILY = {"mom", "mum", "mother", "dad", "father", "grandma", "grandpa", "sister", "brother", "husband", "wife",
           "son", "daughter", "baby", "kid", "kids", "guest", "guests", "roommate", "partner", "boss", "my", "his",
           "her", "their", "our", "your", "child", "children", "teacher", "student"}
#: the last words of places that keep things cold or frozen
_COLD_PLACES = {"fridge": "cold", "refrigerator": "cold", "fridges": "cold", "cooler": "cold", "freezer": "frozen",
                "freezers": "frozen"}
_PLAIN = re.compile(r"[a-z0-9]+(?: [a-z0-9]+)*")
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
    return _read_knowledge()[0]


@functools.lru_cache(maxsize=1)
def _read_knowledge() -> tuple[dict[tuple[str, ...], dict[str, str]], frozenset, frozenset]:
    """The table (name -> its known values), the names of food and drink, and of drink (its ``kind`` column)."""
    text = resources.files("deskorg").joinpath("data/knowledge.tsv").read_text(encoding="utf-8")
    out: dict[tuple[str, ...], dict[str, str]] = {}
    edible, drinks = set(), set()
    n = len(KNOWN_KEYS)
    for line in text.splitlines():
        if not line or line[0] == "#":
            continue
        name, *values = line.split("\t")
        # most names are plain lower-case words, which split as the tokeniser would (a cold start reads all)
        key = tuple(name.split()) if _PLAIN.fullmatch(name) else tuple(_tokens(name))
        if key not in out:
            out[key] = {k: v for k, v in zip(KNOWN_KEYS, values) if v != "-"}
            out[key].update({k: v for k, v in zip(TYPICAL_KEYS, values[n + 1:]) if v != "-"})
        kind = values[n] if len(values) > n else "-"
        if kind == "food" or kind == "drink":
            edible.add(key)
            if kind == "drink":
                drinks.add(key)
    return out, frozenset(edible), frozenset(drinks)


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
                # one colour word that ends the name is its noun, not its colour ("sour cream", "Dijon
                # mustard", "orange"); "cherry red" and "blue pen" still state one
                noun = n == 1 and i + 1 == len(words)
                for key, value in hits:
                    if not (noun and key in ("color", "tone")):
                        out.setdefault(key, value)
                i += n
                break
        else:
            if words[i] in _TONE_WORDS and i + 1 < len(words):
                nxt = table.get((words[i + 1],), ())
                if any(k == "color" for k, _ in nxt):
                    out.setdefault("tone", _TONE_WORDS[words[i]])
            i += 1
    # a place that keeps things cold or frozen, said by the name's last word (``mini fridge``, ``chest
    # freezer``); a ``fridge magnet`` or a ``freezer bag`` ends in another noun and says nothing
    if words and words[-1] in _COLD_PLACES:
        out.setdefault("temperature", _COLD_PLACES[words[-1]])
    for m in _POSSESSIVE.finditer(name.replace("\u2019", "'") + " "):
        who = m.group(1)
        if who[0].isupper() or who.lower() in _FAMILY:
            out.setdefault("owner", who.lower())
            break
    return out


def _variants(words: tuple[str, ...]) -> list[tuple[str, ...]]:
    last = words[-1]
    forms = [last]
    if len(last) > 2 and last[-1] == "y" and last[-2] not in "aeiou":
        forms.append(last[:-1] + "ies")  # a strawberry is the table's strawberries
    if last.endswith("ies"):
        forms.append(last[:-3] + "y")
    if last.endswith("es"):
        forms.append(last[:-2])
    if last.endswith("s"):
        forms.append(last[:-1])
    else:
        forms += [last + "s", last + "es"]
    return [words[:-1] + (f,) for f in forms]


def own_entries(name: str) -> frozenset[tuple[str, ...]]:
    """The table keys that would be ``name`` itself, singular or plural (``known(name, exclude=...)`` then
    reads it as a name the table lacks: how the check list measures the reader)."""
    return frozenset(_variants(tuple(_tokens(name))))


def knowledge_table() -> dict[str, dict[str, str]]:
    """The world-knowledge table: object name -> its known attributes (a copy)."""
    return {" ".join(k): dict(v) for k, v in _knowledge().items()}


#: words for what things come in, with what the container changes (a can is metal, a jar glass and breakable):
#: after a food or drink the thing is the food (``pudding cup`` is pudding, ``soup can`` soup, ``tea bag`` tea);
#: the second set holds anything (``shampoo bottle`` is shampoo) while the first holds what it is for (a
#: ``shoe box`` and a ``pencil case`` stay a box and a case)
_METAL, _GLASS = {"material": "metal", "fragility": "sturdy"}, {"material": "glass", "fragility": "fragile"}
_PLASTIC, _PAPER = {"material": "plastic", "fragility": "sturdy"}, {"material": "paper", "fragility": "sturdy"}
_CONTAINERS = {"cup": _PLASTIC, "cups": _PLASTIC, "box": _PAPER, "boxes": _PAPER, "bag": {}, "bags": {},
               "pack": {}, "packs": {}, "container": {}, "bar": {}, "bars": {}, "stick": {}, "sticks": {},
               "cube": {}, "cubes": {}, "slice": {}, "slices": {}, "loaf": {}}
_HOLDS_ANY = {"can": _METAL, "cans": _METAL, "tin": _METAL, "tins": _METAL, "jar": _GLASS, "jars": _GLASS,
              "bottle": {}, "bottles": {}, "tube": {}, "tubes": {}, "tub": _PLASTIC, "carton": _PAPER,
              "cartons": _PAPER, "packet": {}, "packets": {}, "pouch": {}, "sachet": {}, "spray": {}, "jug": {}}
#: containers that hold food but not drink: a ``pudding cup`` is pudding, a ``tea cup`` a cup
_FOOD_ONLY = {"cup", "cups"}
_CONTAINERS.update(_HOLDS_ANY)
#: packaging words before a food (``canned tomatoes``): what they change, as the container after it would
_PACKED = {"canned": "can", "tinned": "tin", "jarred": "jar", "boxed": "box", "bottled": "bottle"}
#: a first word that says what class a name its tail does not reach belongs to (``toy fire truck``)
_CLASS_WORDS = {"toy": ("toy",), "stuffed": ("stuffed", "animal"), "plush": ("stuffed", "animal")}


def _tail(words: tuple[str, ...], exclude=frozenset()) -> tuple[tuple[str, ...], tuple[str, ...]] | None:
    """The longest tail of ``words`` the table holds, singular or plural: (the words before it, its key)."""
    table = _knowledge()
    for start in range(len(words)):
        for v in _variants(words[start:]):
            if v in table and v not in exclude:
                return words[:start], v
    return None


def _joined_tail(word: str, exclude=frozenset()) -> tuple[str, ...] | None:
    """A closed compound's last part the table holds (``grapefruit`` -> fruit, ``bedsheets`` -> sheets):
    at least five letters after at least three (four would read ``cufflinks`` as ink)."""
    table = _knowledge()
    for i in range(3, len(word) - 4):
        for v in _variants((word[i:],)):
            if v in table and v not in exclude:
                return v
    return None


def head(name: str) -> tuple[str, ...]:
    """The table entry whose knowledge ``name`` takes (empty when none): its longest tail the table holds,
    singular or plural (``stainless steel pot`` -> pot); food or drink before a container word the table
    does not hold with it (``pudding cup`` -> pudding, ``Arizona iced tea can`` -> iced tea); the last part
    of a closed compound (``grapefruit`` -> fruit, five letters at least); a class word (``toy fire truck`` -> toy)."""
    return _head(_noun_words(name))[0]


def _noun_words(name: str) -> tuple[str, ...]:
    # a possessive stays (a tail starts after an owner's "Tom's", and "chef's knife" is an entry); a number goes
    return tuple(w for w in _tokens(name) if not w.isdigit())


def _head(words: tuple[str, ...], exclude=frozenset()) -> tuple[tuple[str, ...], dict[str, str]]:
    """(the entry, what the packaging changes) for the noun words ``words``, never one of ``exclude``."""
    _, edible, drinks = _read_knowledge()
    if "of" in words[1:-1]:
        # "jar of honey", "box of tissues": the thing after "of", changed by a food's container
        i = words.index("of")
        entry, change = _head(words[i + 1:], exclude)
        if entry and words[i - 1] in {**_HOLDS_ANY, "box": 1, "boxes": 1} and entry in edible:
            change = dict(_CONTAINERS[words[i - 1]])  # a cup of tea is in no plastic cup
        if entry:
            return entry, change
    change: dict[str, str] = {}
    for w in words[:-1]:
        if w in _PACKED:
            change = dict(_CONTAINERS[_PACKED[w]])
    found = _tail(words, exclude)
    # a container word, alone or as the tail found: what it holds decides if that is food or drink
    if words and words[-1] in _CONTAINERS and (found is None or found[0] == words[:-1]):
        inner = _tail(words[:-1], exclude)
        if words[-1] in _FOOD_ONLY and inner is not None and inner[1] in drinks:
            inner = None
        if inner is not None and (found is None or inner[1] in edible or words[-1] in _HOLDS_ANY):
            return inner[1], (dict(_CONTAINERS[words[-1]]) if inner[1] in edible or words[-1] in _HOLDS_ANY else {})
    if found is not None:
        return found[1], change if found[1] in edible else {}
    if words:
        joined = _joined_tail(words[-1], exclude)
        if joined is not None:
            return joined, {}
        for w in words[:-1]:
            if w in _CLASS_WORDS:
                return _CLASS_WORDS[w], {}
    return (), {}


def known(name: str, *, exclude: frozenset = frozenset()) -> dict[str, str]:
    """What the world-knowledge table says of the object ``name`` (empty when it reaches no entry): the
    entry :func:`head` finds, with what a food's container or packaging word changes (a ``soup can`` is
    metal, a ``jar of honey`` is honey in glass, ``canned tomatoes`` metal and sturdy).  ``exclude``: entries
    (tuples of words) not to use, to measure how the table reaches a name it lacks."""
    words = _noun_words(name)
    entry, change = _head(words, frozenset(exclude))
    if not entry:
        return _family(words, frozenset(exclude)) if words else {}
    out = dict(_knowledge()[entry])
    out.update(change)
    whole = _is_entry(words, entry)
    if "color" in out and (change or not whole):
        # a typical colour is the entry's own: a food in its package, a ``chocolate milk`` or a ``wild rice`` has
        # another (a word the lexicon reads, ``large``, ``frozen``, an owner's, may stand before it)
        del out["color"]
    if "material" in out and "material" not in change and not whole and _material_varies(entry, out["material"],
                                                                                         frozenset(exclude)):
        del out["material"]
    return out


def _is_entry(words: tuple[str, ...], entry: tuple[str, ...]) -> bool:
    """Whether ``words`` are ``entry`` (singular or plural) after words the lexicon reads or an owner's."""
    tail = words[len(words) - len(entry):]
    if len(entry) > len(words) or not (tail == entry or tail in _variants(entry) or entry in _variants(tail)):
        return False
    table = _lexicon()[0]
    return all((w,) in table or w.endswith(("'s", "'")) for w in words[:len(words) - len(entry)])


def _material_varies(entry: tuple[str, ...], value: str, exclude: frozenset) -> bool:
    """Whether the table's compounds of ``entry``'s last word (``flower pot``, ``stock pot``) disagree with its
    material ``value``: fewer than two thirds of those that give one (two at least) share it.  Then a compound the
    table lacks does not take the head's material (a ``flower pot`` is no metal pot)."""
    table = _knowledge()
    members = [k for v in _variants(entry[-1:]) for k in _families().get(v[0], ()) if k not in exclude]
    values = [table[m]["material"] for m in members if "material" in table[m]]
    return len(values) >= 2 and 3 * values.count(value) < 2 * len(values)


@functools.lru_cache(maxsize=1)
def _families() -> dict[str, list[tuple[str, ...]]]:
    """last word -> the entries of two words or more that end in it (``cutter``: box cutter, pizza cutter)."""
    out: dict[str, list[tuple[str, ...]]] = {}
    for key in _knowledge():
        if len(key) > 1:
            out.setdefault(key[-1], []).append(key)
    return out


def _family(words: tuple[str, ...], exclude: frozenset) -> dict[str, str]:
    """For a name whose head the table lacks (``gaming console``): the values that at least two thirds of
    the entries ending in its last word share (``game console``, ``video game console``), two entries at
    least; a field they disagree on is left unknown (``water gun``: glue, nail, heat and nerf guns agree
    on small, not on a hazard)."""
    fam = _families()
    members = [k for v in _variants(words[-1:]) for k in fam.get(v[0], ()) if k not in exclude]
    if len(members) < 2:
        return {}
    table = _knowledge()
    out = {}
    for key in KNOWN_KEYS:
        votes: dict[str, int] = {}
        for m in members:
            v = table[m].get(key)
            if v is not None:
                votes[v] = votes.get(v, 0) + 1
        if votes:
            best = max(sorted(votes), key=votes.__getitem__)
            if 3 * votes[best] >= 2 * len(members):
                out[key] = best
    return out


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
