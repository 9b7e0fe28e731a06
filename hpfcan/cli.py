"""Command-line interface. This module is the single place that turns an
:class:`~hpfcan.errors.HpfcanError` or an :class:`OSError` (full disk, read-only folder, a
name too long, ...) into one ``error: ...`` line on stderr and exit code 1, and a Ctrl-C
into one ``interrupted: ...`` line and exit code 130.
"""

from __future__ import annotations

import math
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from hpfcan.errors import ConfigError, HpfcanError, os_error_message

app = typer.Typer(
    add_completion=False,
    pretty_exceptions_show_locals=False,
    no_args_is_help=True,
    help=(
        "hpfcan: communication-aware navigation with harmonic potential fields.\n\n"
        "Example: hpfcan solve configs/paper-cluttered.yaml --out results/demo"
    ),
)

ConfigArg = Annotated[
    Path | None,
    typer.Argument(help="Scenario YAML file (default: the shipped configs/paper-cluttered.yaml)."),
]
SeedOpt = Annotated[
    int | None, typer.Option("--seed", help="Override the scenario's seed (non-negative).")
]


def _figure_formats(value: str) -> tuple[str, ...]:
    from hpfcan.output.figures import parse_figure_formats

    try:
        return parse_figure_formats(value)
    except ValueError as err:
        raise typer.BadParameter(str(err)) from None


FiguresOpt = Annotated[
    str,
    typer.Option(
        "--figures",
        metavar="png|pdf|png,pdf|none",
        callback=_figure_formats,
        help="Figure formats to write, or none.",
    ),
]


class Condition(StrEnum):
    """WINNER II A1 propagation condition of `hpfcan calibrate`."""

    los = "los"
    nlos = "nlos"


def _fail(err: HpfcanError | OSError, then: str = "") -> None:
    """One ``error:`` line on stderr (an OSError names its path and what to do), exit code 1."""
    message = os_error_message(err) if isinstance(err, OSError) else str(err)
    typer.echo(f"error: {message}{then}", err=True)
    raise typer.Exit(code=1)


def _plan_resources(cfg, job: str, geodesic: bool):
    """Check memory and cores for `job` before any work (raises ConfigError); print notes."""
    from hpfcan.study.resources import plan_resources

    plan = plan_resources(cfg, job, geodesic=geodesic)
    for note in plan.notes:
        typer.echo(f"note: {note}")
    return plan


def _geodesic_installed() -> bool:
    from hpfcan.pipeline.methods import available_extra_methods

    return "geodesic" in available_extra_methods()


def _interrupted(what: str) -> None:
    """The one line of a Ctrl-C, exit code 130 (128 + SIGINT)."""
    typer.echo(f"interrupted: {what}", err=True)
    raise typer.Exit(code=130)


def _format_summary(summary) -> str:
    columns = {
        "method": "method",
        "status": "status",
        "length_m": "length [m]",
        "mean_snr_db": "mean SNR [dB]",
        "min_snr_db": "min SNR [dB]",
        "dcz_fraction": "DCZ share",
        "mean_cse_bps_hz": "mean CSE [b/s/Hz]",
        "upsilon": "Upsilon [m/(b/s/Hz)]",
        "clearance_m": "clearance [m]",
        "rho_start": "rho on S",
    }
    table = summary[list(columns)].rename(columns=columns)
    return table.to_string(index=False, float_format=lambda v: f"{v:.4g}")


def _note_line(note: str) -> str:
    return note if note.startswith("warning:") else f"note: {note}"


def _floor_line(ctx) -> str:
    return (
        f"conductivity floor {ctx.gamma_floor_db:.1f} dB (planner.gamma_floor_db = "
        f"{ctx.cfg.planner.gamma_floor_db}): {100 * ctx.floor_share:.1f} % of the free cells "
        "at or below it"
    )


