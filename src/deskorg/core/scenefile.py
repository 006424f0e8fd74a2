"""The scene file format (JSON Lines, one scene per line; see ``docs/format.md``).

Readers check a file whole before returning anything: every problem found is
collected into one :class:`SceneFileError` whose lines each name the file,
line, scene, object and field, what was found and what was expected.
"""

from __future__ import annotations

import difflib
import functools
import json
import math
import os
from typing import Any, Iterable, Mapping

from ..errors import (
    InputTypeError,
    SceneFileError,  # noqa: F401  (re-exported: defined in deskorg.errors)
)
from .domain import DOMAINS, PLACE_KINDS, QUADRANTS, RELATIONS, Desk, DeskObject, Place, Relations, Scene
from .files import atomic_open
from .reading import (
    InputWarning,
    Problem,
    control_character,
    escape_line_breaks,
    load_json,
    read_text,
    split_lines,
    warn,
)

__all__ = ["OBJECT_KEYS", "SCENE_KEYS", "Problem", "SceneFileError", "InputWarning", "parse_scenes", "read_scenes",
           "write_scenes", "dumps_scene", "scene_to_dict", "object_to_dict", "relations_to_dict", "near_miss"]

#: keys the format defines on an object; anything else goes to ``extra``
OBJECT_KEYS = ("id", "name", *DOMAINS, "x", "y", "w", "d", "h", "mass", "polygon", "place")
SCENE_KEYS = ("scene", "person", "desk", "objects", "relations", "places")


#: the most vertices a polygon footprint may have (a traced mask needs a few dozen)
MAX_POLYGON_POINTS = 10_000
#: the most objects a scene may have (random organises up to 1,000; relations grow with the square)
MAX_OBJECTS = 1_000
#: the longest scene line parsed: 1,000 objects with every relation take ~25 MB
MAX_LINE_CHARS = 64 * 1024**2
#: an object whose footprint lies less than this fraction on the desk gets a warning
ON_DESK_FRACTION = 0.5


def near_miss(key: str, known: Iterable[str]) -> str | None:
    """The known key ``key`` is probably a misspelling of (``colour`` -> ``color``), or ``None``."""
    # cached: a file's extra key (``item`` on every object) would otherwise be matched once per object
    return _near_miss(key, tuple(known))


@functools.lru_cache(maxsize=1024)
def _near_miss(key: str, known: tuple[str, ...]) -> str | None:
    aliases = {"colour": "color", "util": "utility", "weigth": "weight", "rigid": "rigidity", "width": "w",
               "depth": "d", "height": "h"}
    if key in aliases and aliases[key] in known:
        return aliases[key]
    m = difflib.get_close_matches(key.lower(), list(known), n=1, cutoff=0.75)
    return m[0] if m else None


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _some(items: list[str], n: int = 5) -> str:
    shown = ", ".join(repr(i) for i in items[:n])
    return shown + (f" and {len(items) - n} more" if len(items) > n else "")


def _polygon_problem(points: tuple[tuple[float, float], ...]) -> str | None:
    """Why a polygon footprint is unusable (self-intersecting, no area), or ``None``."""
    from shapely.geometry import Polygon
    from shapely.validation import explain_validity

    poly = Polygon(points)
    if not poly.convex_hull.area > 0:
        return "it has no area (its points are collinear or repeated)"
    if not poly.is_valid:
        return f"{explain_validity(poly).split('[')[0].strip().lower()} (expected a simple outline)"
    return None


def _fmt(v: Any) -> str:
    return json.dumps(v) if not isinstance(v, str) else repr(v)


