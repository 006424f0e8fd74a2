"""MLN benchmark: deskorg's engine on the study's desk MLN, against pracmln when it can be installed.

`python benchmarks/run.py mln` (or `python benchmarks/bench_mln.py`).  One bundled participant's 30
scenes of 7 objects; for the modality sets U, V and HUV:

* deskorg: desk MLN parsed, grounded and learned on 30 scenes (target HUV < 1 s), inference per
  7-object scene (exact marginals; target < 10 ms), and 5-fold accuracy (raw MAP = per-block argmax,
  and decoded by the joint decoder, as `deskorg train --model mln` organises);
* the forest (ForestOrganizer) on the same data: the in-run baseline that is always available;
* pracmln 1.2.4 in its own virtual environment (installed on first use; the compatibility fixes below
  are applied to the installed copy, nothing is vendored): the same desk MLN and data, its
  discriminative pseudo-likelihood learner (DBPLL_CG, same Gaussian prior) on 24 scenes and its WCSP
  MAP on the other 6; deskorg is run on the same split, and the ratios come from this one run.

Environment: DESKORG_BENCH_PRACMLN = "U,V,HUV" (default) / a subset / "none";
DESKORG_BENCH_PRACMLN_TIMEOUT = seconds per pracmln run (default 900);
DESKORG_PRACMLN_VENV = where pracmln's environment lives (default ~/.cache/deskorg-bench/pracmln-1.2.4).
``--quick``: HUV only, without pracmln.  A missed target prints ``MISSED:`` and exits 1.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from deskorg import load_study
from deskorg.core.domain import QUADRANTS, RELATIONS, Relations
from deskorg.core.metrics import Tally, score_scenes
from deskorg.mln.export import pracmln_constant, pracmln_db_text, pracmln_mln_text
from deskorg.models.forest import ForestOrganizer
from deskorg.models.mln import MLNOrganizer, desk_mln, scene_database

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, quick_args  # noqa: E402

PERSON = "p01"
SETS = ("U", "V", "HUV")
SIGMA = 1.0
TARGET_LEARN_S, TARGET_INFER_MS, TARGET_SPEEDUP = 1.0, 10.0, 300.0
PRACMLN = "pracmln==1.2.4"

# Figures issue 8 reports for pracmln on this kind of machine: shown only when pracmln cannot run here.
REFERENCE = """reference figures from issue 8 (NOT measured in this run):
  pracmln pseudo-likelihood learning, colour+shape desk MLN, 24 scenes: about 95 s
  pracmln on HUV: crashes after about 200 s without a prior ("cannot create mpf from masked"),
                  about 330 s with a Gaussian prior
  pracmln MC-SAT inference: about 50 s per 7-object scene; WCSP MAP: about 0.6 s per scene"""

RUNNER = r'''
import json, sys, time
args = json.loads(sys.argv[1])
from pracmln import MLN, Database
from pracmln.mln.learning.bpll import DBPLL_CG
from pracmln.mln.inference.wcspinfer import WCSPInference
t0 = time.perf_counter()
mln = MLN(grammar="PRACGrammar", logic="FirstOrderLogic", mlnfile=args["mln"])
dbs = Database.load(mln, args["train"])
t1 = time.perf_counter()
learned = mln.learn(dbs, method=DBPLL_CG, qpreds=["quad", "dir"], prior_stdev=args["sigma"],
                    multicore=False, verbose=False)
t2 = time.perf_counter()
print("LEARNED " + json.dumps({"load_s": t1 - t0, "learn_s": t2 - t1, "n_weights": len(learned.formulas)}),
      flush=True)
scenes = []
for db in Database.load(learned, args["test"]):
    t3 = time.perf_counter()
    res = WCSPInference(learned.ground(db), queries=["quad", "dir"]).run()
    scenes.append({"seconds": time.perf_counter() - t3,
                   "true": [str(a) for a, v in res.results.items() if v > 0.5]})
print("INFERRED " + json.dumps(scenes), flush=True)
'''


def _median_time(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def _argmax_relations(p) -> Relations:
    ids = p.ids
    quad = {o: QUADRANTS[int(np.argmax(p.quad[i]))] for i, o in enumerate(ids)}
    rel = {(a, b): RELATIONS[int(np.argmax(p.dir[i, j]))] for i, a in enumerate(ids) for j, b in enumerate(ids)
           if i != j}
    return Relations(quad, rel)


def _folds(n: int, k: int = 5):
    idx = np.arange(n)
    for f in range(k):
        test = idx[f::k]
        yield np.setdiff1d(idx, test), test


def deskorg_figures(scenes, mods: str) -> dict:
    """Learning and inference times and accuracies of the mln organizer on ``scenes``."""
    out = {"learn30_s": _median_time(lambda: MLNOrganizer(modalities=mods, sigma=SIGMA).fit(scenes))}
    model = MLNOrganizer(modalities=mods, sigma=SIGMA).fit(scenes)
    out["method"] = model.method_
    out["n_weights"] = len(model.weights_)
    out["infer_ms"] = 1000 * _median_time(lambda: model.predict_proba(scenes)) / len(scenes)
    raw, dec = Tally(), Tally()
    for tr, te in _folds(len(scenes)):
        m = MLNOrganizer(modalities=mods, sigma=SIGMA).fit([scenes[i] for i in tr])
        test = [scenes[i] for i in te]
        raw = raw + score_scenes(test, [_argmax_relations(p) for p in m.predict_proba(test)])
        dec = dec + score_scenes(test, m.predict(test))
    out["cv_raw"], out["cv_decoded"] = raw.accuracy, dec.accuracy
    # the split pracmln is run on: learn on the first 24, MAP on the last 6
    train, test = scenes[:24], scenes[24:]
    out["learn24_s"] = _median_time(lambda: MLNOrganizer(modalities=mods, sigma=SIGMA).fit(train))
    m = MLNOrganizer(modalities=mods, sigma=SIGMA).fit(train)
    out["split_raw"] = score_scenes(test, [_argmax_relations(p) for p in m.predict_proba(test)]).accuracy
    # the forest on the same folds: the always-available baseline
    f = ForestOrganizer(modalities=mods)
    out["forest_learn30_s"] = _median_time(lambda: ForestOrganizer(modalities=mods).fit(scenes))
    f.fit(scenes)
    out["forest_infer_ms"] = 1000 * _median_time(lambda: f.predict_proba(scenes)) / len(scenes)
    return out


# ------------------------------------------------------------------------------------------- pracmln
def pracmln_python() -> tuple[Path | None, str]:
    """pracmln's interpreter (installing it on first use), or None and why not."""
    root = Path(os.environ.get("DESKORG_PRACMLN_VENV", Path.home() / ".cache" / "deskorg-bench" / "pracmln-1.2.4"))
    py = root / "bin" / "python"
    xdg = root / "xdg"
    if (root / "ready").exists():
        return _link_toulbar2(root, py)
    shim = root / "shim"
    steps = [
        [sys.executable, "-m", "venv", str(root)],
        [str(py), "-m", "pip", "install", "-q", "setuptools", "wheel"],
        # its setup.py uses distutils.command.install without importing it: import it first (sitecustomize)
        [str(py), "-m", "pip", "install", "-q", "--no-build-isolation", PRACMLN],
    ]
    env = dict(os.environ, XDG_DATA_DIRS=str(xdg), PYTHONPATH=str(shim))
    print(f"installing {PRACMLN} into {root} (first run only) ...", flush=True)
    for i, cmd in enumerate(steps):
        if i == 2:
            shim.mkdir(parents=True, exist_ok=True)
            xdg.mkdir(parents=True, exist_ok=True)
            (shim / "sitecustomize.py").write_text("import setuptools, distutils.command.install\n")
        try:
            r = subprocess.run(cmd, env=env if i == 2 else None, capture_output=True, text=True, timeout=1200)
        except subprocess.TimeoutExpired:
            return None, f"`{' '.join(cmd[-2:])}` did not finish in 20 minutes"
        if r.returncode != 0:
            tail = (r.stderr or r.stdout).strip().splitlines()[-1:] or ["?"]
            return None, f"`{' '.join(cmd[2:])}` failed: {tail[0]}"
    # mlnquery.py imports StringVar from tkinter.filedialog, which Python 3.11 no longer re-exports
    where = "import importlib.util as u; print(u.find_spec('pracmln').submodule_search_locations[0])"
    r = subprocess.run([str(py), "-c", where], capture_output=True, text=True)
    if r.returncode != 0:
        return None, "pracmln installed but cannot be located"
    q = Path(r.stdout.strip()) / "mlnquery.py"
    src = q.read_text()
    bad = "from tkinter.filedialog import askopenfilename, asksaveasfilename, StringVar"
    if bad in src:
        q.write_text(src.replace(bad, "from tkinter.filedialog import askopenfilename, asksaveasfilename\n"
                                      "from tkinter import StringVar"))
    r = subprocess.run([str(py), "-c", "import pracmln"], env=dict(os.environ, XDG_DATA_DIRS=str(xdg)),
                       capture_output=True, text=True)
    if r.returncode != 0:
        return None, f"`import pracmln` fails: {(r.stderr.strip().splitlines() or ['?'])[-1]}"
    (root / "ready").write_text("ok\n")
    return _link_toulbar2(root, py)


