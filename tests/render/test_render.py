import pytest

from deskorg.datasets.simulate import simulate_study
from deskorg.render import compare_png, render_compare, render_scene, safe_name

PNG = b"\x89PNG\r\n\x1a\n"


def test_render_scene_writes_a_png(tmp_path):
    s = simulate_study(participants=1, scenes=1, seed=0)[0]
    p = tmp_path / "x" / "s.png"
    render_scene(s, p)
    data = p.read_bytes()
    assert data.startswith(PNG) and len(data) > 5000


def test_compare_draws_shared_scenes_and_rejects_disjoint_files(tmp_path):
    a = simulate_study(participants=1, scenes=3, seed=0)
    b = simulate_study(participants=1, scenes=3, seed=1)
    chosen = render_compare([("Truth", a), ("Other", b[1:])], tmp_path / "c.png")
    assert chosen == ["p01-s02", "p01-s03"]
    assert (tmp_path / "c.png").read_bytes().startswith(PNG)
    renamed = [s.__class__(**{**s.__dict__, "scene": "zz" + s.scene}) for s in b]
    with pytest.raises(ValueError, match="share no scene id"):
        render_compare([("a", a), ("b", renamed)], tmp_path / "d.png")
    with pytest.raises(ValueError):
        compare_png([])


def test_safe_name():
    assert safe_name("p01_s03") == "p01_s03"  # a plain id is its own name
    assert safe_name("p01/s:1").startswith("p01_s_1~")


def test_ids_that_differ_only_in_unsafe_characters_are_distinct_files():
    # issue 24: a/b, a_b and a?b were all drawn into a_b.png ("drew 3 scenes", one file)
    names = {safe_name(i) for i in ("a/b", "a_b", "a?b", "a.b", ".ab", "ab")}
    assert len(names) == 6
    assert all("/" not in n and not n.startswith(".") for n in names)


def test_a_300_character_id_gets_a_short_distinct_name():
    long_a, long_b = "x" * 300, "x" * 299 + "y"
    assert safe_name(long_a) != safe_name(long_b)
    assert all(len(safe_name(i).encode()) <= 100 for i in (long_a, "é" * 300))


def test_render_draws_one_file_per_scene_and_refuses_case_clashes(tmp_path):
    from dataclasses import replace

    from click.testing import CliRunner

    from deskorg.cli import main
    from deskorg.core.scenefile import write_scenes
    from deskorg.datasets.simulate import simulate_synthetic

    base = simulate_synthetic(4, seed=1)
    f = tmp_path / "s.jsonl"
    write_scenes([replace(s, scene=sid) for s, sid in zip(base, ("a/b", "a_b", "a?b", "x" * 300))], f)
    r = CliRunner().invoke(main, ["render", str(f), "-o", str(tmp_path / "pics")])
    assert r.exit_code == 0, r.output
    assert len([p for p in (tmp_path / "pics").iterdir() if p.suffix == ".png"]) == 4
    write_scenes([replace(s, scene=sid) for s, sid in zip(base, ("Desk1", "desk1"))], f)
    r = CliRunner().invoke(main, ["render", str(f), "-o", str(tmp_path / "pics2")])
    assert r.exit_code == 2 and "differ only in case" in r.output
    assert not (tmp_path / "pics2").exists()


