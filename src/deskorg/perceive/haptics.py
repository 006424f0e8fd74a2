"""Haptic annotators: rigidity from stiffness, weight from mass or from people's judgments.

Measurements come from a CSV file (docs/haptics.md), one row per measurement;
an object may have many rows (several pokes, several people's judgments).
Per object:

* **rigidity**: stiffness k = force / displacement (N/mm), measured where a person would grasp
  the object, averaged over its rows.  ``hard`` when k >= the threshold, else ``soft``; the
  threshold is ``rigidity_threshold`` when given, else the median k over the measured objects,
  so that half are soft and half hard as in the study.  Confidence
  0.5 + 0.5 * min(1, |ln(k / threshold)| / ln 2).
* **weight**: from light/heavy judgments when the object has any -- ``heavy`` when more than half
  say heavy, as the study averaged its participants (a tie falls back to the mass, else light);
  confidence is the majority's share.  Otherwise from the mean mass: ``heavy`` when mass >=
  ``mass_threshold`` (default 0.25 kg); confidence 0.5 + 0.5 * min(1, |ln(m / threshold)| / ln 1.5).

Values with confidence below 0.75 join the object's ``low_confidence`` list,
the same convention as the visual annotators.  Merging into scenes matches a
row to an object by id, else by name (case-insensitive).
"""

from __future__ import annotations

import csv
import io
import math
import os
import statistics
from collections import Counter
from dataclasses import dataclass, replace
from typing import Iterable, Mapping

from ..core.domain import DeskObject, Scene
from ..core.reading import control_character, listed, number_text_problem, read_text
from ..core.scenefile import Problem, SceneFileError
from ..errors import InputError
from .confidence import LOW_CONFIDENCE

#: the largest force, displacement, stiffness or mass a row may give (far past any scale; means stay finite)
MAX_VALUE = 1e15
MASS_THRESHOLD = 0.25
#: columns a measurements file may have (any order; at least id or name, and something measured)
COLUMNS = ("scene", "id", "name", "force_n", "displacement_mm", "stiffness_n_per_mm", "mass_kg", "judgment",
           "person", "note")
#: the most columns a measurements header may have (ten are known; a wider file is not one of ours)
MAX_COLUMNS = 100


@dataclass(frozen=True)
class Measurement:
    """One CSV row: which object, and what was measured (``None`` where the cell is empty)."""

    line: int
    scene: str | None
    id: str | None
    name: str | None
    stiffness: float | None = None
    mass: float | None = None
    judgment: str | None = None

    @property
    def key(self) -> tuple[str | None, str]:
        """The object this row is about: (scene, id) or (scene, lower-case name)."""
        return _key(self.scene, self.id, self.name)

    @property
    def label(self) -> str:
        return self.id or repr(self.name)


@dataclass(frozen=True)
class ObjectHaptics:
    """The haptic annotation of one object."""

    rigidity: str | None = None
    weight: str | None = None
    stiffness: float | None = None
    mass: float | None = None
    confidence: Mapping[str, float] = None  # type: ignore[assignment]
    lines: tuple[int, ...] = ()


_EXTRA = "\0extra"  # DictReader's key for cells past the header's columns


def _rows(reader: csv.DictReader, file: str, problems: list[Problem]):
    """(line, row) pairs; a row the csv module cannot read (a cell over its size limit, a stray quote)
    becomes a problem and ends the reading, since the rest of the file cannot be trusted to line up."""
    it = iter(reader)
    while True:
        try:
            raw = next(it)
        except StopIteration:
            return
        except csv.Error as e:
            # line_num counts the lines fully read; the bad one is the next
            problems.append(Problem(file, reader.line_num + 1, f"not a readable CSV row ({e}), expected plain cells"))
            return
        yield reader.line_num, raw


def _key(scene: str | None, oid: str | None, name: str | None) -> tuple[str | None, str]:
    return (scene, oid if oid else "name:" + (name or "").strip().lower())


def _number(v: str, col: str, positive: bool, bad) -> float | None:
    v = v.strip()
    if not v:
        return None
    why = number_text_problem(v)  # float() reads 0_4 as 4.0: a typo for 0.4 must not become ten times the mass
    if why:
        bad(f"{col} {v!r} is not a plain number ({why}), expected digits with a decimal point, e.g. 0.4")
        return None
    try:
        x = float(v)
    except ValueError:
        bad(f"{col} {v!r} is not a number")
        return None
    if not math.isfinite(x) or x < 0 or (positive and x == 0):
        bad(f"{col} {v!r} must be {'positive' if positive else 'zero or more'}")
        return None
    if x > MAX_VALUE:  # means of such values would overflow; no scale measures this much
        bad(f"{col} {v!r} is too large, expected at most {MAX_VALUE:g}")
        return None
    return x