class Checker:
    """Collects problems (and warnings) for one file while converting JSON values to domain types;
    shared by the scene and catalogue readers."""

    def __init__(self, file: str):
        self.file = file
        self.problems: list[Problem] = []
        self.warnings: list[Problem] = []

    def add(self, line, message, scene=None, obj=None):
        self.problems.append(Problem(self.file, line, message, scene, obj))

    def note(self, line, message, scene=None, obj=None):
        """A warning: the input is accepted, but this is probably not what was meant."""
        self.warnings.append(Problem(self.file, line, message, scene, obj))

    def object(self, raw: Any, line, scene, index: int, require_id: bool = True) -> DeskObject | None:
        if not isinstance(raw, Mapping):
            self.add(line, f"objects[{index}] is {_fmt(raw)}, expected a JSON object", scene)
            return None
        oid = raw.get("id")
        label = oid if isinstance(oid, str) and oid else f"#{index + 1}"
        n_before = len(self.problems)

        def bad(msg):
            self.add(line, msg, scene, label)

        if isinstance(oid, str) and oid and any(c.isspace() for c in oid):
            # relation keys are "A B": an id with a space would write keys no reader can split
            bad(f"id {oid!r} contains whitespace, expected an id without spaces (relation keys are 'A B')")
        elif isinstance(oid, str) and control_character(oid):
            bad(f"id {oid!r} contains the control character {control_character(oid)}, expected printable text")
        if not isinstance(oid, str) or not oid:
            if require_id:
                bad(f"id {_fmt(oid)} is not a non-empty string" if "id" in raw
                    else "id is missing, expected a non-empty string")
            oid = None
        name = raw.get("name")
        if name is not None and not isinstance(name, str):
            bad(f"name {_fmt(name)} is not a string")
        values: dict[str, Any] = {}
        place = raw.get("place")
        if place is not None:
            if not isinstance(place, str) or not place:
                bad(f"place {_fmt(place)} is not a non-empty string (the name of one of the scene's places)")
            else:
                values["place"] = place
        for attr, domain in DOMAINS.items():
            v = raw.get(attr)
            if v is None:
                continue
            if attr == "utility":
                # _is_number first: int(inf) and int(nan) raise instead of answering
                if not _is_number(v) or v != int(v) or int(v) not in domain:
                    bad(f"utility {_fmt(v)} is not an integer from 1 to 7")
                    continue
                v = int(v)
            elif v not in domain:
                bad(f"{attr} {_fmt(v)} is not one of {', '.join(domain)}")
                continue
            values[attr] = v
        for key in ("x", "y", "w", "d", "h", "mass"):
            v = raw.get(key)
            if v is None:
                continue
            if not _is_number(v):
                bad(f"{key} {_fmt(v)} is not a finite number")
            elif key in ("w", "d", "h", "mass") and v <= 0:
                bad(f"{key} {_fmt(v)} must be positive")
            else:
                values[key] = float(v)
        for a, b in (("x", "y"), ("w", "d")):
            if (raw.get(a) is None) != (raw.get(b) is None):
                missing = a if raw.get(a) is None else b
                bad(f"{missing} is missing: {a} and {b} come together")
        poly = raw.get("polygon")
        polygon = None
        if poly is not None:
            if (not isinstance(poly, list) or len(poly) < 3
                    or not all(isinstance(p, list) and len(p) == 2 and all(_is_number(c) for c in p) for p in poly)):
                bad("polygon is not a list of at least 3 [x, y] number pairs")
            elif len(poly) > MAX_POLYGON_POINTS:
                bad(f"polygon has {len(poly)} points, expected at most {MAX_POLYGON_POINTS}")
            else:
                polygon = tuple((float(p[0]), float(p[1])) for p in poly)
                why = _polygon_problem(polygon)
                if why:
                    bad(f"polygon is invalid: {why}")
        extra = {k: v for k, v in raw.items() if k not in OBJECT_KEYS}
        for k in extra:  # noted before any early return: a near-miss key may explain an error
            guess = near_miss(k, OBJECT_KEYS) if isinstance(k, str) else None
            if guess:
                self.note(line, f"key {k!r} is not a format key, kept as given; did you mean {guess!r}?", scene,
                          label)
        if len(self.problems) > n_before:
            return None
        if "x" in values and "w" not in values and polygon is None:
            bad("placed (has x, y) but has no footprint: expected w and d, or a polygon")
            return None
        return DeskObject(id=oid or "", name=name, polygon=polygon, extra=extra, **values)

    def unique_objects(self, items: list, line, scene, where: str) -> list[DeskObject]:
        """The valid objects of ``items``; bad ones and repeated ids are reported and left out."""
        out: list[DeskObject] = []
        seen: set[str] = set()
        for i, ro in enumerate(items):
            o = self.object(ro, line, scene, i)
            if o is None:
                continue
            if o.id in seen:
                self.add(line, f"id {o.id!r} appears twice {where}, expected unique ids", scene, o.id)
                continue
            seen.add(o.id)
            out.append(o)
        return out

    def scene(self, raw: Any, line: int) -> Scene | None:
        if not isinstance(raw, Mapping):
            self.add(line, f"line is {type(raw).__name__}, expected a JSON object (one scene)")
            return None
        n_before = len(self.problems)
        sid = raw.get("scene")
        if not isinstance(sid, str) or not sid:
            self.add(line, f"scene {_fmt(sid)} is not a non-empty string id" if "scene" in raw
                     else "scene is missing, expected a non-empty string id")
            sid_label = None
        elif control_character(sid):
            self.add(line, f"scene {sid!r} contains the control character {control_character(sid)}, expected "
                           "printable text")
            sid_label = None
        else:
            sid_label = sid
        person = raw.get("person")
        if person is not None and not isinstance(person, str):
            self.add(line, f"person {_fmt(person)} is not a string", sid_label)
        elif person is not None and control_character(person):
            self.add(line, f"person {person!r} contains the control character {control_character(person)}, "
                           "expected printable text", sid_label)
        desk = Desk()
        rd = raw.get("desk")
        if rd is not None:
            if not isinstance(rd, Mapping):
                self.add(line, f"desk {_fmt(rd)} is not an object with width and depth", sid_label)
            else:
                dims = {}
                for key in ("width", "depth"):
                    v = rd.get(key, 1.0)
                    if not _is_number(v) or v <= 0:
                        self.add(line, f"desk.{key} {_fmt(v)} is not a positive number", sid_label)
                    else:
                        dims[key] = float(v)
                if len(dims) == 2:
                    desk = Desk(**dims)
        objs_raw = raw.get("objects")
        objects: list[DeskObject] = []
        if isinstance(objs_raw, list) and len(objs_raw) > MAX_OBJECTS:
            self.add(line, f"objects has {len(objs_raw):,} objects, expected at most {MAX_OBJECTS:,} per scene "
                           "(split the desk into smaller scenes)", sid_label)
        elif not isinstance(objs_raw, list) or not objs_raw:
            self.add(line, "objects is missing, expected a non-empty list of objects" if objs_raw is None
                     else f"objects {_fmt(objs_raw)[:40]} is not a non-empty list of objects", sid_label)
        else:
            for o in self.unique_objects(objs_raw, line, sid_label, "in the scene"):
                if o.placed and not desk.contains(o.x, o.y):
                    self.add(line, f"x, y ({o.x:g}, {o.y:g}) is off the desk, expected |x| <= {desk.width / 2:g} "
                                   f"and |y| <= {desk.depth / 2:g}", sid_label, o.id)
                    continue
                if not self.fits(o, desk, line, sid_label):
                    continue
                objects.append(o)
        places = self.places(raw.get("places"), line, sid_label, desk) if "places" in raw else ()
        if places is not None:
            by_name = {p.name: p for p in places}
            for o in objects:
                if o.place is None:
                    continue
                if o.place not in by_name:
                    known = ", ".join(by_name) or "none: the scene has no places"
                    self.add(line, f"place {o.place!r} is not one of the scene's places ({known})", sid_label, o.id)
                elif by_name[o.place].kind == "off-desk" and o.placed:
                    self.add(line, f"place {o.place!r} is off the desk, so the object has no x, y; found "
                                   f"({o.x:g}, {o.y:g})", sid_label, o.id)
        relations = None
        rr = raw.get("relations")
        # check relations against every id the line names, so that one bad object field is one
        # problem, not one more per relation that mentions the object
        ids = {ro["id"] for ro in objs_raw if isinstance(ro, Mapping) and isinstance(ro.get("id"), str)} \
            if isinstance(objs_raw, list) else set()
        # objects in an off-desk place (a drawer, a shelf) have no position, so no quadrant or relations
        off = {p.name for p in (places or ()) if p.kind == "off-desk"}
        ids -= {o.id for o in objects if o.place in off}
        if rr is not None and ids:
            relations = self.relations(rr, line, sid_label, ids)
        extra = {k: v for k, v in raw.items() if k not in SCENE_KEYS}
        for k in extra:
            guess = near_miss(k, SCENE_KEYS) if isinstance(k, str) else None
            if guess and guess not in raw:
                # "dsk" with no "desk": the value surely meant the desk; reading on a default desk would
                # silently move every object
                self.add(line, f"key {k!r} is not a format key; did you mean {guess!r}? (there is no {guess!r}; "
                               f"expected the format's keys: {', '.join(SCENE_KEYS)})", sid)
            elif guess:
                self.note(line, f"key {k!r} is not a format key, kept as given; did you mean {guess!r}?", sid)
        if len(self.problems) > n_before:
            return None
        return Scene(scene=sid, objects=tuple(objects), desk=desk, person=person, relations=relations,
                     places=tuple(places or ()), extra=extra)

    def places(self, raw: Any, line, sid, desk: Desk) -> tuple[Place, ...] | None:
        """The scene's named places (docs/format.md), every problem reported; ``None`` when any is bad."""
        if not isinstance(raw, list):
            self.add(line, f"places {_fmt(raw)[:40]} is not a list of places ({{\"name\": ..., \"kind\": ...}})", sid)
            return None
        out, ok = [], True
        for i, rp in enumerate(raw):
            where = f"places[{i}]"
            if not isinstance(rp, Mapping):
                self.add(line, f"{where} {_fmt(rp)[:40]} is not an object with a name and a kind", sid)
                ok = False
                continue
            name, kind = rp.get("name"), rp.get("kind", "region")
            if not isinstance(name, str) or not name:
                self.add(line, f"{where}.name {_fmt(name)} is not a non-empty string", sid)
                ok = False
                continue
            if name in {p.name for p in out}:
                self.add(line, f"{where}.name {name!r} appears twice, expected unique place names", sid)
                ok = False
                continue
            if kind not in PLACE_KINDS:
                self.add(line, f"{where} {name!r}: kind {_fmt(kind)} is not one of {', '.join(PLACE_KINDS)}", sid)
                ok = False
                continue
            unknown = sorted(set(rp) - {"name", "kind", "footprint"})
            if unknown:
                self.add(line, f"{where} {name!r}: key {unknown[0]!r} is not a place key (name, kind, footprint)",
                         sid)
                ok = False
                continue
            fp = rp.get("footprint")
            if fp is None:
                out.append(Place(name, kind))
                continue
            if kind == "off-desk":
                self.add(line, f"{where} {name!r}: an off-desk place has no footprint on the desk", sid)
                ok = False
                continue
            if not isinstance(fp, Mapping) or set(fp) != {"x", "y", "w", "d"} or \
                    not all(_is_number(fp[k]) for k in "xywd") or fp["w"] <= 0 or fp["d"] <= 0:
                self.add(line, f"{where} {name!r}: footprint {_fmt(fp)[:60]} is not {{\"x\", \"y\", \"w\", \"d\"}} "
                               f"numbers with w, d > 0", sid)
                ok = False
                continue
            p = Place(name, kind, float(fp["x"]), float(fp["y"]), float(fp["w"]), float(fp["d"]))
            if not desk.contains(p.x, p.y):
                self.add(line, f"{where} {name!r}: footprint centre ({p.x:g}, {p.y:g}) is off the desk", sid)
                ok = False
                continue
            out.append(p)
        return tuple(out) if ok else None

    def fits(self, o: DeskObject, desk: Desk, line, sid) -> bool:
        """Whether ``o``'s footprint can lie on ``desk`` (an error when not); warns when a placed
        footprint lies mostly off the desk (the study's objects lie on it)."""
        if o.polygon is not None:
            xs, ys = [p[0] for p in o.polygon], [p[1] for p in o.polygon]
            w, d = max(xs) - min(xs), max(ys) - min(ys)
        elif o.w is not None and o.d is not None:
            w, d = o.w, o.d
        else:
            return True
        big, small = max(w, d), min(w, d)
        if big > max(desk.width, desk.depth) + 1e-9 or small > min(desk.width, desk.depth) + 1e-9:
            self.add(line, f"footprint {w:g} x {d:g} does not fit the desk ({desk.width:g} x {desk.depth:g}), "
                           "expected an object smaller than the desk", sid, o.id)
            return False
        if o.placed or o.polygon is not None:
            from .geometry import area, bounds

            x0, y0, x1, y1 = bounds(o)
            ox = max(0.0, min(x1, desk.width / 2) - max(x0, -desk.width / 2))
            oy = max(0.0, min(y1, desk.depth / 2) - max(y0, -desk.depth / 2))
            a = area(o)
            # the box overlap bounds the polygon's: exact for boxes, a safe underestimate of "off" otherwise
            if a > 0 and ox * oy < (ON_DESK_FRACTION - 1e-9) * (x1 - x0) * (y1 - y0):
                self.note(line, f"footprint lies mostly off the desk ({100 * (1 - ox * oy / ((x1 - x0) * (y1 - y0))):.0f}%"
                                " outside); the study's objects lie on the desk", sid, o.id)
        return True

    def relations(self, rr: Any, line, sid, ids: set[str]) -> Relations | None:
        if not isinstance(rr, Mapping) or not isinstance(rr.get("quad", {}), Mapping) \
                or not isinstance(rr.get("dir", {}), Mapping):
            self.add(line, "relations is not an object with 'quad' and 'dir' objects", sid)
            return None
        quad: dict[str, int] = {}
        for oid, q in rr.get("quad", {}).items():
            if oid not in ids:
                self.add(line, f"relations.quad names unknown object {oid!r}", sid)
            elif isinstance(q, bool) or q not in QUADRANTS:
                self.add(line, f"relations.quad {_fmt(q)} is not one of 1, 2, 3, 4", sid, oid)
            else:
                quad[oid] = int(q)
        rel: dict[tuple[str, str], str] = {}
        for key, r in rr.get("dir", {}).items():
            parts = key.split(" ") if isinstance(key, str) else []
            if len(parts) != 2 or parts[0] not in ids or parts[1] not in ids or parts[0] == parts[1]:
                self.add(line, f"relations.dir key {key!r} is not 'A B' with two distinct object ids of the scene", sid)
            elif r not in RELATIONS:
                self.add(line, f"relations.dir[{key!r}] {_fmt(r)} is not one of {', '.join(RELATIONS)}", sid)
            else:
                rel[(parts[0], parts[1])] = r
        # a partial annotation would train or score on the pairs it happens to have
        missing = sorted(ids - set(rr.get("quad", {})))
        if missing:
            self.add(line, f"relations.quad has no entry for {_some(missing)}, expected every object's quadrant",
                     sid)
        n_pairs = len(ids) * (len(ids) - 1)
        if len(rel) < n_pairs and not any(p.message.startswith("relations.dir") for p in self.problems):
            absent = [f"{a} {b}" for a in sorted(ids) for b in sorted(ids) if a != b and (a, b) not in rel]
            self.add(line, f"relations.dir has no entry for {_some(absent)} ({len(absent)} of {n_pairs} pairs "
                           "missing), expected every ordered pair; run deskorg annotate to recompute them", sid)
        return Relations(quad=quad, dir=rel)


