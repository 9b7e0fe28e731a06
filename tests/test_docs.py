"""The documentation is self-contained: nothing points outside the repository."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Where the project's own text lives (tests may name the forbidden path to check for it).
DOCUMENTED = ("README.md", "docs", "hpfcan", "experiments")
TEXT_SUFFIXES = {".md", ".py", ".yaml", ".yml", ".txt", ".toml"}
_LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def _text_files():
    for entry in DOCUMENTED:
        path = ROOT / entry
        candidates = [path] if path.is_file() else sorted(path.rglob("*"))
        for file in candidates:
            if file.is_file() and file.suffix in TEXT_SUFFIXES and "out" not in file.parts:
                yield file


def test_nothing_points_outside_the_repository():
    offenders = [
        f"{file.relative_to(ROOT)}:{number}"
        for file in _text_files()
        for number, line in enumerate(file.read_text(encoding="utf-8").splitlines(), 1)
        if "../shared" in line or "/work/shared" in line
    ]
    assert not offenders, f"references outside the repository: {offenders}"


@pytest.mark.parametrize(
    "page", ["README.md", *sorted(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md"))]
)
def test_relative_links_resolve_inside_the_repository(page):
    path = ROOT / page
    for target in _LINK.findall(path.read_text(encoding="utf-8")):
        if re.match(r"[a-z]+://", target):
            continue
        resolved = (path.parent / target).resolve()
        assert resolved.is_relative_to(ROOT), f"{page}: {target} leaves the repository"
        assert resolved.exists(), f"{page}: {target} does not exist"


def _page(name: str) -> str:
    """A docs page with its line breaks folded (titles may wrap)."""
    return " ".join((ROOT / "docs" / name).read_text(encoding="utf-8").split())


def test_docs_cover_the_method_channel_and_controller():
    method = _page("method.md")
    for term in ("GHPF", "rho", "Upsilon", "DCZ", "ZF"):
        assert term in method
    channel = _page("channel-models.md")
    assert "WINNER II Channel Models" in channel and "18.7" in channel and "36.8" in channel
    assert "Law A" in _page("controller.md")
    references = _page("references.md")
    assert "Harmonic potential based communication-aware navigation and beamforming" in references