def parse_measurements(text: str, file: str = "<measurements>",
                       scenes: Iterable[Scene] | None = None) -> list[Measurement]:
    """Parse and check a measurements CSV; raise :class:`SceneFileError` listing every problem.

    With ``scenes``, each row's object reference (``scene``, ``id`` or
    ``name``) is checked against them in the same pass -- as
    :func:`merge_haptics` would match it -- so a bad value on one row and an
    unknown id on another are reported together.
    """
    rows, problems, refs = _parse(text, file)
    if scenes is not None:
        problems += _match(list(scenes), refs, file)[1]
    if problems:
        # stable: a line's value problems stay before its reference problem
        raise SceneFileError(sorted(problems, key=lambda p: p.line or 0))
    if not rows:
        raise SceneFileError([Problem(file, None, "no measurements found, expected one row per measurement")])
    return rows


def _parse(text: str, file: str) -> tuple[list[Measurement], list[Problem], dict[tuple[str | None, str], int]]:
    """The valid rows, every problem, and the first line of each object reference (valid row or not)."""
    problems: list[Problem] = []
    reader = csv.DictReader(io.StringIO(text), restkey=_EXTRA)
    try:
        header = [h.strip() for h in (reader.fieldnames or [])]
    except csv.Error as e:
        raise SceneFileError([Problem(file, reader.line_num or 1, f"not a readable CSV header ({e})")]) from None
    if not header:
        raise SceneFileError([Problem(file, None, "empty file, expected a CSV header such as "
                                                  "'id,force_n,displacement_mm,mass_kg'")])
    if len(header) > MAX_COLUMNS:  # every row would be a dict of them: refuse before reading the rows
        raise SceneFileError([Problem(file, 1, f"header has {len(header):,} columns, expected at most {MAX_COLUMNS} "
                                               f"(the known ones: {', '.join(COLUMNS)})")])
    counts = Counter(header)
    dup = sorted(h for h, c in counts.items() if c > 1)
    if dup:
        problems.append(Problem(file, 1, f"column{'s' if len(dup) > 1 else ''} {listed(repr(d) for d in dup)} "
                                         "given twice, expected each column once"))
    unknown = [h for h in header if h not in COLUMNS]
    if unknown:
        problems.append(Problem(file, 1, f"unknown column{'s' if len(unknown) > 1 else ''} "
                                         f"{listed(repr(u) for u in unknown)}; expected {', '.join(COLUMNS)}"))
    if "id" not in header and "name" not in header:
        # every row would repeat "neither id nor name": the header problems say it all
        problems.append(Problem(file, 1, "no 'id' or 'name' column: each row must say which object it measured"))
        raise SceneFileError(problems)
    # an unknown column is ignored while the rows are still checked, so that all problems come in one pass
    reader.fieldnames = header
    rows: list[Measurement] = []
    refs: dict[tuple[str | None, str], int] = {}
    for n, raw in _rows(reader, file, problems):
        if raw.get(_EXTRA):
            problems.append(Problem(file, n, f"row has {len(header) + len(raw[_EXTRA])} cells but the header names "
                                             f"{len(header)} columns, expected one cell per column"))
            continue
        cell = {k: (raw.get(k) or "").strip() for k in COLUMNS}
        if not any(cell.values()):
            continue
        oid, name = cell["id"] or None, cell["name"] or None
        if oid is not None or name is not None:
            refs.setdefault(_key(cell["scene"] or None, oid, name), n)
        n_before = len(problems)

        def bad(msg, _n=n, _o=oid or name):
            problems.append(Problem(file, _n, msg, cell["scene"] or None, _o))

        if oid is None and name is None:
            bad("neither id nor name given: which object was measured?")
        if oid is not None and any(c.isspace() for c in oid):
            # the scene readers refuse such an id (relation keys are "A B"): never write one
            bad(f"id {oid!r} contains whitespace, expected an id without spaces (or put it in the name column)")
        for col, v in (("id", oid), ("name", name), ("scene", cell["scene"])):
            if v and control_character(v):
                bad(f"{col} {v!r} contains the control character {control_character(v)}, expected printable text")
        force = _number(cell["force_n"], "force_n", False, bad)
        disp = _number(cell["displacement_mm"], "displacement_mm", True, bad)
        k = _number(cell["stiffness_n_per_mm"], "stiffness_n_per_mm", True, bad)
        mass = _number(cell["mass_kg"], "mass_kg", True, bad)
        if (force is None) != (disp is None) and len(problems) == n_before:
            missing = "force_n" if force is None else "displacement_mm"
            bad(f"{missing} is missing: force_n and displacement_mm come together")
        if force is not None and disp is not None:
            if k is not None:
                bad("both stiffness_n_per_mm and force_n/displacement_mm given; give one")
            else:
                k = force / disp
                if not k <= MAX_VALUE:
                    bad(f"force_n {cell['force_n']!r} / displacement_mm {cell['displacement_mm']!r} is a stiffness "
                        f"of {k:g} N/mm, expected at most {MAX_VALUE:g}")
                elif k <= 0:
                    bad(f"force_n {cell['force_n']!r} gives a stiffness of 0; expected a positive force")
        judgment = cell["judgment"].lower() or None
        if judgment is not None and judgment not in ("light", "heavy"):
            bad(f"judgment {cell['judgment']!r} is not one of light, heavy")
        if k is None and mass is None and judgment is None and len(problems) == n_before:
            bad("nothing measured: expected force_n and displacement_mm, stiffness_n_per_mm, mass_kg or judgment")
        if len(problems) > n_before:
            continue
        rows.append(Measurement(n, cell["scene"] or None, oid, name, k, mass, judgment))
    return rows, problems, refs