def parse_scenes(lines: Iterable[str], file: str = "<input>") -> list[Scene]:
    """Parse and validate scene lines; raise :class:`SceneFileError` listing every problem."""
    chk = Checker(file)
    scenes: list[Scene] = []
    seen: dict[str, int] = {}
    for n, text in enumerate(lines, start=1):
        if not text.strip():
            continue
        if n == 1:
            text = text.removeprefix("\ufeff")  # Excel and Windows editors start files with a BOM
        if len(text) > MAX_LINE_CHARS:  # refused before parsing: a 140 MB line would take minutes downstream
            chk.add(n, f"line is {len(text):,} characters long, expected a scene of at most {MAX_LINE_CHARS:,} "
                       f"(at most {MAX_OBJECTS:,} objects)")
            continue
        try:
            raw = load_json(text, file, SceneFileError, line=n)
        except SceneFileError as e:
            chk.problems.extend(e.problems)
            continue
        s = chk.scene(raw, n)
        if s is None:
            continue
        if s.scene in seen:
            chk.add(n, f"scene id {s.scene!r} already used on line {seen[s.scene]}, expected unique scene ids", s.scene)
            continue
        seen[s.scene] = n
        scenes.append(s)
    warn(chk.warnings)  # shown even when the file also has errors: they may explain them
    if chk.problems:
        raise SceneFileError(chk.problems)
    if not scenes:
        raise SceneFileError([Problem(file, None, "no scenes found, expected one JSON scene per line")])
    return scenes


