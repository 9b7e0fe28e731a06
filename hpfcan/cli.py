"""Command-line interface. This module is the single place that turns an
:class:`~hpfcan.errors.HpfcanError` or an :class:`OSError` (full disk, read-only folder, a
name too long, ...) into one ``error: ...`` line on stderr and exit code 1, and a Ctrl-C
into one ``interrupted: ...`` line and exit code 130.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from hpfcan.errors import ConfigError, HpfcanError, os_error_message

app = typer.Typer(
    add_completion=False,
    pretty_exceptions_show_locals=False,
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
    help=(
        "hpfcan: communication-aware navigation with harmonic potential fields.\n\n"
        "Example: hpfcan solve configs/paper-cluttered.yaml --out results/demo"
    ),
)

ConfigArg = Annotated[
    Path | None,
    typer.Argument(help="Scenario YAML file (default: the shipped configs/paper-cluttered.yaml)."),
]
OverridesArg = Annotated[
    list[str] | None,
    typer.Argument(
        metavar="KEY=VALUE",
        help="Overrides laid over the scenario, e.g. planner.gamma_floor_db=-20 "
        "montecarlo.extra_methods=\\[geodesic] (dotted keys, YAML values; null removes a key).",
        show_default=False,
    ),
]
SeedOpt = Annotated[
    int | None, typer.Option("--seed", help="Override the scenario's seed (non-negative).")
]


def _flag(name: str, help: str):
    """A boolean option shown and accepted as ``--name/--no-name``."""
    return typer.Option(f"--{name}/--no-{name}", help=help, metavar="")


def _show_version(value: bool) -> None:
    if value:
        from hpfcan._version import __version__

        typer.echo(f"hpfcan {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_show_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """hpfcan: communication-aware navigation with harmonic potential fields."""


def _load(config: Path | None, overrides: list[str] | None, seed: int | None = None, announce=True):
    """The scenario of a command: `config` (default: the shipped one, announced unless
    `announce` is false) with its `overrides`; a first argument ``KEY=VALUE`` that is no file
    is an override of the default.
    """
    from hpfcan.scenario.config import default_config_path, load_config

    overrides = list(overrides or [])
    if config is not None and "=" in config.name and not config.exists():
        overrides.insert(0, str(config))
        config = None
    if seed is not None and any(o.partition("=")[0].strip() == "seed" for o in overrides):
        raise ConfigError("the seed is given twice (--seed and seed=...); give it once")
    if config is None and announce:
        typer.echo(f"running the shipped default scenario {default_config_path().name}")
    return load_config(config, seed=seed, overrides=overrides)


def _first_run_note() -> None:
    """Say once per machine (numba cache) that the first run compiles the path tracer."""
    from hpfcan.planning.trajectory import jit_cache_is_warm

    if not jit_cache_is_warm():
        typer.echo("note: first run: numba compiles the path tracer once (tens of seconds)")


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


#: Console columns of the per-method summary of `hpfcan solve`: (column, name, unit, format).
#: The full table (mean CSE, rho on S, ...) is in summary.parquet; these fit 80 columns.
SUMMARY_CONSOLE = (
    ("method", "method", "", "{}"),
    ("status", "status", "", "{}"),
    ("length_m", "length", "[m]", "{:.2f}"),
    ("mean_snr_db", "mean SNR", "[dB]", "{:.2f}"),
    ("min_snr_db", "min SNR", "[dB]", "{:.2f}"),
    ("dcz_percent", "DCZ", "[%]", "{:.1f}"),
    ("upsilon", "Upsilon", "[m/(b/s/Hz)]", "{:.4g}"),
    ("clearance_m", "clear.", "[m]", "{:.3f}"),
)


def _format_summary(summary) -> str:
    from hpfcan.output.console import text_table

    frame = summary.assign(dcz_percent=100 * summary["dcz_fraction"])
    rows = frame[[key for key, *_ in SUMMARY_CONSOLE]].to_dict("records")
    return text_table(rows, SUMMARY_CONSOLE)


def _note_line(note: str) -> str:
    return note if note.startswith("warning:") else f"note: {note}"


def _echo_wrapped(text: str, indent: str = "  ") -> None:
    """A line of prose wrapped to the terminal width (at most 100 columns), indented after."""
    import shutil
    import textwrap

    width = max(40, min(shutil.get_terminal_size((100, 24)).columns, 100))
    typer.echo(textwrap.fill(text, width=width, subsequent_indent=indent, break_on_hyphens=False))


def _floor_line(ctx) -> str:
    return (
        f"conductivity floor {ctx.gamma_floor_db:.1f} dB (planner.gamma_floor_db = "
        f"{ctx.cfg.planner.gamma_floor_db}): {100 * ctx.floor_share:.1f} % of the free cells "
        "at or below it"
    )


@app.command()
def solve(
    config: ConfigArg = None,
    overrides: OverridesArg = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output directory (default: results/NAME-solve).")
    ] = None,
    seed: SeedOpt = None,
    overwrite: Annotated[
        bool, _flag("overwrite", "Replace a non-empty output directory hpfcan wrote.")
    ] = False,
    figures: FiguresOpt = "png",
    no_figures: Annotated[
        bool,
        typer.Option("--no-figures", help="Skip the figures (same as --figures none).", metavar=""),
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

    Example: hpfcan solve configs/paper-cluttered.yaml planner.gamma_floor_db=-20 --out
    results/demo --overwrite
    """
    import warnings

    from hpfcan.study.solve import run_solve
    from hpfcan.study.team_solve import run_team_solve

    formats = () if no_figures else figures
    try:
        cfg = _load(config, overrides, seed)
        _first_run_note()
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
    _echo_wrapped(ctx.channel.summary())
    _echo_wrapped(_floor_line(ctx))
    typer.echo(_format_summary(outcome.summary))
    typer.echo("(every column, mean CSE and rho on S too: summary.parquet)")
    _echo_wrapped(outcome.pair.extras["aware_robot"].summary())
    for note in outcome.notes:
        _echo_wrapped(_note_line(note))
    total = sum(outcome.timings_s.values())
    typer.echo(f"wrote {outcome.out_dir}/ in {total:.2f} s")


