"""`make paper`: run every study in ``experiments/`` and write ``experiments/REPORT.md``.

Each study lives in ``experiments/<name>/``: its scenario (``config.yaml``), a README
(question, command, measured answer) and ``study.py`` (what it runs and the claims it tests,
see ``studylib.py``). This runner finds the studies, runs them in order (outputs into
``experiments/<name>/out/``, git-ignored), copies the figures the report shows into
``experiments/figures/``, refreshes the "Measured answer" section of every study README and
writes the one-page ``experiments/REPORT.md``: each figure, the paper's claim next to the
measured number, and a one-line verdict (reproduced / differs / refuted).

Usage: ``python experiments/paper.py [--only NAME ...] [--quick] [--report]`` (``--quick`` runs
the Monte-Carlo studies with fewer trajectories, for a smoke test; the report says so). Every
study also saves what it found in ``experiments/<name>/out/result.json``; ``--report`` writes
REPORT.md from those files without running anything, so studies can run in separate processes
(``--only``) and be reported together (a study without a saved result keeps its section of the
previous REPORT.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import os
import re
import shutil
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import NamedTuple

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # the studies import studylib

from studylib import Finding, Options, StudyResult  # noqa: E402

FIGURES = HERE / "figures"
ANSWER_MARK = "## Measured answer"


def _copy_figures(result: StudyResult) -> list[Path]:
    FIGURES.mkdir(exist_ok=True)
    copies = []
    for figure in result.figures:
        target = FIGURES / f"{result.name}-{figure.stem}.png"
        shutil.copyfile(figure, target)
        copies.append(target)
    return copies


def _findings_table(result: StudyResult) -> str:
    lines = ["| paper's claim | measured | verdict |", "| --- | --- | --- |"]
    for f in result.findings:
        claim, measured = (text.replace("|", "\\|") for text in (f.claim, f.measured))
        lines.append(f"| {claim} | {measured} | **{f.verdict}** |")
    return "\n".join(lines)


def _update_readme(result: StudyResult, figures: list[Path]) -> None:
    readme = HERE / result.name / "README.md"
    text = readme.read_text(encoding="utf-8")
    head = text.split(ANSWER_MARK)[0].rstrip()
    body = [ANSWER_MARK, "", "(written by `make paper`)", "", _findings_table(result), ""]
    body += [f"![{f.stem}](../figures/{f.name})" for f in figures]
    body += ["", *result.notes] if result.notes else []
    readme.write_text(head + "\n\n" + "\n".join(body).rstrip() + "\n", encoding="utf-8")


def _report(results: list[StudyResult], opts: Options, total_s: float) -> str:
    from hpfcan._version import __version__

    lines = [
        "# hpfcan: reproducing Afzal & Masoud, communication-aware HPF navigation",
        "",
        f"Written by `make paper` (hpfcan {__version__}, {total_s / 60:.1f} min of study time on "
        f"this machine{', QUICK mode: reduced Monte-Carlo sizes' if opts.quick else ''}). "
        "Each section: the figure, the paper's claim, what hpfcan measured and a verdict "
        "(reproduced / differs / refuted; 'holds' marks a check of our own). Study folders hold "
        "the scenario and the command; the numbers come from the runs of this report.",
        "",
        "| study | verdicts |",
        "| --- | --- |",
    ]
    for r in results:
        lines.append(
            f"| [{r.title}](#{r.name}) | " + ", ".join(f.verdict for f in r.findings) + " |"
        )
    for r in results:
        lines += [
            "",
            f'<a id="{r.name}"></a>',
            f"## {r.title}",
            "",
            f"Study: [`experiments/{r.name}/`]({r.name}/README.md), {r.seconds:.0f} s.",
            "",
        ]
        lines.append(_findings_table(r))
        lines.append("")
        lines += [f"![{f.stem}](figures/{r.name}-{f.stem}.png)" for f in r.figures]
        if r.notes:
            lines += ["", *r.notes]
    return "\n".join(lines) + "\n"


def _result_path(name: str) -> Path:
    return HERE / name / "out" / "result.json"


def _save_result(result: StudyResult, opts: Options) -> None:
    data = {**dataclasses.asdict(result), "quick": opts.quick}
    # relative to experiments/, so that a saved result names no folder outside the repository
    data["figures"] = [os.path.relpath(Path(f).resolve(), HERE) for f in result.figures]
    path = _result_path(result.name)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def _load_result(name: str) -> tuple[StudyResult, bool]:
    data = json.loads(_result_path(name).read_text(encoding="utf-8"))
    quick = data.pop("quick")
    data["findings"] = [Finding(**f) for f in data["findings"]]
    data["figures"] = [HERE / f for f in data["figures"]]  # an absolute path stays as it is
    return StudyResult(**data), quick


class _Section(NamedTuple):
    """One study's part of REPORT.md: its row of the summary table, its section, its time."""

    row: str
    text: str
    seconds: float