def read_scenes(path: str | os.PathLike) -> list[Scene]:
    """Read and validate a scene file (``"-"`` reads standard input)."""
    text, name = read_text(path, "a .jsonl scene file", SceneFileError)
    return parse_scenes(split_lines(text), name)


def object_to_dict(o: DeskObject) -> dict[str, Any]:
    """An object as its JSON mapping (``None`` fields omitted, extras kept)."""
    out: dict[str, Any] = {"id": o.id}
    if o.name is not None:
        out["name"] = o.name
    for key in OBJECT_KEYS[2:]:
        v = getattr(o, key)
        if v is None:
            continue
        out[key] = [list(p) for p in v] if key == "polygon" else v
    for k, v in o.extra.items():
        out.setdefault(k, v)
    return out


def place_to_dict(p: Place) -> dict[str, Any]:
    """A named place as its JSON mapping."""
    out: dict[str, Any] = {"name": p.name, "kind": p.kind}
    if p.has_footprint:
        out["footprint"] = {"x": p.x, "y": p.y, "w": p.w, "d": p.d}
    return out


def relations_to_dict(r: Relations) -> dict[str, Any]:
    return {"quad": dict(r.quad), "dir": {f"{a} {b}": v for (a, b), v in r.dir.items()}}


def scene_to_dict(s: Scene) -> dict[str, Any]:
    """A scene as its JSON mapping, in the documented key order."""
    out: dict[str, Any] = {"scene": s.scene}
    if s.person is not None:
        out["person"] = s.person
    out["desk"] = {"width": s.desk.width, "depth": s.desk.depth}
    out["objects"] = [object_to_dict(o) for o in s.objects]
    if s.relations is not None:
        out["relations"] = relations_to_dict(s.relations)
    if s.places:
        out["places"] = [place_to_dict(p) for p in s.places]
    for k, v in s.extra.items():
        out.setdefault(k, v)
    return out


