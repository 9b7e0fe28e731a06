"""The package's dependency rules: no import cycles, and every subpackage imports only what
its ``__init__`` docstring allows (its ``May import:`` line).

The import graph is read from the source (every ``import`` statement, function-level ones
included; imports under ``if TYPE_CHECKING:`` are annotations only and do not count).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "hpfcan"
#: top-level modules outside any subpackage and what they may import
TOP_LEVEL_RULES = {
    "hpfcan._version": set(),
    "hpfcan.errors": set(),
    "hpfcan.__main__": {"hpfcan.cli"},
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST, package: str) -> set[str]:
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and _is_type_checking(node):
            for inner in node.body:
                for sub in ast.walk(inner):
                    sub._type_only = True  # type: ignore[attr-defined]
    for node in ast.walk(tree):
        if getattr(node, "_type_only", False):
            continue
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            found.add(base)
            # `from hpfcan.x import y` may name a submodule y
            for alias in node.names:
                candidate = f"{base}.{alias.name}"
                if (PACKAGE.parent / Path(*candidate.split("."))).with_suffix(".py").exists() or (
                    PACKAGE.parent / Path(*candidate.split(".")) / "__init__.py"
                ).exists():
                    found.add(candidate)
    return {name for name in found if name == "hpfcan" or name.startswith("hpfcan.")}


def _graph() -> dict[str, set[str]]:
    graph = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        name = _module_name(path)
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        graph[name] = _imports(ast.parse(path.read_text(encoding="utf-8")), package) - {name}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for succ in graph.get(node, ()):
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = []
            while True:
                item = stack.pop()
                on_stack.discard(item)
                component.append(item)
                if item == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return components


def _unit(module: str) -> str:
    """The architectural unit of a module: its first-level subpackage, or itself."""
    parts = module.split(".")
    if len(parts) >= 2 and (PACKAGE / parts[1] / "__init__.py").exists():
        return ".".join(parts[:2])
    return module


def _allowed_imports() -> dict[str, set[str]]:
    rules = {name: set(allowed) for name, allowed in TOP_LEVEL_RULES.items()}
    for init in sorted(PACKAGE.glob("*/__init__.py")):
        unit = _module_name(init)
        doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))) or ""
        match = re.search(r"May import:\s*(.*?)(?:\n\s*\n|$)", doc, flags=re.S)
        assert match, f"{init}: the docstring has no 'May import:' line"
        rules[unit] = {item.strip() for item in match.group(1).replace("\n", " ").split(",")}
    return rules


def test_the_import_graph_of_hpfcan_has_no_cycle():
    graph = _graph()
    assert len(graph) > 30
    assert _cycles(graph) == []


def test_cycle_detection_finds_a_planted_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c"]]


def test_every_subpackage_imports_only_what_its_docstring_allows():
    rules = _allowed_imports()
    assert {"hpfcan.scenario", "hpfcan.radio", "hpfcan.planning", "hpfcan.pipeline"} <= set(rules)
    violations = []
    for module, imported in _graph().items():
        unit = _unit(module)
        if unit not in rules:  # hpfcan/__init__ and the CLI: the top of the stack
            continue
        for target in imported:
            target_unit = _unit(target)
            if target_unit != unit and target_unit not in rules[unit]:
                violations.append(f"{module} imports {target}")
    assert violations == []


def test_the_allowed_imports_between_subpackages_form_no_cycle():
    rules = _allowed_imports()
    assert _cycles({unit: allowed & set(rules) for unit, allowed in rules.items()}) == []


def test_dispatchers_never_import_what_plugs_into_them():
    graph = _graph()
    assert not {m for m in graph["hpfcan.radio.channel"] if m.startswith("hpfcan.radio.models")}
    for module in ("hpfcan.pipeline.context", "hpfcan.pipeline.methods", "hpfcan.pipeline.pair"):
        assert not {m for m in graph[module] if m.startswith(("hpfcan.methods", "hpfcan.robot"))}


def test_a_channel_model_plugs_in_by_registering(monkeypatch):
    from hpfcan.radio import channel
    from hpfcan.radio.models.geometric import geometric_channel
    from hpfcan.scenario.gallery import empty_room
    from hpfcan.scenario.workspace import build_workspace

    cfg = empty_room(resolution_m=0.2)
    ws = build_workspace(cfg.workspace)

    def attenuated(cfg, ws):
        arrays = geometric_channel(cfg, ws, "log_distance")
        return {**arrays, "h": arrays["h"] * 10 ** (-3 / 20)}

    monkeypatch.setitem(channel.CHANNEL_MODELS, "log_distance", attenuated)
    shifted = channel.compute_channel_map(cfg, ws)
    monkeypatch.undo()
    reference = channel.compute_channel_map(cfg, ws)
    np.testing.assert_allclose(shifted.snr_db, reference.snr_db - 3.0, atol=1e-9)
    with pytest.raises(ValueError, match="registered twice"):
        channel.register_channel_model("log_distance", attenuated)


def test_every_configurable_channel_model_and_extra_method_is_registered():
    import typing

    import hpfcan.methods
    from hpfcan.pipeline.methods import EXTRA_METHODS
    from hpfcan.radio.channel import CHANNEL_MODELS
    from hpfcan.scenario.config import ChannelConfig, CsiConfig, MonteCarloConfig

    models = typing.get_args(ChannelConfig.model_fields["model"].annotation)
    assert set(models) == set(CHANNEL_MODELS)
    names = set()
    for field in (
        MonteCarloConfig.model_fields["extra_methods"],
        CsiConfig.model_fields["methods"],
    ):
        names |= {
            arg for inner in typing.get_args(field.annotation) for arg in typing.get_args(inner)
        }
    assert names == set(EXTRA_METHODS) == set(hpfcan.methods.EXTRA_METHODS)


def test_every_experiment_folder_declares_a_study_the_runner_finds():
    import importlib.util
    import sys

    experiments = PACKAGE.parent / "experiments"
    spec = importlib.util.spec_from_file_location("paper_runner", experiments / "paper.py")
    runner = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(runner)
        studies = runner.discover_studies()
    finally:
        sys.path.remove(str(experiments))
    folders = {p.parent.name for p in experiments.glob("*/config.yaml")}
    assert set(studies) == folders
    ranks = [module.RANK for module in studies.values()]
    assert ranks == sorted(ranks) and len(set(ranks)) == len(ranks)
    assert all(callable(module.run) for module in studies.values())