def _report_sections_of(text: str) -> dict[str, _Section]:
    """The studies' sections of a report written by :func:`_report`, by study name."""
    rows = {
        m.group(1): m.group(0)
        for m in re.finditer(r"^\| \[.*?\]\(#([\w-]+)\) \|.*$", text, re.MULTILINE)
    }
    parts = re.split(r'\n(?=\n<a id="[\w-]+"></a>\n)', text)
    sections = {}
    for part in parts[1:]:
        name = re.search(r'<a id="([\w-]+)"></a>', part).group(1)
        took = re.search(r"Study: \[.*?\]\(.*?\), (\d+) s\.", part)
        sections[name] = _Section(
            rows[name], part.rstrip("\n"), float(took.group(1)) if took else 0
        )
    return sections


def _report_sections(path: Path) -> dict[str, _Section]:
    """:func:`_report_sections_of` the report at `path` (none when there is no report)."""
    return _report_sections_of(path.read_text(encoding="utf-8")) if path.is_file() else {}


def discover_studies() -> dict[str, ModuleType]:
    """Every ``experiments/<name>/study.py``, in the order of their ``RANK``."""
    modules = {}
    for path in sorted(HERE.glob("*/study.py")):
        spec = importlib.util.spec_from_file_location(f"study_{path.parent.name}", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        modules[path.parent.name] = module
    return dict(sorted(modules.items(), key=lambda item: item[1].RANK))


def main(argv: list[str] | None = None) -> int:
    studies = discover_studies()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(studies), help="run these studies")
    parser.add_argument("--quick", action="store_true", help="reduced Monte-Carlo sizes")
    parser.add_argument(
        "--report", action="store_true", help="write REPORT.md from the saved study results"
    )
    args = parser.parse_args(argv)
    if args.report:
        saved = [name for name in studies if _result_path(name).is_file()]
        kept = _report_sections(HERE / "REPORT.md")
        missing = [name for name in studies if name not in saved and name not in kept]
        if missing:
            parser.error(f"no saved result for {', '.join(missing)}: run them with --only first")
        loaded = {name: _load_result(name) for name in saved}
        opts = Options(quick=any(quick for _, quick in loaded.values()))
        fresh = _report([result for result, _ in loaded.values()], opts, 0.0)
        fresh_sections = _report_sections_of(fresh)
        sections = [fresh_sections[n] if n in loaded else kept[n] for n in studies]
        total = sum(section.seconds for section in sections)
        head = _report([], opts, total).rstrip("\n")
        rows = [section.row for section in sections]
        body = "\n".join([head, *rows, *(section.text for section in sections)]) + "\n"
        (HERE / "REPORT.md").write_text(body, encoding="utf-8")
        old = ", ".join(n for n in studies if n not in loaded)
        print(
            f"[paper] wrote {HERE / 'REPORT.md'} from the saved results"
            + (f" (kept the sections of {old} from the previous report)" if old else "")
        )
        return 0
    opts = Options(quick=args.quick)
    names = args.only or list(studies)
    if not args.only and FIGURES.exists():
        shutil.rmtree(FIGURES)  # a full run rewrites every figure the report shows
    results = []
    t0 = time.perf_counter()
    for name in names:
        t_study = time.perf_counter()
        print(f"[paper] {name} ...", flush=True)
        result = studies[name].run(opts)
        result.seconds = time.perf_counter() - t_study
        figures = _copy_figures(result)
        _update_readme(result, figures)
        _save_result(result, opts)
        for finding in result.findings:
            print(f"    {finding.verdict:>10}: {finding.measured}", flush=True)
        results.append(result)
    total = time.perf_counter() - t0
    if not args.only:
        (HERE / "REPORT.md").write_text(_report(results, opts, total), encoding="utf-8")
        print(f"[paper] wrote {HERE / 'REPORT.md'} in {total:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
