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
    ax_map = fig.subfigs[0].get_axes()[0]
    assert ax_map.get_images()[0].get_cmap().name == "Greys_r"  # speed colours stay readable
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


@pytest.mark.parametrize(
    ("size_m", "start_m", "goal_m", "kind"),
    [
        ((4.0, 3.0), (0.5, 2.5), (3.5, 2.5), "side"),
        ((12.0, 2.0), (0.5, 1.5), (11.5, 1.5), "stacked"),
        ((2.5, 6.0), (0.5, 5.5), (2.0, 0.5), "tall"),
    ],
)
def test_solve_layout_follows_the_room_and_nothing_covers_a_label(size_m, start_m, goal_m, kind):
    ctx, pair = _solved(size_m, start_m, goal_m)
    layout = figures.room_layout(ctx)
    assert (layout.stacked, layout.tall) == (kind == "stacked", kind == "tall")
    fig = figures.solve_figure(ctx, pair)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legend = next(ax.get_legend() for ax in fig.get_axes() if ax.get_legend() is not None)
    legend_box = legend.get_window_extent(renderer)
    labelled = [ax for ax in fig.get_axes() if ax.get_xlabel()]
    for ax in labelled:
        for text in (ax.xaxis.label, ax.yaxis.label, ax.title):
            if text.get_text():
                assert not _overlaps(text.get_window_extent(renderer), legend_box), text
    map_ax = fig.get_axes()[0]
    map_box = map_ax.get_window_extent(renderer)
    fig_w = fig.get_figwidth() * fig.dpi
    if kind == "stacked":  # a wide room gets a wide map, not a thumbnail
        assert map_box.width > 0.6 * fig_w
    titles = [ax.title.get_window_extent(renderer) for ax in labelled if ax.get_title()]
    for i, a in enumerate(titles):
        for b in titles[i + 1 :]:
            assert not _overlaps(a, b)
    figures.pyplot().close(fig)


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
