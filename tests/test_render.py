import pytest

from deskorg.render import compare_png, render_compare, render_scene, safe_name
from deskorg.simulate import simulate_study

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
    from deskorg.simulate import simulate_synthetic

    base = simulate_synthetic(4, seed=1)
    f = tmp_path / "s.jsonl"
    write_scenes(f, [replace(s, scene=sid) for s, sid in zip(base, ("a/b", "a_b", "a?b", "x" * 300))])
    r = CliRunner().invoke(main, ["render", str(f), "-o", str(tmp_path / "pics")])
    assert r.exit_code == 0, r.output
    assert len([p for p in (tmp_path / "pics").iterdir() if p.suffix == ".png"]) == 4
    write_scenes(f, [replace(s, scene=sid) for s, sid in zip(base, ("Desk1", "desk1"))])
    r = CliRunner().invoke(main, ["render", str(f), "-o", str(tmp_path / "pics2")])
    assert r.exit_code == 2 and "differ only in case" in r.output
    assert not (tmp_path / "pics2").exists()


def test_a_polygon_without_x_y_is_drawn_at_its_place():
    # docs/format.md: a polygon without x/y is centred on its centroid, so it is placed and must be drawn
    import matplotlib.pyplot as plt

    from deskorg.core.domain import DeskObject, Scene
    from deskorg.render import draw_scene

    poly = ((0.1, 0.1), (0.3, 0.1), (0.3, 0.3), (0.1, 0.3))
    s = Scene(scene="s", objects=(DeskObject(id="a", polygon=poly), DeskObject(id="b", w=0.1, d=0.1)))
    fig, ax = plt.subplots()
    draw_scene(ax, s)
    labels = {t.get_text(): t.get_position() for t in ax.texts}
    plt.close(fig)
    assert "a" in labels and labels["a"] == pytest.approx((0.2, 0.2))
    assert "b" not in labels  # unplaced: nothing to draw


def test_labels_of_objects_in_a_container_do_not_hide_each_other():
    import matplotlib.pyplot as plt

    from deskorg.core.domain import DeskObject, Scene
    from deskorg.render import draw_scene

    cup = DeskObject(id="cup", x=0.2, y=-0.2, w=0.09, d=0.09)
    pens = [DeskObject(id=f"pen{i}", x=0.2 + 0.02 * i, y=-0.2, w=0.01, d=0.01) for i in range(2)]
    fig, ax = plt.subplots()
    draw_scene(ax, Scene(scene="s", objects=(cup, *pens)))
    pos = [t.get_position() for t in ax.texts if t.get_text() in ("cup", "pen0", "pen1")]
    plt.close(fig)
    assert len(pos) == 3
    assert min(abs(a[1] - b[1]) for i, a in enumerate(pos) for b in pos[i + 1:]) > 0.01  # one line each


def test_thin_objects_are_drawn_visibly_and_close_labels_do_not_overlap():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from deskorg.core.domain import Desk, DeskObject, Scene
    from deskorg.render import MIN_DRAWN, draw_scene

    objs = (DeskObject(id="pen", name="pen", x=0.3, y=0.2, w=0.004, d=0.15),
            DeskObject(id="pencil", name="pencil", x=0.31, y=0.205, w=0.006, d=0.15),
            DeskObject(id="eraser", name="eraser", x=0.305, y=0.21, w=0.03, d=0.02))
    fig, ax = plt.subplots()
    draw_scene(ax, Scene(scene="s", objects=objs, desk=Desk(1.6, 0.9)))
    widths = [p.get_width() for p in ax.patches[1:] if hasattr(p, "get_width")]
    assert min(widths) >= MIN_DRAWN * 1.6 - 1e-12
    labels = {t.get_text(): t.get_position() for t in ax.texts if t.get_text() in ("pen", "pencil", "eraser")}
    ys = sorted(y for _, y in labels.values())
    assert len(labels) == 3 and min(b - a for a, b in zip(ys, ys[1:])) > 0.02
    plt.close(fig)
