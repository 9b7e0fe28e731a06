"""The multi-robot figure: joint paths over the map and every robot's SINR against time."""

from __future__ import annotations

import numpy as np

from hpfcan.output.figures import (
    _dcz_contour_style,
    _halo,
    draw_snr_map,
    pyplot,
    snr_color_limits,
    without_cyclic_gc,
)

__all__ = ["team_figure", "team_rate_figure", "team_sinr_figure"]

#: planner -> colour in the study figures (precoder: ZF solid, MRT dotted)
PLANNER_COLOURS = {"blind": "#1f77b4", "aware": "#d62728", "coupled": "#2ca02c"}
#: SINR histogram bin [dB]
SINR_BIN_DB = 0.5

#: (method, line style, label) drawn on the map and against time
_SHOWN = (
    ("aware_zf", "--", "aware (alone) + ZF"),
    ("coupled_zf", "-", "coupled + ZF"),
    ("coupled_mrt", ":", "coupled + MRT"),
)


@without_cyclic_gc
def team_figure(ctx, result):
    """Left: the single-user ZF SNR map with every robot's aware and coupled path.
    Right: each robot's SINR [dB] along the joint trajectories, per method, against time."""
    plt = pyplot()
    width, height = ctx.workspace.size_m
    map_width = 5.2 * min(1.6, max(0.7, width / height))
    fig, (ax_map, ax_t) = plt.subplots(
        1, 2, figsize=(map_width + 6.2, 5.4), layout="constrained", width_ratios=[map_width, 6.2]
    )
    snr = ctx.channel.snr_field_db("zf")
    limits = snr_color_limits([snr], ~ctx.workspace.blocked)
    image = draw_snr_map(ax_map, ctx, snr, "robots' paths over the single-user ZF SNR", limits)
    fig.colorbar(image, ax=ax_map, label="ZF SNR, one robot [dB]", shrink=0.85, extend=limits[2])
    colours = plt.get_cmap("tab10")
    threshold = ctx.cfg.planner.dcz_threshold_db
    for k in range(len(result.names)):
        colour = colours(k % 10)
        for method, style, _ in _SHOWN[:2]:
            path = result.planners[method.rsplit("_", 1)[0]][k].trajectory.xy_m
            ax_map.plot(path[:, 0], path[:, 1], style, color=colour, linewidth=1.8, zorder=4)
        start, goal = result.planners["aware"][k].trajectory.xy_m[[0, -1]]
        ax_map.plot(*start, "o", color=colour, markeredgecolor="white", markersize=7, zorder=6)
        ax_map.plot(*goal, "*", color=colour, markeredgecolor="white", markersize=12, zorder=6)
        for method, style, _ in _SHOWN:
            run = result.runs[method]
            mask = run.travelling(k)
            ax_t.plot(run.t_s[mask], run.sinr_db[k, mask], style, color=colour, linewidth=1.4)
    ax_t.axhline(threshold, color="grey", linewidth=1.0, linestyle="-.")
    lows = [np.nanmin(r.sinr_db[np.isfinite(r.sinr_db)]) for r in result.runs.values()]
    ax_t.set_ylim(max(min(lows) - 3, -60), None)
    ax_t.set_xlabel("time t [s]")
    ax_t.set_ylabel("SINR [dB]")
    ax_t.set_title("SINR of every robot along the joint trajectories")
    ax_t.grid(alpha=0.3)
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color=colours(k % 10), linewidth=2.5, label=f"robot {name}")
        for k, name in enumerate(result.names)
    ]
    handles += [
        Line2D([], [], color="black", linestyle=style, linewidth=1.4, label=label)
        for _, style, label in _SHOWN
    ]
    handles.append(
        Line2D([], [], color="grey", linestyle="-.", label=f"DCZ threshold {threshold:g} dB")
    )
    ax_t.legend(handles=handles, loc="lower right", framealpha=0.9)
    map_handles = [
        Line2D([], [], color="black", linestyle=style, linewidth=1.8, label=label.split(" +")[0])
        for _, style, label in _SHOWN[:2]
    ]
    map_handles += [
        Line2D([], [], marker="o", color="grey", linestyle="none", label="start"),
        Line2D([], [], marker="*", color="grey", linestyle="none", markersize=10, label="goal"),
        Line2D([], [], label="DCZ boundary", **_dcz_contour_style()),
    ]
    map_handles[-1].set_path_effects(_halo(2.0, "black"))  # as drawn on the map
    ax_map.legend(
        handles=map_handles, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=5, fontsize=8
    )
    return fig