def _echo_team(outcome) -> None:
    """The console summary of a multi-robot solve: one line per robot and method."""
    ctx = outcome.context
    typer.echo(ctx.workspace.summary())
    _echo_wrapped(ctx.channel.summary())
    from hpfcan.output.console import text_table

    table = outcome.agents.assign(dcz_percent=100 * outcome.agents["dcz_fraction"])
    columns = (
        ("agent", "robot", "", "{}"),
        ("method", "method", "", "{}"),
        ("status", "status", "", "{}"),
        ("length_m", "length", "[m]", "{:.2f}"),
        ("arrival_s", "arrival", "[s]", "{:.2f}"),
        ("mean_sinr_db", "mean SINR", "[dB]", "{:.2f}"),
        ("dcz_percent", "DCZ", "[%]", "{:.1f}"),
        ("mean_rate_bps_hz", "rate", "[b/s/Hz]", "{:.2f}"),
        ("branches", "branches", "", "{}"),
    )
    typer.echo(text_table(table[[c[0] for c in columns]].to_dict("records"), columns))
    for note in outcome.result.route_notes():
        _echo_wrapped(_note_line(note))
    coupled = outcome.result.coupled
    rounds = ", ".join(f"{j:.1f}" for j in coupled.objective_by_round)
    _echo_wrapped(
        f"coupled planner: joint objective J by round {rounds} (round 0 = independent aware); "
        + ("converged" if coupled.converged else "stopped at the round limit")
    )
    typer.echo(f"wrote {outcome.out_dir}/ in {sum(outcome.timings_s.values()):.2f} s")


@app.command()
def validate(
    config: ConfigArg = None, overrides: OverridesArg = None, seed: SeedOpt = None
) -> None:
    """Check a scenario file (fields, geometry, reachability, memory, input files) without
    running it.

    A map from outside (channel model file) is read and checked as solve reads it (rows,
    columns, coverage, duplicate or missing points, NaN, inf, zero channels), and the share of
    free cells at the conductivity floor is reported.

    Example: hpfcan validate configs/paper-cluttered.yaml workspace.resolution_m=0.1
    """
    import warnings

    from hpfcan.scenario.workspace import build_workspace, check_agent

    try:
        cfg = _load(config, overrides, seed)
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
    typer.echo(f"{cfg.source}: valid scenario '{cfg.name}' (seed {cfg.seed})")
    if cfg.bases:
        typer.echo(f"extends: {', '.join(cfg.bases)}")
    if cfg.overrides:
        typer.echo(f"with overrides: {' '.join(cfg.overrides)}")
    typer.echo(ws.summary())
    typer.echo(f"hpfcan solve {plan.summary()}")
    if ctx is not None:
        _echo_wrapped(ctx.channel.summary())
        _echo_wrapped(_floor_line(ctx))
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
    flags = {"extra_methods": "extra-methods"}
    if "scheduler" in given and "backend" not in given:
        given["backend"] = "dask"  # --scheduler alone means the Dask backend
    try:
        section = MonteCarloConfig.model_validate({**cfg.montecarlo.model_dump(), **given})
    except ValidationError as err:
        problems = "; ".join(
            f"--{flags.get(str(e['loc'][0]), str(e['loc'][0])) if e['loc'] else 'option'}: "
            f"{e['msg'].removeprefix('Value error, ')}"
            for e in err.errors()
        )
        raise ConfigError(problems) from None
    return cfg.model_copy(update={"montecarlo": section})