def read_measurements(path: str | os.PathLike, scenes: Iterable[Scene] | None = None) -> list[Measurement]:
    """Read and check a measurements CSV (``"-"`` reads standard input); ``scenes`` as in
    :func:`parse_measurements`."""
    text, name = read_text(path, "a .csv measurements file", SceneFileError)
    return parse_measurements(text, name, scenes)


def _log_conf(value: float, threshold: float, scale: float) -> float:
    ratio = value / threshold
    if not 0 < ratio < math.inf:  # values 1e300 apart: as far from the threshold as confidence goes
        return 1.0
    return round(0.5 + 0.5 * min(1.0, abs(math.log(value / threshold)) / math.log(scale)), 3)


def annotate_haptics(measurements: Iterable[Measurement], rigidity_threshold: float | None = None,
                     mass_threshold: float = MASS_THRESHOLD) -> dict[tuple[str | None, str], ObjectHaptics]:
    """Rigidity and weight per measured object (keyed like :attr:`Measurement.key`); rules in the module doc."""
    if rigidity_threshold is not None and not 0 < rigidity_threshold < math.inf:
        raise InputError(f"rigidity threshold {rigidity_threshold!r} is not a positive stiffness in N/mm")
    if not 0 < mass_threshold < math.inf:
        raise InputError(f"mass threshold {mass_threshold!r} is not a positive mass in kg")
    groups: dict[tuple[str | None, str], list[Measurement]] = {}
    for m in measurements:
        groups.setdefault(m.key, []).append(m)
    stiff = {k: statistics.fmean([m.stiffness for m in ms if m.stiffness is not None])
             for k, ms in groups.items() if any(m.stiffness is not None for m in ms)}
    # The study's split is over distinct objects: the same object measured in two scenes counts once.
    per_object: dict[str, list[float]] = {}
    for (scene, key), k in stiff.items():
        per_object.setdefault(key, []).append(k)
    threshold = rigidity_threshold
    if threshold is None and per_object:
        threshold = statistics.median(statistics.fmean(v) for v in per_object.values())
    out = {}
    for key, ms in groups.items():
        conf: dict[str, float] = {}
        rigidity = weight = None
        k = stiff.get(key)
        if k is not None:
            rigidity = "hard" if k >= threshold else "soft"
            conf["rigidity"] = _log_conf(k, threshold, 2.0)
        masses = [m.mass for m in ms if m.mass is not None]
        mass = statistics.fmean(masses) if masses else None
        votes = [m.judgment for m in ms if m.judgment is not None]
        heavy = sum(v == "heavy" for v in votes)
        if votes and 2 * heavy != len(votes):
            weight = "heavy" if 2 * heavy > len(votes) else "light"
            conf["weight"] = round(max(heavy, len(votes) - heavy) / len(votes), 3)
        elif mass is not None:
            weight = "heavy" if mass >= mass_threshold else "light"
            conf["weight"] = _log_conf(mass, mass_threshold, 1.5)
        elif votes:  # a tie and no mass: light, and say it is a guess
            weight, conf["weight"] = "light", 0.5
        out[key] = ObjectHaptics(rigidity, weight, None if k is None else round(k, 4),
                                 None if mass is None else round(mass, 4), conf, tuple(m.line for m in ms))
    return out