def _link_toulbar2(root: Path, py: Path) -> tuple[Path | None, str]:
    """pracmln's WCSP MAP runs toulbar2 but only looks for it in its data folder (its PATH lookup is
    broken on Linux): link the system's (Debian: apt-get install toulbar2) there."""
    tb2 = shutil.which("toulbar2")
    if tb2 is None:
        return None, "its WCSP MAP needs the toulbar2 program, which is not installed (apt-get install toulbar2)"
    r = subprocess.run([str(py), "-c", "from pracmln.wcsp import wcsp; print(wcsp.toulbar2_path())"],
                       capture_output=True, text=True, env=dict(os.environ, XDG_DATA_DIRS=str(root / "xdg")))
    rel = r.stdout.strip().splitlines()[-1] if r.returncode == 0 and r.stdout.strip() else ""
    if rel and not os.path.isabs(rel):
        link = root / "xdg" / "pracmln" / rel
        link.parent.mkdir(parents=True, exist_ok=True)
        if not link.exists():
            link.symlink_to(tb2)
    return py, "ready"


def pracmln_figures(py: Path, scenes, mods: str, timeout: float) -> dict:
    """pracmln's learning time on 24 scenes, WCSP MAP time and accuracy on the other 6."""
    desk = desk_mln(mods)
    train, test = scenes[:24], scenes[24:]
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "desk.mln").write_text(pracmln_mln_text(desk))
        # pracmln needs a value for every dir(o, o, ?) block: NONE (deskorg leaves them out)
        (d / "train.db").write_text(pracmln_db_text([scene_database(s, desk, mods, self_relation="NONE")
                                                     for s in train]))
        (d / "test.db").write_text(pracmln_db_text([scene_database(s, desk, mods, truth=False) for s in test]))
        (d / "runner.py").write_text(RUNNER)
        args = json.dumps({"mln": str(d / "desk.mln"), "train": str(d / "train.db"), "test": str(d / "test.db"),
                           "sigma": SIGMA})
        t0 = time.perf_counter()
        try:
            r = subprocess.run([str(py), str(d / "runner.py"), args], capture_output=True, text=True,
                               timeout=timeout, cwd=d,
                               env=dict(os.environ, XDG_DATA_DIRS=str(py.parent.parent / "xdg")))
        except subprocess.TimeoutExpired as e:
            r = subprocess.CompletedProcess(e.cmd, -9, (e.stdout or b"").decode(errors="replace"),
                                            f"did not finish in {timeout:.0f} s")
        wall = time.perf_counter() - t0
    found = {ln.split(" ", 1)[0]: json.loads(ln.split(" ", 1)[1]) for ln in r.stdout.splitlines()
             if ln.startswith(("LEARNED ", "INFERRED "))}
    err = [ln for ln in (r.stderr or "").strip().splitlines() if ln.strip()]
    err = err[-1] if err else "no output"
    if "toulbar2" in err:
        err += " (pracmln's WCSP MAP runs the toulbar2 program: apt-get install toulbar2)"
    if "LEARNED" not in found:
        return {"error": f"learning crashed after {wall:.0f} s: {err}"}
    learned = found["LEARNED"]
    if "INFERRED" not in found:
        return {"learn24_s": learned["learn_s"], "error": f"WCSP inference failed: {err}"}
    res = {"learn_s": learned["learn_s"], "scenes": found["INFERRED"]}
    preds = []
    for s, got in zip(test, res["scenes"]):
        name = {pracmln_constant(o): o for o in s.ids}
        quad = {o: 0 for o in s.ids}  # 0 / "?" never match: a missing answer counts as wrong
        rel = {(a, b): "?" for a in s.ids for b in s.ids if a != b}
        for atom in got["true"]:
            pred, args = atom.rstrip(")").split("(", 1)
            args = [a.strip() for a in args.split(",")]
            if pred == "quad" and args[0] in name:
                quad[name[args[0]]] = int(args[1])
            elif pred == "dir" and args[0] in name and args[1] in name and args[0] != args[1]:
                rel[(name[args[0]], name[args[1]])] = args[2]
        preds.append(Relations(quad, rel))
    return {"learn24_s": res["learn_s"], "infer_ms": 1000 * statistics.median(x["seconds"] for x in res["scenes"]),
            "split_raw": score_scenes(test, preds).accuracy}