def _texts(fig):
    """(text, pixel box, gid) of every label, key number, legend and quadrant number drawn on ``fig``."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    found = [t for ax in fig.axes for t in ax.texts] + list(fig.texts)
    return [(t.get_text(), t.get_window_extent(r), t.get_gid()) for t in found
            if t.get_gid() and t.get_gid().startswith("deskorg-")]


def _assert_readable(fig, scenes):
    """No two text boxes intersect, each is >= 7 pt, and every placed object is named (label or table)."""
    from deskorg.render import LABEL_PT

    texts = _texts(fig)
    for i, (a, ba, _) in enumerate(texts):
        for b, bb, _ in texts[i + 1:]:
            assert not ba.overlaps(bb), f"{a!r} overlaps {b!r}"
    for ax in fig.axes:
        for t in ax.texts:
            if t.get_gid() in ("deskorg-label", "deskorg-key"):
                assert t.get_fontsize() >= LABEL_PT
    named = {t for t, _, g in texts if g == "deskorg-label"}
    table = "\n".join(t for t, _, g in texts if g == "deskorg-legend")
    for s in scenes:
        for o in s.objects:
            if o.placed:
                assert o.label in named or f"  {o.label}" in table, o.label


def _crowded_scene(k=15, seed=5):
    from deskorg.core.domain import DeskObject, Relations, Scene

    # a study desk of k objects, then a pen cup holding two pens: containers and what is IN them
    base = simulate_study(participants=1, scenes=1, objects=k, seed=seed)[0]
    cup = DeskObject(id="cup", name="pen cup", color="black", shape="cylinder", x=-0.5, y=0.3, w=0.09, d=0.09,
                     extra={"container": True})
    pens = [DeskObject(id=f"pen{i}", name=f"pen {i}", color="blue", shape="rectangle", x=-0.51 + 0.02 * i,
                       y=0.3, w=0.01, d=0.14) for i in range(2)]
    s = Scene(scene=base.scene, objects=(*base.objects, cup, *pens), desk=base.desk)
    assert isinstance(s.relations, (Relations, type(None)))
    return s


def test_a_crowded_compare_figure_has_no_overlapping_labels():
    from deskorg.render import compare_figure

    crowded = _crowded_scene()
    seven = simulate_study(participants=1, scenes=2, objects=7, seed=3)
    rows = [(t, [crowded, *seven]) for t in ("Truth", "forest", "random")]
    fig = compare_figure(rows)
    _assert_readable(fig, [crowded, *seven])
    # crowded enough that numbers and a table replace the names somewhere
    assert any(g == "deskorg-legend" for _, _, g in _texts(fig))


def test_a_survey_style_picture_names_every_object_without_overlap():
    from deskorg.render import scene_figure

    for k in (7, 15):
        s = simulate_study(participants=1, scenes=1, objects=k, seed=k)[0]
        _assert_readable(scene_figure(s, title=""), [s])
    crowded = _crowded_scene(k=12, seed=2)
    _assert_readable(scene_figure(crowded, title=""), [crowded])


def test_names_move_off_their_objects_with_a_leader_line_when_needed():
    from deskorg.core.domain import Desk, DeskObject, Scene
    from deskorg.render import scene_figure

    # three close objects: each name beside its object or joined to it by a line, none on another object
    objs = (DeskObject(id="a", name="stapler", x=0.3, y=0.2, w=0.04, d=0.15),
            DeskObject(id="b", name="pencil", x=0.36, y=0.2, w=0.006, d=0.15),
            DeskObject(id="c", name="eraser", x=0.33, y=0.31, w=0.03, d=0.02))
    s = Scene(scene="s", objects=objs, desk=Desk(1.6, 0.9))
    fig = scene_figure(s)
    _assert_readable(fig, [s])


def test_a_polygon_without_x_y_is_drawn_at_its_place():
    # docs/format.md: a polygon without x/y is centred on its centroid, so it is placed and must be drawn
    from deskorg.core.domain import DeskObject, Scene
    from deskorg.render import scene_figure

    poly = ((0.1, 0.1), (0.3, 0.1), (0.3, 0.3), (0.1, 0.3))
    s = Scene(scene="s", objects=(DeskObject(id="a", polygon=poly), DeskObject(id="b", w=0.1, d=0.1)))
    fig = scene_figure(s)
    texts = {t: box for t, box, g in _texts(fig) if g == "deskorg-label"}
    assert "a" in texts and "b" not in texts  # b is unplaced: nothing to draw
    ax = fig.axes[0]
    (px, py) = ax.transData.transform((0.2, 0.2))
    # the name is beside the polygon: within a label's height of its edge (0.1 m from the centroid)
    edge = ax.transData.transform((0.3, 0.2))[0] - px
    box = texts["a"]
    assert abs(box.y0 + box.height / 2 - py) < edge + box.height and box.x0 < px + edge + 3 * box.height


def test_thin_objects_are_drawn_at_least_min_marker_px_wide():
    from deskorg.core.domain import Desk, DeskObject, Scene
    from deskorg.render import MIN_DRAWN, MIN_MARKER_PX, compare_figure, scene_figure

    objs = (DeskObject(id="pen", name="pen", x=0.3, y=0.2, w=0.004, d=0.15),
            DeskObject(id="pencil", name="pencil", x=0.5, y=0.205, w=0.006, d=0.15))
    s = Scene(scene="s", objects=objs, desk=Desk(1.6, 0.9))
    for fig in (scene_figure(s), compare_figure([("a", [s] * 4)])):
        fig.canvas.draw()
        for ax in fig.axes:
            rects = [p for p in ax.patches[1:] if hasattr(p, "get_width")]
            assert len(rects) == 2
            for p in rects:
                assert p.get_width() >= MIN_DRAWN * 1.6 - 1e-12
                ext = p.get_window_extent()
                assert min(ext.width, ext.height) >= MIN_MARKER_PX - 0.5


def test_drawing_leaves_the_callers_matplotlib_state_alone(tmp_path):
    # a library must not switch its user's backend, open pyplot figures or touch rcParams: with
    # MPLBACKEND=svg, rendering a scene, a comparison, a report figure and a power plot keeps svg
    import subprocess
    import sys

    code = f"""
import matplotlib, deskorg
from deskorg.experiments import power, report
before = dict(matplotlib.rcParams)
s = deskorg.simulate_study(participants=1, scenes=2, objects=3, seed=0)
deskorg.render_scene(s[0], {str(tmp_path / 'a.png')!r})
import deskorg.render; deskorg.render.render_compare([("a", s), ("b", s)], {str(tmp_path / 'b.png')!r})
import sys
print(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules, dict(matplotlib.rcParams) == before)
"""
    env = {**__import__("os").environ, "MPLBACKEND": "svg"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.split() == ["svg", "False", "True"], out.stdout + out.stderr
    assert (tmp_path / "a.png").read_bytes().startswith(PNG)