def _apply(obj: DeskObject, h: ObjectHaptics) -> DeskObject:
    extra = dict(obj.extra)
    conf = dict(extra.get("confidence") or {})
    conf.update(h.confidence)
    low = [a for a in (extra.get("low_confidence") or []) if a not in h.confidence]
    low += [a for a, c in h.confidence.items() if c < LOW_CONFIDENCE]
    extra["confidence"], extra["low_confidence"] = conf, low
    if h.stiffness is not None:
        extra["stiffness"] = h.stiffness
    changes = {"extra": extra}
    if h.rigidity is not None:
        changes["rigidity"] = h.rigidity
    if h.weight is not None:
        changes["weight"] = h.weight
    if h.mass is not None:
        changes["mass"] = h.mass
    return replace(obj, **changes)


def merge_haptics(scenes: Iterable[Scene], measurements: list[Measurement], file: str = "<measurements>",
                  *, rigidity_threshold: float | None = None, mass_threshold: float = MASS_THRESHOLD) -> list[Scene]:
    """The scenes with rigidity, weight and mass from ``measurements`` merged in.

    A row with a ``scene`` applies to that scene only; without, to every scene
    holding a matching object (by id, else by name, case-insensitive).  A row
    that matches no object, names an unknown scene, or a name that two objects
    of a scene share, is an error (every such row is listed); unmeasured objects
    keep what they had.
    """
    scenes = list(scenes)
    ann = annotate_haptics(measurements, rigidity_threshold, mass_threshold)
    assign, problems = _match(scenes, {key: h.lines[0] for key, h in ann.items()}, file)
    if problems:
        raise SceneFileError(sorted(problems, key=lambda p: p.line or 0))
    out = []
    for s, refs in zip(scenes, assign):
        got = {oid: ann[key] for key, oid in refs.items()}
        out.append(s.with_objects([_apply(o, got[o.id]) if o.id in got else o for o in s.objects], s.relations))
    return out


def _match(scenes: list[Scene], refs: Mapping[tuple[str | None, str], int], file: str
           ) -> tuple[list[dict[tuple[str | None, str], str]], list[Problem]]:
    """Which object each reference ``(scene, id or "name:"...)`` -> first line names, per scene
    (one ``{ref: object id}`` per scene, in order), and a problem for each reference that names an unknown
    scene, matches no object, or a name two objects of a scene share."""
    by_scene = {s.scene: s for s in scenes}
    problems: list[Problem] = []
    used: set[tuple[str | None, str]] = set()
    assign: list[dict[tuple[str | None, str], str]] = []
    for s in scenes:
        names: dict[str, list[str]] = {}
        for o in s.objects:
            if o.name:
                names.setdefault(o.name.strip().lower(), []).append(o.id)
        ids = set(s.ids)
        here: dict[tuple[str | None, str], str] = {}
        assign.append(here)
        for (sc, key), line in refs.items():
            if sc is not None and sc != s.scene:
                continue
            if key.startswith("name:"):
                match = names.get(key[5:], [])
                if len(match) > 1:
                    problems.append(Problem(file, line, f"name {key[5:]!r} matches objects "
                                            f"{', '.join(match)}; use the id column", s.scene))
                    continue
                oid = match[0] if match else None
            else:
                oid = key if key in ids else None
            if oid is not None:
                here[(sc, key)] = oid
                used.add((sc, key))
    ambiguous = {p.line for p in problems}
    for (sc, key), line in refs.items():
        if (sc, key) in used or line in ambiguous:
            continue
        what = f"name {key[5:]!r}" if key.startswith("name:") else f"id {key!r}"
        if sc is not None and sc not in by_scene:
            msg = f"scene {sc!r} is not in the scene file"
        else:
            where = f"scene {sc}" if sc is not None else "any scene"
            msg = f"{what} matches no object in {where}"
        problems.append(Problem(file, line, msg))
    return assign, problems


def haptics_scene(measurements: list[Measurement], scene_id: str = "haptics",
                  *, rigidity_threshold: float | None = None, mass_threshold: float = MASS_THRESHOLD) -> Scene:
    """A scene of the measured objects alone (unplaced), for use without a photo."""
    ann = annotate_haptics(measurements, rigidity_threshold, mass_threshold)
    first = {}
    for m in measurements:
        first.setdefault(m.key, m)
    objects, taken = [], set()
    for i, (key, h) in enumerate(ann.items(), start=1):
        m = first[key]
        oid = m.id or f"o{i}"
        while oid in taken:
            oid += "'"
        taken.add(oid)
        objects.append(_apply(DeskObject(id=oid, name=m.name), h))
    return Scene(scene=scene_id, objects=tuple(objects))