def dumps_scene(s: Scene) -> str:
    """One scene as one JSON line (no trailing newline), with every character some tool takes for a line
    break (U+0085, U+2028, U+2029) escaped, so that the line stays one line wherever it is read."""
    return escape_line_breaks(json.dumps(scene_to_dict(s), ensure_ascii=False, separators=(", ", ": ")))


def write_scenes(scenes: Iterable[Scene], path: str | os.PathLike) -> int:
    """Write scenes atomically (``"-"`` writes standard output); returns how many were written.

    The data first, then where it goes, as in ``save_model(model, path)`` and
    ``write_report(results, outdir)``.  The old order ``write_scenes(path, scenes)``
    still works until deskorg 0.3.0, with a ``DeprecationWarning``.
    """
    if isinstance(scenes, (str, bytes, os.PathLike)) and not isinstance(path, (str, bytes, os.PathLike)):
        import warnings

        from .._deprecated import REMOVED_IN

        warnings.warn("write_scenes(path, scenes) is deprecated: call write_scenes(scenes, path), the order of "
                      f"save_model(model, path); the old order goes in deskorg {REMOVED_IN}", DeprecationWarning,
                      stacklevel=2)
        scenes, path = path, scenes
    if isinstance(path, Scene) or not isinstance(path, (str, bytes, os.PathLike)):
        raise InputTypeError(f"write_scenes(scenes, path): path is a {type(path).__name__}, expected a file name or '-'")
    n = 0
    with atomic_open(path, "w") as fh:
        for s in scenes:
            fh.write(dumps_scene(s) + "\n")
            n += 1
    return n
