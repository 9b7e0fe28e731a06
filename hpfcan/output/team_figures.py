"""The multi-robot figure: joint paths over the map and every robot's SINR against time."""

from __future__ import annotations

import numpy as np

from hpfcan.output.figures import draw_snr_map, pyplot

__all__ = ["team_figure"]

#: (method, line style, label) drawn on the map and against time
_SHOWN = (
    ("aware_zf", "--", "aware (alone) + ZF"),
    ("coupled_zf", "-", "coupled + ZF"),
    ("coupled_mrt", ":", "coupled + MRT"),
)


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
    image = draw_snr_map(ax_map, ctx, snr, "robots' paths over the single-user ZF SNR")
    fig.colorbar(image, ax=ax_map, label="ZF SNR, one robot [dB]", shrink=0.85, extend="both")
    colours = plt.get_cmap("tab10")
    threshold = ctx.cfg.planner.dcz_threshold_db
    for k in range(len(result.names)):
        colour = colours(k % 10)
        for method, style, _ in _SHOWN[:2]:
            path = result.plans[method.rsplit("_", 1)[0]][k].xy_m
            ax_map.plot(path[:, 0], path[:, 1], style, color=colour, linewidth=1.8, zorder=4)
        start, goal = result.plans["aware"][k].xy_m[[0, -1]]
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
        Line2D([], [], color="white", linestyle="--", label="DCZ boundary"),
    ]
    ax_map.legend(handles=map_handles, loc="upper right", framealpha=0.85, fontsize=8)
    return fig
