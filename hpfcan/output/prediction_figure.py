"""The partial-CSI figure of `hpfcan solve`: true map, predicted mean, predicted std, the
measurement points and the paths of every method (``figures/prediction.{pdf,png}``)."""

from __future__ import annotations

import numpy as np

from hpfcan.output.figures import (
    COLORS,
    LABELS,
    _mark_start_goal,
    draw_obstacles,
    draw_snr_map,
    pyplot,
    without_cyclic_gc,
)

__all__ = ["prediction_figure"]

_PATH_STYLES = {
    "blind": (COLORS["blind"], "-", LABELS["blind"]),
    "aware": (COLORS["aware"], "-", "aware, full CSI"),
    "aware_predicted": (COLORS["aware_predicted"], "-", LABELS["aware_predicted"]),
    "aware_cautious": (COLORS["aware_cautious"], "--", LABELS["aware_cautious"]),
    "aware_online": (COLORS["aware_online"], "-.", LABELS["aware_online"]),
}


@without_cyclic_gc
def prediction_figure(ctx, pair, prediction):
    """Three panels over the room: the true planning map with the full-CSI paths, the
    predicted mean with the partial-CSI paths, and the predicted std with the measurements."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15.5, 5.6), constrained_layout=True)
    kind = "zf" if ctx.cfg.planner.plan_on == "snr_zf" else "reference"
    truth = ctx.channel.planning_snr_db(kind)
    image = draw_snr_map(axes[0], ctx, truth, "(a) true SNR map (what full CSI plans on)")
    draw_snr_map(axes[1], ctx, prediction.mean_snr_db, "(b) predicted mean SNR", dcz_contour=False)
    fig.colorbar(image, ax=axes[:2], label="SNR [dB]", shrink=0.85, location="bottom")
    width, height = ctx.workspace.size_m
    std = np.where(ctx.workspace.blocked, np.nan, prediction.std_snr_db)
    std_image = axes[2].imshow(
        std, origin="lower", extent=(0, width, 0, height), cmap="magma", interpolation="nearest"
    )
    draw_obstacles(axes[2], ctx.cfg)
    axes[2].set(xlim=(0, width), ylim=(0, height), xlabel="x [m]", ylabel="y [m]", aspect="equal")
    axes[2].set_title("(c) predicted std and the measurement points")
    fig.colorbar(
        std_image, ax=axes[2], label="std of the predicted SNR [dB]", shrink=0.85, location="bottom"
    )
    measured = prediction.measurements.xy_m
    for ax in axes:
        ax.plot(
            *measured.T,
            "o",
            color="white",
            markeredgecolor="black",
            markersize=3.2,
            linestyle="none",
            zorder=4,
            label=f"prior measurements ({len(measured)})",
        )
    online = pair.extras.get("aware_online")
    if online is not None and len(online.online_xy_m):
        for ax in axes[1:]:
            ax.plot(
                *online.online_xy_m.T,
                "s",
                color=COLORS["aware_online"],
                markeredgecolor="black",
                markersize=2.8,
                linestyle="none",
                zorder=4,
                label=f"online measurements ({len(online.online_xy_m)})",
            )
    for ax, names in (
        (axes[0], ("blind", "aware")),
        (axes[1], ("aware_predicted", "aware_cautious", "aware_online")),
    ):
        for name in names:
            if name in pair.methods:
                colour, style, label = _PATH_STYLES[name]
                ax.plot(
                    *pair.methods[name].xy_m.T,
                    style,
                    color=colour,
                    linewidth=1.8,
                    zorder=5,
                    label=f"{label}: {pair.methods[name].metrics['mean_snr_db']:.1f} dB",
                )
        _mark_start_goal(ax, pair)
        ax.legend(
            loc="lower center", bbox_to_anchor=(0.5, 1.1), ncol=2, fontsize=7.5, framealpha=0.9
        )
    axes[2].legend(loc="lower center", bbox_to_anchor=(0.5, 1.1), ncol=2, fontsize=7.5)
    fig.suptitle(
        f"Planning from {len(measured)} measurements ({ctx.cfg.csi.layout}, noise "
        f"{ctx.cfg.csi.noise_db:g} dB); path labels give the mean SNR along the path on the "
        "true channel"
    )
    return fig
