"""Figures: every method in the legend and visible, colour limits from the map, layouts that
follow the room, and the `--figures` formats of `hpfcan solve`."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hpfcan.cli import app
from hpfcan.methods import available_extra_methods
from hpfcan.output import figures
from hpfcan.output.tables import candidates_frame
from hpfcan.pipeline import build_context, solve_pair
from hpfcan.scenario.gallery import scenario

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
OBSTACLES = [{"shape": "rectangle", "min_m": [1.6, 0.3], "max_m": [1.9, 1.2], "loss_db": 12}]


def _solved(size_m=(4.0, 3.0), start_m=(0.5, 2.5), goal_m=(3.5, 2.5)):
    width, height = size_m
    obstacles = [
        {
            "shape": "rectangle",
            "min_m": [0.45 * width, 0.15 * height],
            "max_m": [0.5 * width, 0.6 * height],
            "loss_db": 12,
        }
    ]
    cfg = scenario(
        size_m=size_m, resolution_m=0.1, obstacles=obstacles, start_m=start_m, goal_m=goal_m
    )
    ctx = build_context(cfg)
    pair = solve_pair(
        ctx,
        cfg.agent.start_m,
        cfg.agent.goal_m,
        with_candidates=True,
        extra_methods=available_extra_methods(),
    )
    return ctx, pair


@pytest.fixture(scope="module")
def solved():
    return _solved()


def _legend_texts(fig) -> list[str]:
    legends = list(fig.legends)
    for ax in fig.get_axes():
        if ax.get_legend() is not None:
            legends.append(ax.get_legend())
    for sub in fig.subfigs:
        legends += list(sub.legends)
    return [text.get_text() for legend in legends for text in legend.get_texts()]


def test_solve_figure_has_every_method_and_the_dcz_contour_in_its_legend(solved):
    ctx, pair = solved
    fig = figures.solve_figure(ctx, pair)
    texts = _legend_texts(fig)
    for method in pair.methods:
        label = figures.LABELS[method]
        assert any(t.startswith(label + ":") for t in texts), (method, texts)
    assert any(t.startswith("DCZ boundary") for t in texts)
    assert any(t.startswith("DCZ threshold") for t in texts)
    for name in ("base station", "start", "goal", "obstacle"):
        assert name in texts
    figures.pyplot().close(fig)


def test_thin_styles_are_drawn_over_thick_ones():
    robot, aware = figures.METHOD_STYLES["aware_robot"], figures.METHOD_STYLES["aware"]
    assert robot.zorder > aware.zorder and robot.linewidth < aware.linewidth
    assert robot.linestyle != aware.linestyle and robot.color != aware.color
    styles = {(s.color, str(s.linestyle)) for s in figures.METHOD_STYLES.values()}
    assert len(styles) == len(figures.METHOD_STYLES)  # no two methods look alike


def test_on_the_map_the_robot_path_lies_over_the_aware_path(solved):
    ctx, pair = solved
    fig = figures.solve_figure(ctx, pair)
    ax_map = fig.get_axes()[0]
    by_color = {line.get_color(): line for line in ax_map.get_lines()}
    aware = by_color[figures.METHOD_STYLES["aware"].color]
    robot = by_color[figures.METHOD_STYLES["aware_robot"].color]
    assert robot.get_zorder() > aware.get_zorder()
    np.testing.assert_allclose(robot.get_xydata(), pair.methods["aware_robot"].xy_m)
    figures.pyplot().close(fig)


def test_a_failed_method_is_in_the_legend_with_its_status_and_not_drawn(solved):
    ctx, pair = solved
    failed = dataclasses.replace(pair.methods["aware_robot"], status="stalled")
    broken = dataclasses.replace(pair, methods={**pair.methods, "aware_robot": failed})
    fig = figures.solve_figure(ctx, broken)
    texts = _legend_texts(fig)
    assert any("robot" in t and "stalled" in t and "not drawn" in t for t in texts)
    color = figures.METHOD_STYLES["aware_robot"].color
    for ax in fig.get_axes():
        assert not [
            line for line in ax.get_lines() if line.get_color() == color and len(line.get_xydata())
        ], "a failed path was drawn"
    figures.pyplot().close(fig)


def test_other_solve_figures_list_their_lines(solved):
    ctx, pair = solved
    candidates = candidates_frame(ctx, pair)
    fig = figures.start_circle_figure(candidates, "S")
    texts = _legend_texts(fig)
    for planner in ("blind", "aware"):
        assert any(t.startswith(f"{planner}: rho on S") for t in texts)
        assert any(t.startswith(f"{planner}: chosen point") for t in texts)
    figures.pyplot().close(fig)
    fig = figures.geodesic_figure(ctx, pair)
    texts = _legend_texts(fig)
    for method in ("blind", "aware", "geodesic"):
        assert any(t.startswith(figures.LABELS[method]) for t in texts)
    figures.pyplot().close(fig)
    fig = figures.robot_figure(ctx, pair)
    texts = _legend_texts(fig)
    assert any(t.startswith("realised trajectory") for t in texts)
    assert any(t.startswith("planned streamline") for t in texts)
    ax_map = fig.get_axes()[0]
    rgba = ax_map.get_images()[0].get_array()  # the map's cells, coloured (RGBA bytes)
    shown = rgba[rgba[..., 3] > 0]
    assert len(shown) and (shown[:, 0] == shown[:, 1]).all() and (shown[:, 1] == shown[:, 2]).all()
    assert len(np.unique(shown[:, 0])) > 20  # grey levels of the SNR: speed colours stay readable
    figures.pyplot().close(fig)


def test_a_small_upsilon_gets_a_linear_axis_with_short_tick_labels(solved):
    """Below SYMLOG_FROM a symlog axis would label only its limits (0.636468, -0.030308)."""
    ctx, pair = solved
    fig = figures.geodesic_figure(ctx, pair)
    fig.canvas.draw()
    ax_ups = fig.get_axes()[1]
    assert max(np.nanmax(line.get_ydata()) for line in ax_ups.get_lines()) < figures.SYMLOG_FROM
    assert ax_ups.get_yscale() == "linear"
    labels = [t.get_text().replace("\u2212", "-") for t in ax_ups.get_yticklabels() if t.get_text()]
    assert len(labels) >= 4
    assert all(len(text.lstrip("-").replace(".", "")) <= 3 for text in labels), labels
    figures.pyplot().close(fig)


def test_snr_distribution_legend_has_every_method():
    snr = {m: np.linspace(-10, 20, 50) for m in ("blind", "blind_zf", "aware", "aware_zf")}
    fig = figures.snr_distribution_figure(snr, 0.0, dict.fromkeys(snr, 0.2), "t")
    texts = _legend_texts(fig)
    for method in snr:
        assert any(t.startswith(figures.LABELS[method]) for t in texts)
    figures.pyplot().close(fig)


def test_colour_limits_come_from_the_map_with_extend_arrows():
    free = np.ones((100, 100), dtype=bool)
    snr = np.linspace(-28.0, 29.0, free.size).reshape(free.shape)
    assert figures.snr_color_limits([snr], free) == (-30.0, 30.0, "neither")
    deep = snr.copy()
    deep.flat[:50] = -66.0  # 0.5 % of the cells far below the rest
    assert figures.snr_color_limits([deep], free) == (-30.0, 30.0, "min")
    blocked_low = deep.copy()
    free[0, :] = False  # the deep cells are blocked: they do not count
    assert figures.snr_color_limits([blocked_low], free) == (-30.0, 30.0, "neither")


def _overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def _drawn_texts(fig) -> list:
    """Every non-empty text the figure draws: tick labels in view, axis labels, titles, legends."""
    texts = [fig._suptitle] if fig._suptitle is not None else []
    for ax in fig.get_axes():
        for axis in (ax.xaxis, ax.yaxis):
            for tick in axis._update_ticks():  # the ticks a draw shows (those in view)
                texts += [tick.label1, tick.label2]
            texts.append(axis.label)
        texts += [ax.title, ax._left_title, ax._right_title]
    for legend in fig.legends:
        texts += legend.get_texts()
    return [t for t in texts if t.get_visible() and t.get_text().strip()]


SOLVE_FIGURES = {
    "solve": figures.solve_figure,
    "robot": figures.robot_figure,
    "geodesic": figures.geodesic_figure,
    "channel": lambda ctx, pair: figures.channel_figure(ctx),
    "start_circle": lambda ctx, pair: figures.start_circle_figure(candidates_frame(ctx, pair), "S"),
}
ROOMS = {
    "side": ((4.0, 3.0), (0.5, 2.5), (3.5, 2.5)),
    "stacked": ((12.0, 2.0), (0.5, 1.5), (11.5, 1.5)),
    "tall": ((2.5, 6.0), (0.5, 5.5), (2.0, 0.5)),
}


@pytest.fixture(scope="module", params=list(ROOMS))
def room(request):
    return request.param, _solved(*ROOMS[request.param])


def test_layout_follows_the_room(room):
    kind, (ctx, pair) = room
    layout = figures.room_layout(ctx)
    assert (layout.stacked, layout.tall) == (kind == "stacked", kind == "tall")
    fig = figures.solve_figure(ctx, pair)
    fig.canvas.draw()
    map_box = fig.get_axes()[0].get_window_extent()
    width, height = ctx.workspace.size_m
    assert map_box.height / map_box.width == pytest.approx(height / width, rel=0.02)
    if kind == "stacked":  # a wide room gets a wide map, not a thumbnail
        assert map_box.width > 0.6 * fig.get_figwidth() * fig.dpi


@pytest.mark.parametrize("name", list(SOLVE_FIGURES))
def test_no_text_covers_another_or_a_panel_or_leaves_the_figure(room, name):
    """Measured by the renderer after the one draw: every drawn text lies inside the figure,
    no two texts overlap, no text lies on another axes' frame, no legend lies on any axes."""
    kind, (ctx, pair) = room
    fig = SOLVE_FIGURES[name](ctx, pair)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    texts = _drawn_texts(fig)
    boxes = [t.get_window_extent(renderer) for t in texts]
    frames = [(ax, ax.get_window_extent(renderer)) for ax in fig.get_axes()]
    assert len(texts) > 10
    for text, box in zip(texts, boxes, strict=True):
        assert page.x0 <= box.x0 and box.x1 <= page.x1, (kind, name, text)
        assert page.y0 <= box.y0 and box.y1 <= page.y1, (kind, name, text)
        for ax, frame in frames:
            if ax is not text.axes:
                assert not _overlaps(box, frame), (kind, name, text, ax)
    for i, a in enumerate(boxes):
        for j in range(i + 1, len(boxes)):
            assert not _overlaps(a, boxes[j]), (kind, name, texts[i], texts[j])
    for legend in fig.legends:
        box = legend.get_window_extent(renderer)
        for ax, frame in frames:
            assert not _overlaps(box, frame), (kind, name, legend, ax)