def _methods_list(value: str | None) -> list[str] | None:
    if value is None:
        return None
    return [name.strip() for name in value.split(",") if name.strip()]


TrajectoriesOpt = Annotated[
    int | None, typer.Option("--trajectories", min=1, help="Number of start/goal pairs.")
]
WorkersOpt = Annotated[
    str | None,
    typer.Option(
        "--workers",
        metavar="N|auto",
        help="Parallel worker processes; auto: as many as pay for their start-up.",
    ),
]
BackendOpt = Annotated[
    str | None, typer.Option("--backend", help="loky (local processes) or dask.")
]
SchedulerOpt = Annotated[
    str | None,
    typer.Option(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler, e.g. tcp://10.0.0.5:8786 (implies --backend dask).",
    ),
]
ExtraMethodsOpt = Annotated[
    str | None,
    typer.Option(
        "--extra-methods",
        metavar="NAME,...",
        help="Extra methods per pair: geodesic, aware_robot or both, comma-separated; "
        "none for none (default: the scenario's montecarlo.extra_methods).",
    ),
]
ResumeOpt = Annotated[bool, _flag("resume", "Continue the interrupted run stored in --out.")]


def _study_config(
    config, overrides, seed, trajectories, workers, backend, scheduler, extra, announce=True
):
    """The scenario of a Monte-Carlo command with its study options laid over it."""
    cfg = _load(config, overrides, seed, announce)
    methods = _methods_list(extra)
    if methods == ["none"]:
        methods = []
    cfg = _montecarlo_overrides(
        cfg,
        trajectories=trajectories,
        workers=int(workers) if workers and workers.isdecimal() else workers,
        backend=backend,
        scheduler=scheduler,
        extra_methods=methods,
    )
    return _plan_resources(
        cfg, "montecarlo", geodesic="geodesic" in cfg.montecarlo.extra_methods
    ).cfg


def _study_table(table) -> str:
    """Trajectories by status and the pooled DCZ share [%] per method, at most 80 columns."""
    from hpfcan.output.console import text_table
    from hpfcan.study.report import pooled_from_trajectories

    counts = table.pivot_table(
        index="method",
        columns="status",
        values="trajectory_id",
        aggfunc="count",
        fill_value=0,
        sort=False,
    )
    pooled = pooled_from_trajectories(table).reindex(counts.index)
    statuses = [str(status) for status in counts.columns]
    rows = [
        {
            "method": method,
            **{s: int(counts.loc[method, s]) for s in statuses},
            "dcz": pooled[method],
        }
        for method in counts.index
    ]
    columns = [
        ("method", "method", "", "{}"),
        *((s, s, "paths", "{}") for s in statuses),
        ("dcz", "DCZ share", "[%]", "{:.1f}"),  # of the reached paths' samples; NaN: none
    ]
    return text_table([{**row, "dcz": 100 * row["dcz"]} for row in rows], columns)


