"""Perception on real overhead desk photos: `python benchmarks/run.py perceive-real`.

Reads ``benchmarks/data/real-desks/annotations.json`` (COCO boxes drawn by hand; SOURCES.md says where each
photo comes from and under which licence) and the photos from ``$DESKORG_REAL_DESKS``, else
``../shared/data/real-desks/`` beside the checkout, else ``benchmarks/data/real-desks/photos/``.  Without the
photos it says so and exits 0 (nothing measured, nothing claimed).

Each photo is read twice with ``perceive``'s default detector (NanoDet's boxes fused with the built-in
segmenter where NanoDet's weights are installed, else the segmenter alone; the first line says which;
``--detector builtin`` or ``nanodet`` chooses): with the annotated desk corners (where the desk's corners are
in view) and with the desk found or bounded automatically.  A reported object's box is the
bounding box of its outline drawn back into the photo; it **finds** an annotated object when their boxes'
IoU is at least 0.5 (one-to-one, best IoU first).  A reported object that finds nothing is **false**, unless
at least half of it lies inside an ``ignore`` box (a hand, a remote on a monitor riser); one that lies at
least half inside a ``cable`` box is also counted as a **cable reported**.  Per photo it prints found /
missed / false, the centre error (percent of the annotated box's diagonal), the box-area error, the colour
accuracy where a colour was annotated, the seconds per photo, what was missed and the names the detector gave
(``name=annotated`` for a found object, ``name!`` for a false one); with the detector, how many found objects
it named and how many of those names agree with the annotated ones.  Totals come for the ``train`` photos
(on which thresholds were chosen), the held-out ``test`` photos and all.

Targets (on all photos, automatic desk): >= 80% of annotated objects found, <= 10% of reported objects
false, no cable reported.  Speed and memory: one photo scaled to 12 megapixels is read in a child process
held to one thread (with its annotated corners, scaled): <= 2 s per photo and peak RSS <= 1 GB; decoding the same JPEG alone is the baseline
(ratio).  ``--reencode Q``: each photo is saved again as a JPEG at quality Q before it is read (the same desks
with other compression noise; a stable method's figures barely move).  ``--stability``: only a table of each
photo read five ways (as fetched, saved again at qualities 75, 85 and 95, scaled to 80%), desk found, with the
mean and worst totals: judge a change on all five, not on the exact bytes.  ``--quick``: the train photos only, and the 12 MP timing on a train photo (vigitia_laptop_top, the
desk found).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DATA = HERE / "data" / "real-desks"
sys.path.insert(0, str(HERE))
from targets import Targets, load, quick_args  # noqa: E402

FOUND_MIN, FALSE_MAX = 0.80, 0.10
SECONDS_MAX, RSS_MAX_MB = 2.0, 1024


def photo_dir() -> Path | None:
    for p in (os.environ.get("DESKORG_REAL_DESKS"), HERE.parent.parent / "shared" / "data" / "real-desks",
              DATA / "photos"):
        if p and (Path(p) / "vigitia_desk_top.jpg").is_file():
            return Path(p)
    return None


def iou(a, b) -> float:
    ax0, ay0, ax1, ay1 = a[0], a[1], a[0] + a[2], a[1] + a[3]
    bx0, by0, bx1, by1 = b[0], b[1], b[0] + b[2], b[1] + b[3]
    iw, ih = max(0.0, min(ax1, bx1) - max(ax0, bx0)), max(0.0, min(ay1, by1) - max(ay0, by0))
    inter = iw * ih
    union = a[2] * a[3] + b[2] * b[3] - inter
    return inter / union if union > 0 else 0.0


def inside(a, b) -> float:
    """The share of box ``a`` that lies inside box ``b``."""
    iw = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    return iw * ih / max(a[2] * a[3], 1e-9)


def boxes_of(scene) -> list[tuple[list[float], object]]:
    """Each reported object's box in the photo's pixels (the outline drawn back into the photo)."""
    from deskorg.perceive import desk_view

    view = desk_view(np.asarray(scene.extra["perception"]["corners"], float), scene.desk,
                     scene.extra["perception"]["px_per_m"])
    out = []
    for o in scene.objects:
        pts = view.desk_to_image(o.polygon)
        x0, y0 = pts.min(axis=0)
        x1, y1 = pts.max(axis=0)
        out.append(([float(x0), float(y0), float(x1 - x0), float(y1 - y0)], o))
    return out


def score(reported, truth):
    """found, missed, false and cable counts, and the matched pairs, for one photo."""
    objs = [a for a in truth if "flag" not in a]
    pairs = sorted(((iou(r[0], a["bbox"]), i, j) for i, r in enumerate(reported) for j, a in enumerate(objs)),
                   reverse=True)
    used_r, used_a, matched = set(), set(), []
    for v, i, j in pairs:
        if v < 0.5:
            break
        if i in used_r or j in used_a:
            continue
        used_r.add(i)
        used_a.add(j)
        matched.append((reported[i], objs[j]))
    false = cable = 0
    for i, (box, _) in enumerate(reported):
        if i in used_r:
            continue
        is_false, is_cable = unmatched_verdict(box, truth)
        false += is_false
        cable += is_cable
    return len(used_a), len(objs) - len(used_a), false, cable, matched


def unmatched_verdict(box, truth) -> tuple[bool, bool]:
    """For a reported box that found nothing: (false, a cable): it is false unless at least half of it lies
    inside an ``ignore`` box, and always when at least half lies inside a ``cable`` box."""
    flagged = [a for a in truth if "flag" in a and inside(box, a["bbox"]) >= 0.5]
    is_cable = any(a["flag"] == "cable" for a in flagged)
    return is_cable or not any(a["flag"] == "ignore" for a in flagged), is_cable


#: confidence bins of the calibration tables
BINS = ((0.0, 0.75), (0.75, 0.9), (0.9, 1.01))


def calibration_table(pairs: list[tuple[float, bool]]) -> str:
    """Per confidence bin: how many answers, and the share right (a confidence that means something is
    about as often right as it says)."""
    rows = []
    for lo, hi in BINS:
        sel = [ok for c, ok in pairs if lo <= c < hi]
        share = f"{np.mean(sel):.0%}" if sel else "-"
        rows.append(f"    confidence {lo:.2f}-{min(hi, 1.0):.2f}: {len(sel):3d} answers, {share} right")
    return "\n".join(rows)


#: a detector's desk word that names an annotated category as well (a notebook is a book)
SAME_NAME = {("book", "notebook"), ("book", "paper")}


def reencoded(file: Path, quality: int) -> np.ndarray:
    """The photo as it reads after being saved again as a JPEG at ``quality`` (the same scene, other
    compression noise: how much the figures owe to the bytes)."""
    import cv2

    ok, data = cv2.imencode(".jpg", cv2.imread(str(file)), [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok, file
    return cv2.imdecode(data, cv2.IMREAD_COLOR)


#: the readings of ``--stability``: the fetched bytes, saved again as JPEGs at three qualities, scaled to 80%
READINGS = ("bytes", "q75", "q85", "q95", "s80")


def read_as(file: Path, reading: str) -> tuple[np.ndarray | str, float]:
    """Photo ``file`` as ``reading`` (:data:`READINGS`: ``bytes`` as fetched, ``qN`` saved again as a JPEG at
    quality N, ``sN`` scaled to N%) and the scale its annotated boxes take."""
    import cv2

    if reading == "bytes":
        return str(file), 1.0
    if reading.startswith("q"):
        return reencoded(file, int(reading[1:])), 1.0
    f = int(reading[1:]) / 100
    return cv2.resize(cv2.imread(str(file)), None, fx=f, fy=f, interpolation=cv2.INTER_AREA), f


def _stability_row(args) -> tuple[str, str, tuple[int, int, int, int, int]]:
    """found, missed, false, cable, reported for one (photo, reading), desk found or bounded."""
    path, im, truth, detector, reading = args
    image, f = read_as(path / im["file_name"], reading)
    truth = [{**a, "bbox": [v * f for v in a["bbox"]]} for a in truth]
    scene, _, _ = run_photo(path, im, True, detector, image=image)
    reported = boxes_of(scene) if scene is not None else []
    found, missed, false, cable, _ = score(reported, truth)
    return im["file_name"], reading, (found, missed, false, cable, len(reported))


def stability(path: Path, images: list[dict], ann: dict, detector: str, jobs: int) -> None:
    """Each photo read as each of :data:`READINGS` (desk found or bounded): found / annotated and false per
    photo (``*`` where the readings disagree), the totals per reading, their mean and the worst."""
    from concurrent.futures import ProcessPoolExecutor

    work = [(path, im, [a for a in ann["annotations"] if a["image_id"] == im["id"]], detector, r)
            for im in images for r in READINGS]
    with ProcessPoolExecutor(max(1, jobs)) as pool:
        rows = list(pool.map(_stability_row, work))
    table: dict[str, dict[str, tuple]] = {}
    for name, reading, v in rows:
        table.setdefault(name, {})[reading] = v
    print(f"\n== stability: each photo read {len(READINGS)} ways (desk found or bounded; found / annotated, false) ==")
    print(f"{'photo':<28}" + "".join(f"{r:>10}" for r in READINGS))
    for name, d in table.items():
        cells = [f"{d[r][0]}/{d[r][0] + d[r][1]},{d[r][2]}" for r in READINGS]
        same = len({(d[r][0], d[r][2]) for r in READINGS}) == 1
        print(f"{name:<28}" + "".join(f"{c:>10}" for c in cells) + ("" if same else "  *"))
    split = {im["file_name"]: im["split"] for im in images}
    for label, names in (("train", [f for f in table if split[f] == "train"]),
                         ("test", [f for f in table if split[f] == "test"]), ("all", list(table))):
        if not names or (label == "all" and len(set(split.values())) == 1):
            continue  # no photos of this split, or "all" is the one split read
        tot = {r: np.sum([table[f][r] for f in names], axis=0) for r in READINGS}
        print(f"{label + ' total':<28}" + "".join(f"{f'{t[0]}/{t[0] + t[1]},{t[2]}':>10}" for t in tot.values()))
        found = [t[0] / max(t[0] + t[1], 1) for t in tot.values()]
        false = [t[2] / max(t[4], 1) for t in tot.values()]
        moved = sum(len({(table[f][r][0], table[f][r][2]) for r in READINGS}) > 1 for f in names)
        print(f"  {label}: found " + " ".join(f"{v:.1%}" for v in found) + "; false "
              + " ".join(f"{int(t[2])}/{int(t[4])}" for t in tot.values()))
        print(f"  {label}: found mean {np.mean(found):.1%}, worst {min(found):.1%}; false mean {np.mean(false):.1%}, "
              f"worst {max(false):.1%}; photos whose figures move: {moved} of {len(names)}; cables reported "
              f"{int(sum(t[3] for t in tot.values()))}")


def run_photo(path: Path, im: dict, auto: bool, detector: str = "auto", reencode: int | None = None,
              image: np.ndarray | str | None = None):
    from deskorg.core.domain import Desk
    from deskorg.errors import DeskorgError
    from deskorg.perceive import perceive

    desk = Desk(*im["desk_size_m"])
    corners = None if auto or not im["desk_corners"] else im["desk_corners"]
    photo = path / im["file_name"]
    if image is None:
        image = str(photo) if reencode is None else reencoded(photo, reencode)
    t = time.perf_counter()
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = perceive(image, desk, corners, detector=detector, source=str(photo))
        err = None
    except DeskorgError as e:
        scene, err = None, str(e).splitlines()[0][:100]
    return scene, err, time.perf_counter() - t


def twelve_mp(path: Path, im: dict, detector: str = "auto") -> dict:
    """Seconds and peak RSS of reading photo ``im`` (an ``images`` entry) scaled to 12 MP (its annotated
    corners scaled with it; without corners the desk is found) with ``detector``, the best of two runs (the
    detector's graph loads in the first), in a child process on one thread."""
    code = r"""
import os, sys, time, resource, json, tempfile
import cv2
cv2.setNumThreads(1)
from deskorg.core.domain import Desk
from deskorg.perceive import perceive
src = sys.argv[1]
img = cv2.imread(src)
f = 4000 / img.shape[1]
img = cv2.resize(img, (4000, 3000), interpolation=cv2.INTER_CUBIC)
tmp = os.path.join(tempfile.mkdtemp(), "desk12mp.jpg")
cv2.imwrite(tmp, img, [cv2.IMWRITE_JPEG_QUALITY, 90])
del img
t = time.perf_counter(); cv2.imread(tmp); t_decode = time.perf_counter() - t
import warnings
warnings.simplefilter("ignore")
corners = ";".join(f"{f * float(x):g},{f * float(y):g}" for x, y in (p.split(",") for p in sys.argv[3].split(";"))) \
    if sys.argv[3] else None
desk = Desk(float(sys.argv[4]), float(sys.argv[5]))
runs, cpu = [], []
for _ in range(int(sys.argv[2])):
    t, c = time.perf_counter(), time.process_time()
    s = perceive(tmp, desk, corners, detector=sys.argv[6])
    runs.append(time.perf_counter() - t); cpu.append(time.process_time() - c)
print(json.dumps({"seconds": min(runs), "cpu": min(cpu), "decode": t_decode, "objects": s.k,
                  "detector": s.extra["perception"]["detector"],
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", code, str(path / im["file_name"]), "2", im["desk_corners"] or "",
                          *(str(v) for v in im["desk_size_m"]), detector], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def timing_photo(images: list[dict], quick: bool) -> dict:
    """The photo the 12 MP timing reads: the cluttered home-office desk with its corners (a held-out photo),
    or with ``quick``, which reads the train photos only, a train photo of that desk's wood that the desk
    fills (found automatically): nothing of a held-out photo is read while developing."""
    name = "vigitia_laptop_top.jpg" if quick else "vigitia_desk_top.jpg"
    im = next(im for im in images if im["file_name"] == name)
    assert not quick or im["split"] == "train", name
    return im


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--detector", choices=("auto", "nanodet", "builtin"), default="auto",
                    help="perceive's detector (default auto: NanoDet fused with the segmenter where installed)")
    ap.add_argument("--reencode", type=int, metavar="Q", choices=range(1, 101),
                    help="read each photo saved again as a JPEG at quality Q (1-100) first: a stable method's "
                         "figures barely move")
    ap.add_argument("--stability", action="store_true",
                    help="only the stability pass: each photo read as fetched, saved again at JPEG quality 75, 85 "
                         "and 95, and scaled to 80%%, desk found (with --quick: the train photos)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="processes for --stability (default: cores)")
    n = quick_args(ap, "the train photos only").parse_args()
    path = photo_dir()
    print(f"perceive-real: {load()}")
    from deskorg.perceive.photo import _choose_detector

    used, why = _choose_detector(n.detector)
    print(f"detector: {used}" + (f" ({why})" if why else "")
          + (" (NanoDet's boxes fused with the built-in segmenter)" if used == "nanodet" else ""))
    if n.reencode is not None:
        print(f"each photo saved again as a JPEG at quality {n.reencode} before it is read")
    if path is None:
        print("skipped: the photos are not here (make them with `python benchmarks/fetch_real_desks.py DIR`, "
              "then set DESKORG_REAL_DESKS=DIR; benchmarks/data/real-desks/SOURCES.md); nothing measured")
        return 0
    ann = json.loads((DATA / "annotations.json").read_text())
    cat = {c["id"]: c["name"] for c in ann["categories"]}
    images = [im for im in ann["images"] if not n.quick or im["split"] == "train"]
    if n.stability:
        stability(path, images, ann, n.detector, n.jobs)
        return 0
    targets = Targets()
    for mode, auto in (("annotated corners", False), ("desk found or bounded", True)):
        print(f"\n== {mode} ==")
        print(f"{'photo':<28} {'split':<5} {'found':>5} {'missed':>6} {'false':>5} {'cable':>5} "
              f"{'centre err':>10} {'area err':>9} {'colour':>7} {'s':>6}  note")
        tot = {s: np.zeros(5) for s in ("train", "test")}
        calib: list[tuple[float, bool]] = []
        scores: list[tuple[float, bool]] = []
        names = {s: [0, 0] for s in ("train", "test")}  # found objects named, names agreeing with the annotation
        for im in images:
            truth = [a for a in ann["annotations"] if a["image_id"] == im["id"]]
            scene, err, secs = run_photo(path, im, auto, n.detector, n.reencode)
            reported = boxes_of(scene) if scene is not None else []
            found, missed, false, cable, matched = score(reported, truth)
            cerr = [np.hypot(r[0][0] + r[0][2] / 2 - a["bbox"][0] - a["bbox"][2] / 2,
                             r[0][1] + r[0][3] / 2 - a["bbox"][1] - a["bbox"][3] / 2)
                    / np.hypot(a["bbox"][2], a["bbox"][3]) for r, a in matched]
            aerr = [r[0][2] * r[0][3] / (a["bbox"][2] * a["bbox"][3]) - 1 for r, a in matched]
            col = [(r[1].color == a["color"]) for r, a in matched if "color" in a]
            calib += [(r[1].extra["confidence"].get("color", 0.0), r[1].color == a["color"])
                      for r, a in matched if "color" in a]
            hit = {id(r[1]) for r, _ in matched}
            scores += [(o.extra.get("score", 1.0), id(o) in hit or not unmatched_verdict(b, truth)[0])
                       for b, o in reported]
            tot[im["split"]] += (found, missed, false, cable, len(reported))
            note = err or ", ".join(f"{cat[a['category_id']]}" for a in truth if "flag" not in a
                                    and not any(a is b for _, b in matched))
            given = {id(r[1]): cat[a["category_id"]] for r, a in matched}
            named = [(o.name, given.get(id(o))) for _, o in reported if o.extra.get("label") is not None
                     and not o.name.startswith("object ")]
            names[im["split"]][0] += sum(g is not None for _, g in named)
            names[im["split"]][1] += sum(g is not None and (nm == g or (nm, g) in SAME_NAME) for nm, g in named)
            said = " ".join(f"{nm}={g}" if g else f"{nm}!" for nm, g in named)
            print(f"{im['file_name']:<28} {im['split']:<5} {found:>5} {missed:>6} {false:>5} {cable:>5} "
                  f"{(f'{100 * np.mean(cerr):.1f}%' if cerr else '-'):>10} "
                  f"{(f'{100 * np.median(aerr):+.0f}%' if aerr else '-'):>9} "
                  f"{(f'{sum(col)}/{len(col)}' if col else '-'):>7} {secs:6.2f}  {('missed: ' + note) if note and not err else note}"
                  + (f"{'; ' if note else ''}names: {said}" if said else ""))
        for label, t in (("train", tot["train"]), ("test", tot["test"]), ("all", tot["train"] + tot["test"])):
            f, m, fa, ca, rep = t
            if f + m == 0:
                continue
            nf, nr = (np.add(*names.values()) if label == "all" else names[label])
            print(f"  {label}: found {int(f)}/{int(f + m)} ({f / (f + m):.0%}), false {int(fa)}/{int(rep)} "
                  f"({fa / max(rep, 1):.0%}) of reported, cables reported {int(ca)}"
                  + (f"; {int(nf)} found objects named, {int(nr)} names agree with the annotation"
                     if used == "nanodet" else ""))
        print("  colour confidence calibration (found objects with an annotated colour):")
        print(calibration_table(calib))
        print("  object score calibration (every reported object; right: it found an annotated object or lies "
              "on an ignored one):")
        print(calibration_table(scores))
        if auto:
            f, m, fa, ca, rep = tot["train"] + tot["test"]
            what = "train photos" if n.quick else "all photos"
            targets.check(f">= {FOUND_MIN:.0%} of annotated objects found ({what}, desk found or bounded)",
                          f / (f + m) >= FOUND_MIN, f"{f / (f + m):.1%}")
            targets.check(f"<= {FALSE_MAX:.0%} of reported objects false", fa / max(rep, 1) <= FALSE_MAX,
                          f"{fa / max(rep, 1):.1%} of {int(rep)}")
            targets.check("no cable reported as an object", ca == 0, f"{int(ca)}")
    timed = timing_photo(ann["images"], n.quick)
    r = twelve_mp(path, timed, n.detector)
    print(f"\n12 MP photo (4000 x 3000, {timed['file_name'][:-4]} scaled), one thread, detector {r['detector']}: "
          f"{r['seconds']:.2f} s per photo "
          f"(CPU {r['cpu']:.2f} s; {r['objects']} objects); decoding the JPEG alone (baseline) {r['decode']:.2f} s; ratio "
          f"{r['seconds'] / r['decode']:.1f}; peak RSS {r['rss_mb']:.0f} MB")
    targets.check(f"<= {SECONDS_MAX:g} s per 12-megapixel photo on one core", r["seconds"] <= SECONDS_MAX,
                  f"{r['seconds']:.2f} s")
    targets.check(f"peak RSS <= {RSS_MAX_MB} MB", r["rss_mb"] <= RSS_MAX_MB, f"{r['rss_mb']:.0f} MB")
    return targets.exit_code()


if __name__ == "__main__":
    sys.exit(main())