@pytest.mark.parametrize(
    ("options", "expected"),
    [
        (["--figures", "none"], set()),
        (["--no-figures"], set()),
        (["--figures", "png"], {".png"}),
        (["--figures", "pdf"], {".pdf"}),
        (["--figures", "png,pdf"], {".png", ".pdf"}),
    ],
)
def test_solve_figure_formats(tmp_path, options, expected):
    out = tmp_path / "out"
    result = CliRunner().invoke(
        app, ["solve", str(CONFIGS / "smoke.yaml"), "--out", str(out), *options]
    )
    assert result.exit_code == 0, result.output
    written = list((out / "figures").iterdir()) if (out / "figures").exists() else []
    assert {path.suffix for path in written} == expected
    if expected:
        names = {path.stem for path in written}
        assert {"solve", "start_circle", "channel", "robot"} <= names
        assert len(written) == len(names) * len(expected)


def test_solve_refuses_an_unknown_figure_format(tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(
        app, ["solve", str(CONFIGS / "smoke.yaml"), "--out", str(out), "--figures", "svg"]
    )
    assert result.exit_code != 0 and "svg" in result.output
    assert "Traceback" not in result.output and not out.exists()


def test_parse_figure_formats():
    assert figures.parse_figure_formats("png") == ("png",)
    assert figures.parse_figure_formats("PDF, png") == ("pdf", "png")
    assert figures.parse_figure_formats("none") == ()
    assert figures.figure_formats(True) == figures.DEFAULT_FORMATS
    assert figures.figure_formats(False) == ()
    for bad in ("", "gif", "png,none"):
        with pytest.raises(ValueError):
            figures.parse_figure_formats(bad)


def test_png_files_hold_the_drawn_pixels_and_the_resolution(tmp_path):
    from PIL import Image

    from hpfcan.output.png import write_png

    rng = np.random.default_rng(7)
    pixels = rng.integers(0, 256, size=(37, 53, 4), dtype=np.uint8)
    pixels[5:20, 10:40] = (255, 255, 255, 255)  # a flat region, as in a figure
    write_png(tmp_path / "a.png", pixels, dpi=150)
    with Image.open(tmp_path / "a.png") as image:
        assert image.mode == "RGB" and image.size == (53, 37)
        np.testing.assert_array_equal(np.asarray(image), pixels[:, :, :3])
        assert image.info["dpi"] == pytest.approx((150, 150), abs=0.02)  # whole dots per metre
    with pytest.raises(ValueError, match="uint8"):
        write_png(tmp_path / "b.png", pixels.astype(float), dpi=150)


def test_a_solve_without_figures_never_imports_matplotlib(tmp_path):
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from hpfcan.cli import app\n"
        f"app(['solve', {str(CONFIGS / 'smoke.yaml')!r}, '--out', {str(tmp_path / 'out')!r},"
        " '--figures', 'none'], standalone_mode=False)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "[]"
    assert (tmp_path / "out" / "summary.parquet").exists()