@app.command()
def montecarlo(
    config: ConfigArg = None,
    overrides: OverridesArg = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Output directory (default: results/NAME-montecarlo)."),
    ] = None,
    trajectories: TrajectoriesOpt = None,
    workers: WorkersOpt = None,
    backend: BackendOpt = None,
    scheduler: SchedulerOpt = None,
    extra_methods: ExtraMethodsOpt = None,
    resume: ResumeOpt = False,
    overwrite: Annotated[
        bool,
        _flag(
            "overwrite",
            "Replace a finished run in --out that hpfcan wrote (checked by its marker); it is "
            "removed when the new study starts, after every input was checked.",
        ),
    ] = False,
    seed: SeedOpt = None,
) -> None:
    """Random start/goal study: every pair through the solve pipeline, results in --out.

    Defaults come from the scenario's `montecarlo:` section.
    Example: hpfcan montecarlo configs/paper-cluttered.yaml --out results/mc --workers 2
    --extra-methods geodesic,aware_robot
    """
    from hpfcan.study.montecarlo import run_montecarlo

    try:
        if resume and overwrite:
            raise ConfigError(
                "--resume continues the run in --out, --overwrite replaces it: give one"
            )
        cfg = _study_config(
            config, overrides, seed, trajectories, workers, backend, scheduler, extra_methods
        )
        _first_run_note()
        out_dir = out or Path("results") / f"{cfg.name}-montecarlo"
        outcome = run_montecarlo(cfg, out_dir, resume=resume, overwrite=overwrite)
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
    # a complete run found by --resume is returned as stored: this session computed nothing
    computed = manifest["computed_trajectories"] if outcome.computed_chunks else 0
    _echo_wrapped(
        f"{manifest['trajectories']} trajectories x {len(manifest['methods'])} methods "
        f"({', '.join(manifest['methods'])}) on {manifest['backend']}, "
        f"{manifest['workers']} worker(s): computed {computed}, "
        f"reused {manifest['trajectories'] - computed}, {timings['total_s']:.1f} s"
    )
    typer.echo(_study_table(outcome.trajectories))
    for note in manifest.get("notes", []):
        typer.echo(f"note: {note}")
    typer.echo(f"wrote {outcome.out_dir}/; figures and report: hpfcan plot {outcome.out_dir}")


@app.command()
def sweep(
    config: ConfigArg = None,
    overrides: OverridesArg = None,
    param: Annotated[
        list[str],
        typer.Option(
            "--param",
            metavar="KEY=V1,V2,...",
            help="The key to sweep and its values (YAML each; commas inside [] kept).",
        ),
    ] = ...,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Output directory (default: results/NAME-sweep-KEY)."),
    ] = None,
    trajectories: TrajectoriesOpt = None,
    workers: WorkersOpt = None,
    backend: BackendOpt = None,
    scheduler: SchedulerOpt = None,
    extra_methods: ExtraMethodsOpt = None,
    resume: ResumeOpt = False,
    figures: FiguresOpt = "png,pdf",
    seed: SeedOpt = None,
) -> None:
    """One Monte-Carlo study per value of a scenario key, one combined table and figure.

    Every value runs with the scenario's seed, so the start/goal pairs are the same for every
    value (when the key leaves the room as it is) and the differences are paired.
    Example: hpfcan sweep configs/smoke.yaml --param radio.noise_power_dbm=-80,-70,-60
    --out results/noise --trajectories 20
    """
    from hpfcan.study.sweep import SweepPoint, format_sweep_table, parse_param, run_sweep

    try:
        if len(param) > 1:
            raise ConfigError(
                "--param: give one key per sweep (a grid of several keys is not supported); "
                "for a second key run one sweep per value, with KEY=VALUE after CONFIG"
            )
        key, values = parse_param(param[0])
        points = [
            SweepPoint(
                value,
                _study_config(
                    config,
                    [*(overrides or []), f"{key}={value}"],
                    seed,
                    trajectories,
                    workers,
                    backend,
                    scheduler,
                    extra_methods,
                    announce=k == 0,
                ),
            )
            for k, value in enumerate(values)
        ]
        _first_run_note()
        out_dir = out or Path("results") / f"{points[0].cfg.name}-sweep-{key}"
        outcome = run_sweep(key, points, out_dir, resume=resume, formats=figures)
    except HpfcanError as err:
        _fail(err)
    except OSError as err:
        _fail(err, "; the finished studies are kept: continue with the same command and --resume")
    except KeyboardInterrupt:
        _interrupted(
            f"the finished chunks are saved in {out or 'the output directory'}; continue with "
            "the same command and --resume"
        )
    for value, study in zip(values, outcome.studies, strict=True):
        typer.echo(
            f"{key}={value}: {study.manifest['trajectories']} trajectories, "
            f"{study.computed_chunks} chunk(s) computed, {study.reused_chunks} reused"
        )
    typer.echo(format_sweep_table(outcome.table))
    for path in outcome.files:
        typer.echo(f"wrote {path}")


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
        _echo_wrapped(f"  {line.removeprefix('- ')}", indent="    ")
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
        bool, _flag("overwrite", "Replace a non-empty output directory hpfcan wrote.")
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