@app.command()
def solve(
    config: ConfigArg = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output directory (default: results/NAME-solve).")
    ] = None,
    seed: SeedOpt = None,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace a non-empty output directory.")
    ] = False,
    figures: FiguresOpt = "png",
    no_figures: Annotated[
        bool, typer.Option("--no-figures", help="Skip the figures (same as --figures none).")
    ] = False,
    trajectory: Annotated[
        int | None,
        typer.Option(
            "--trajectory",
            min=0,
            metavar="ID",
            help="Solve pair ID of the scenario's Monte-Carlo study (the trajectory_id of "
            "trajectories.parquet) instead of agent.start_m / goal_m.",
        ),
    ] = None,
) -> None:
    """Plan blind and communication-aware paths for one scenario and write results.

    Example: hpfcan solve configs/paper-cluttered.yaml --out results/demo --overwrite
    """
    import warnings

    from hpfcan.scenario.config import load_config
    from hpfcan.study.solve import run_solve
    from hpfcan.study.team_solve import run_team_solve

    formats = () if no_figures else figures
    try:
        cfg = load_config(config, seed=seed)
        _plan_resources(cfg, "solve", geodesic=_geodesic_installed())
        out_dir = out or Path("results") / (
            f"{cfg.name}-solve" if trajectory is None else f"{cfg.name}-pair-{trajectory}"
        )
        caught: list = []
        if cfg.is_team:
            if trajectory is not None:
                raise ConfigError(
                    f"{cfg.source}: --trajectory re-solves one pair of a single-robot study; "
                    "a multi-robot scenario (agents:) is solved as written"
                )
            outcome = run_team_solve(cfg, out_dir, overwrite=overwrite, figures=formats)
        else:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("default")
                outcome = run_solve(
                    cfg, out_dir, overwrite=overwrite, figures=formats, trajectory_id=trajectory
                )
    except (HpfcanError, OSError) as err:
        _fail(err)
    except KeyboardInterrupt:
        _interrupted("nothing was written; the output directory is as it was")
    for warning in caught:
        typer.echo(f"warning: {warning.message}", err=True)
    if cfg.is_team:
        _echo_team(outcome)
        return
    if trajectory is not None:
        start, goal = outcome.pair.start_m, outcome.pair.goal_m
        typer.echo(
            f"pair {trajectory} of the Monte-Carlo study: start ({start[0]:.3f}, "
            f"{start[1]:.3f}) m, goal ({goal[0]:.3f}, {goal[1]:.3f}) m"
        )
    ctx = outcome.context
    typer.echo(ctx.workspace.summary())
    typer.echo(ctx.channel.summary())
    typer.echo(_floor_line(ctx))
    typer.echo(_format_summary(outcome.summary))
    typer.echo(outcome.pair.extras["aware_robot"].summary())
    for note in outcome.notes:
        typer.echo(_note_line(note))
    total = sum(outcome.timings_s.values())
    typer.echo(f"wrote {outcome.out_dir}/ in {total:.2f} s")


def _echo_team(outcome) -> None:
    """The console summary of a multi-robot solve: one line per robot and method."""
    ctx = outcome.context
    typer.echo(ctx.workspace.summary())
    typer.echo(ctx.channel.summary())
    table = outcome.agents.copy()
    table["dcz_fraction"] = 100 * table["dcz_fraction"]
    columns = {
        "agent": "robot",
        "method": "method",
        "status": "status",
        "length_m": "length [m]",
        "arrival_s": "arrival [s]",
        "mean_sinr_db": "mean SINR [dB]",
        "dcz_fraction": "DCZ [%]",
        "mean_rate_bps_hz": "rate [b/s/Hz]",
    }
    shown = table[list(columns)].rename(columns=columns)
    typer.echo(shown.to_string(index=False, float_format="%.2f"))
    coupled = outcome.result.coupled
    rounds = ", ".join(f"{j:.1f}" for j in coupled.objective_by_round)
    typer.echo(
        f"coupled planner: joint objective J by round {rounds} (round 0 = independent aware); "
        + ("converged" if coupled.converged else "stopped at the round limit")
    )
    typer.echo(f"wrote {outcome.out_dir}/ in {sum(outcome.timings_s.values()):.2f} s")