def main(argv: list[str]) -> int:
    args = quick_args(argparse.ArgumentParser(description=__doc__.splitlines()[0]),
                      "HUV only, without pracmln").parse_args(argv)
    targets = Targets()
    sets = ("HUV",) if args.quick else SETS
    scenes = [s for s in load_study() if s.person == PERSON]
    assert len(scenes) == 30 and all(s.k == 7 for s in scenes)
    print(f"data: bundled study, participant {PERSON}, {len(scenes)} scenes x 7 objects; prior sigma {SIGMA}")
    wanted = "none" if args.quick else os.environ.get("DESKORG_BENCH_PRACMLN", ",".join(SETS))
    pm_sets = [] if wanted.strip().lower() == "none" else [m.strip().upper() for m in wanted.split(",") if m.strip()]
    timeout = float(os.environ.get("DESKORG_BENCH_PRACMLN_TIMEOUT", "900"))
    py, why = (pracmln_python() if pm_sets else (None, "skipped (DESKORG_BENCH_PRACMLN=none)"))
    if py is None:
        print(f"pracmln: not measured: {why}")
    for mods in sets:
        d = deskorg_figures(scenes, mods)
        print(f"\n[{mods}] deskorg mln ({d['n_weights']} weights, {d['method']})")
        print(f"  parse+ground+learn, 30 scenes : {d['learn30_s'] * 1000:8.1f} ms   "
              f"(forest: {d['forest_learn30_s'] * 1000:.1f} ms, "
              f"ratio mln/forest {d['learn30_s'] / d['forest_learn30_s']:.2f})")
        print(f"  inference per 7-object scene  : {d['infer_ms']:8.2f} ms   "
              f"(forest: {d['forest_infer_ms']:.2f} ms)")
        print(f"  5-fold accuracy               : raw MAP {d['cv_raw']:.3f}, decoded (joint) {d['cv_decoded']:.3f}")
        if mods == "HUV":
            for what, val, target, unit in (("learn", d["learn30_s"], TARGET_LEARN_S, "s"),
                                            ("inference", d["infer_ms"], TARGET_INFER_MS, "ms")):
                targets.check(f"HUV {what} < {target:g} {unit}", val < target, f"{val:.3g} {unit}")
        if py is not None and mods in pm_sets:
            p = pracmln_figures(py, scenes, mods, timeout)
            if "learn24_s" in p:
                print(f"  learn on 24 scenes            : deskorg {d['learn24_s'] * 1000:.1f} ms, pracmln "
                      f"{p['learn24_s']:.1f} s -> {p['learn24_s'] / d['learn24_s']:.0f}x faster"
                      f" (target >= {TARGET_SPEEDUP:g}x)")
                targets.check(f"{mods} learning >= {TARGET_SPEEDUP:g}x faster than pracmln",
                              p["learn24_s"] / d["learn24_s"] >= TARGET_SPEEDUP, f"{p['learn24_s'] / d['learn24_s']:.0f}x")
            if "error" in p:
                print(f"  pracmln 1.2.4 (DBPLL_CG, 24 scenes): {p['error']}")
                continue
            print(f"  MAP per scene                 : deskorg {d['infer_ms']:.2f} ms, pracmln WCSP "
                  f"{p['infer_ms']:.0f} ms -> {p['infer_ms'] / d['infer_ms']:.0f}x faster")
            print(f"  accuracy on the 6 held-out    : deskorg {d['split_raw']:.3f}, pracmln {p['split_raw']:.3f}")
    if py is None:
        print("\n" + REFERENCE)
    return targets.exit_code()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
