"""Shared fixtures: seeded RNG, scenario files on disk, a CLI runner with a fixed width."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import settings
from typer.testing import CliRunner

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "configs"

# CI runs the property tests on a fixed set of examples (no flakes); local runs explore anew.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


@pytest.fixture
def runner():
    return CliRunner(env={"COLUMNS": "120", "NO_COLOR": "1"})


@pytest.fixture
def smoke_data():
    """The smoke scenario as a plain dict, for tests that break one field."""
    return yaml.safe_load((CONFIGS / "smoke.yaml").read_text())


@pytest.fixture
def write_yaml(tmp_path):
    """Write a dict (or raw text) as a scenario file and return its path."""

    def write(data, name: str = "scenario.yaml") -> Path:
        path = tmp_path / name
        text = data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False)
        path.write_text(text)
        return path

    return write