@app.command()
def validate(config: ConfigArg = None, seed: SeedOpt = None) -> None:
    """Check a scenario file (fields, geometry, reachability, memory, input files) without
    running it.

    A map from outside (channel model file) is read and checked as solve reads it (rows,
    columns, coverage, duplicate or missing points, NaN, inf, zero channels), and the share of
    free cells at the conductivity floor is reported.

    Example: hpfcan validate configs/paper-cluttered.yaml
    """
    import warnings

    from hpfcan.scenario.config import load_config
    from hpfcan.scenario.workspace import build_workspace, check_agent

    try:
        cfg = load_config(config, seed=seed)
        plan = _plan_resources(cfg, "solve", geodesic=_geodesic_installed())
        ws = build_workspace(cfg.workspace, cfg.inflation_m)
        check_agent(ws, cfg)
        ctx = None
        if cfg.channel.model == "file":
            from hpfcan.pipeline import build_context

            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                ctx = build_context(cfg)
    except (HpfcanError, OSError) as err:
        _fail(err)
    typer.echo(f"{config or 'default scenario'}: valid scenario '{cfg.name}' (seed {cfg.seed})")
    typer.echo(ws.summary())
    typer.echo(f"hpfcan solve {plan.summary()}")
    if ctx is not None:
        typer.echo(ctx.channel.summary())
        typer.echo(_floor_line(ctx))
        for note in ctx.notes():
            typer.echo(_note_line(note))
        for warning in caught:
            typer.echo(f"warning: {warning.message}")


def _montecarlo_overrides(cfg, **values):
    """`cfg` with the non-None CLI values laid over its montecarlo section (validated)."""
    from pydantic import ValidationError

    from hpfcan.errors import ConfigError
    from hpfcan.scenario.config import MonteCarloConfig

    given = {key: value for key, value in values.items() if value is not None}
    if "scheduler" in given and "backend" not in given:
        given["backend"] = "dask"  # --scheduler alone means the Dask backend
    try:
        section = MonteCarloConfig.model_validate({**cfg.montecarlo.model_dump(), **given})
    except ValidationError as err:
        problems = "; ".join(
            f"--{'.'.join(str(p) for p in e['loc']) or 'option'}: "
            f"{e['msg'].removeprefix('Value error, ')}"
            for e in err.errors()
        )
        raise ConfigError(problems) from None
    return cfg.model_copy(update={"montecarlo": section})


@app.command()
def montecarlo(
    config: ConfigArg = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Output directory (default: results/NAME-montecarlo)."),
    ] = None,
    trajectories: Annotated[
        int | None, typer.Option("--trajectories", min=1, help="Number of start/goal pairs.")
    ] = None,
    workers: Annotated[
        str | None,
        typer.Option(
            "--workers",
            metavar="N|auto",
            help="Parallel worker processes; auto: as many as pay for their start-up.",
        ),
    ] = None,
    backend: Annotated[
        str | None, typer.Option("--backend", help="loky (local processes) or dask.")
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            metavar="ADDRESS",
            help="Dask scheduler, e.g. tcp://10.0.0.5:8786 (implies --backend dask).",
        ),
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the interrupted run stored in --out.")
    ] = False,
    seed: SeedOpt = None,
) -> None:
    """Random start/goal study: every pair through the solve pipeline, results in --out.

    Defaults come from the scenario's `montecarlo:` section.
    Example: hpfcan montecarlo configs/paper-cluttered.yaml --out results/mc --workers 2
    """
    from hpfcan.scenario.config import load_config
    from hpfcan.study.montecarlo import run_montecarlo
    from hpfcan.study.report import pooled_from_trajectories

    try:
        cfg = load_config(config, seed=seed)
        cfg = _montecarlo_overrides(
            cfg,
            trajectories=trajectories,
            workers=int(workers) if workers and workers.isdecimal() else workers,
            backend=backend,
            scheduler=scheduler,
        )
        cfg = _plan_resources(
            cfg, "montecarlo", geodesic="geodesic" in cfg.montecarlo.extra_methods
        ).cfg
        out_dir = out or Path("results") / f"{cfg.name}-montecarlo"
        outcome = run_montecarlo(cfg, out_dir, resume=resume)
    except HpfcanError as err:
        _fail(err)
    except OSError as err:
        _fail(err, "; the finished chunks are kept: continue with the same command and --resume")
    except KeyboardInterrupt:
        _interrupted(
            f"the finished chunks are saved in {out or 'the output directory'}; continue with "
            "the same command and --resume"
        )
    manifest = outcome.manifest
    timings = manifest["timings_s"]
    table = outcome.trajectories
    typer.echo(
        f"{manifest['trajectories']} trajectories x {len(manifest['methods'])} methods "
        f"({', '.join(manifest['methods'])}) on {manifest['backend']}, "
        f"{manifest['workers']} worker(s): computed {manifest['computed_trajectories']}, "
        f"reused {manifest['reused_trajectories']}, {timings['total_s']:.1f} s"
    )
    counts = table.pivot_table(
        index="method",
        columns="status",
        values="trajectory_id",
        aggfunc="count",
        fill_value=0,
        sort=False,
    )
    pooled = pooled_from_trajectories(table).reindex(counts.index)
    counts["DCZ share (reached)"] = pooled.map(
        lambda v: "n/a" if math.isnan(v) else f"{100 * v:.1f} %"  # NaN: no reached path
    )
    typer.echo(counts.to_string())
    for note in manifest.get("notes", []):
        typer.echo(f"note: {note}")
    typer.echo(f"wrote {outcome.out_dir}/; figures and report: hpfcan plot {outcome.out_dir}")