@without_cyclic_gc
def team_rate_figure(per_draw, title: str):
    """CDFs over the draws of the sum rate and of the worst robot's rate, per team method.

    `per_draw` is a frame with columns ``method, sum_rate_bps_hz, worst_rate_bps_hz`` (one row
    per draw and method).
    """
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4), layout="constrained")
    for ax, column, label in (
        (axes[0], "sum_rate_bps_hz", "sum over robots of the mean rate [bit/s/Hz]"),
        (axes[1], "worst_rate_bps_hz", "mean rate of the worst robot [bit/s/Hz]"),
    ):
        for method, group in per_draw.groupby("method", sort=False):
            values = np.sort(group[column].dropna().to_numpy())
            if values.size == 0:
                continue
            ax.step(
                values,
                np.arange(1, values.size + 1) / values.size,
                where="post",
                **_style(method),
            )
        ax.set_xlabel(label)
        ax.set_ylabel("share of draws")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    axes[0].set_title("sum rate")
    axes[1].set_title("worst robot")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=6, frameon=False)
    fig.suptitle(title)
    return fig


def _style(method: str) -> dict:
    planner, precoder = method.rsplit("_", 1)
    return {
        "color": PLANNER_COLOURS.get(planner),
        "linestyle": "-" if precoder == "zf" else ":",
        "linewidth": 1.6,
        "label": f"{planner} + {precoder.upper()}",
    }


@without_cyclic_gc
def team_sinr_figure(sinr_by_method: dict, threshold_db: float, dcz_share: dict, title: str):
    """PDF and CDF of every robot's SINR [dB] along the joint trajectories, per team method.

    The axis starts at the 0.5th percentile of all samples (a ZF null can reach -100 dB), and
    the DCZ below the threshold is shaded.
    """
    plt = pyplot()
    fig, (ax_pdf, ax_cdf) = plt.subplots(1, 2, figsize=(12, 4.6), layout="constrained")
    finite = np.concatenate([v[np.isfinite(v)] for v in sinr_by_method.values()])
    low = np.floor(np.percentile(finite, 0.5) / SINR_BIN_DB) * SINR_BIN_DB
    high = np.ceil(finite.max() / SINR_BIN_DB) * SINR_BIN_DB
    bins = np.arange(low, high + SINR_BIN_DB, SINR_BIN_DB)
    for method, values in sinr_by_method.items():
        values = np.sort(values[np.isfinite(values)])
        style = _style(method)
        style["label"] += f": DCZ {100 * dcz_share[method]:.1f} %"
        density, edges = np.histogram(np.clip(values, low, high), bins=bins, density=True)
        ax_pdf.stairs(density, edges, **style)
        ax_cdf.plot(values, np.arange(1, values.size + 1) / values.size, **style)
    for ax in (ax_pdf, ax_cdf):
        ax.axvspan(low, threshold_db, color="0.88", zorder=0)
        ax.axvline(threshold_db, color="black", linestyle="-.", linewidth=1.0)
        ax.set_xlim(low, high)
        ax.set_xlabel("SINR of a robot along the joint trajectories [dB]")
        ax.grid(alpha=0.3)
    ax_pdf.set_ylabel("probability density [1/dB]")
    ax_pdf.set_title("PDF (lowest bin holds everything below)")
    ax_cdf.set_ylabel("cumulative probability")
    ax_cdf.set_ylim(0, 1)
    ax_cdf.set_title(f"CDF (shaded: DCZ, SINR <= {threshold_db:g} dB)")
    handles, labels = ax_cdf.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, frameon=False)
    fig.suptitle(title)
    return fig
