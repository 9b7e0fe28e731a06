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

# Property tests (hypothesis) give the same verdict on every run of every machine: the suite's
# profile draws a fixed set of examples (derandomize) and keeps no example database, so a
# failure found once (by `make explore`, say) never lingers in a `.hypothesis/` folder to turn a
# later `make test` red. `make explore` (HYPOTHESIS_PROFILE=explore) draws many fresh random
# examples; it prints the `@reproduce_failure` blob of any failure, to be pinned as an `@example`.
settings.register_profile(
    "suite", max_examples=30, derandomize=True, database=None, print_blob=True
)
settings.register_profile(
    "explore", max_examples=1000, derandomize=False, database=None, print_blob=True
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "suite"))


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


@pytest.fixture(autouse=True)
def _fresh_loky_workers():
    """Each test that starts joblib's reusable loky workers also stops them.

    A later test would otherwise reuse processes that sat idle through the tests in between,
    with loky's idle timeout and memory baseline from another test: tests stay independent.
    """
    yield
    from joblib.externals.loky import reusable_executor

    if reusable_executor._executor is not None:
        reusable_executor._executor.shutdown(wait=True, kill_workers=True)
        reusable_executor._executor = None