@app.command()
def plot(
    directory: Annotated[
        Path, typer.Argument(metavar="DIR", help="Output directory of solve or montecarlo.")
    ],
    figures: FiguresOpt = "png,pdf",
) -> None:
    """Figures (the SNR distribution of Fig. 5, pair-by-pair comparisons) and report.md.

    Example: hpfcan plot results/paper-cluttered-montecarlo
    """
    from hpfcan.study.report import run_plot
    from hpfcan.study.team_report import is_team_result, run_team_plot

    try:
        team = is_team_result(directory)
        job = run_team_plot if team else run_plot
        outcome = job(directory, formats=figures)
    except (HpfcanError, OSError) as err:
        _fail(err)
    except KeyboardInterrupt:
        _interrupted("the figures and report may be incomplete; run hpfcan plot again")
    typer.echo(outcome.table)
    if outcome.paired_lines:
        typer.echo("the price of ignoring the others:" if team else "pair by pair:")
    for line in outcome.paired_lines:
        typer.echo(f"  {line.removeprefix('- ')}")
    for path in [*outcome.figures, outcome.report_path]:
        typer.echo(f"wrote {path}")


@app.command()
def calibrate(
    condition: Annotated[Condition, typer.Option("--condition", help="Propagation condition.")],
    drops: Annotated[
        int,
        typer.Option(
            "--drops", min=1, max=100_000, help="Number of independent drops (about 23 kB each)."
        ),
    ],
    out: Annotated[Path, typer.Option("--out", help="Output directory.")],
    seed: Annotated[
        int, typer.Option("--seed", min=0, max=2**63 - 1, help="Seed of the drops.")
    ] = 2016,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace a non-empty output directory.")
    ] = False,
) -> None:
    """Draw independent WINNER II A1 drops and compare their statistics with the tables.

    Writes OUT/calibration.parquet, OUT/calibration.md and OUT/figures/calibration-cdf.{pdf,png}.

    Example: hpfcan calibrate --condition nlos --drops 2000 --out results/calibration-nlos
    """
    from hpfcan.study.calibrate import run_calibration

    try:
        outcome = run_calibration(condition.value, drops, seed, out, overwrite=overwrite)
    except (HpfcanError, OSError) as err:
        _fail(err)
    except KeyboardInterrupt:
        _interrupted("nothing was written; the output directory is as it was")
    typer.echo(
        f"wrote {outcome.out_dir}/ ({drops} {condition.value.upper()} drops) in "
        f"{outcome.elapsed_s:.2f} s; statistics in {outcome.out_dir / 'calibration.md'}"
    )


def main() -> None:
    """Entry point of the `hpfcan` console script."""
    app()
