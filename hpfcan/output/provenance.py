"""What made an output: the resolved scenario, its hash, the seed, versions and command."""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hpfcan._version import __version__, source_sha256
from hpfcan.scenario.config import ScenarioConfig

__all__ = ["provenance"]


def _versions() -> dict[str, str]:
    import numba
    import pyarrow
    import scipy

    return {
        "hpfcan": __version__,
        "hpfcan_source_sha256": source_sha256(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "pandas": pd.__version__,
        "pyarrow": pyarrow.__version__,
    }


def provenance(cfg: ScenarioConfig) -> dict[str, Any]:
    """Scenario, seed, config hash and library versions: stored with every output.

    ``config`` is the effective scenario (bases and overrides merged, defaults filled in);
    ``overrides`` the command line's ``KEY=VALUE`` list verbatim and ``extends`` the base files
    it was merged from.
    """
    config = cfg.to_dict()
    text = json.dumps(config, sort_keys=True)
    return {
        "scenario": cfg.name,
        "seed": cfg.seed,
        "config_sha256": hashlib.sha256(text.encode()).hexdigest(),
        "config": config,
        "source": cfg.source,
        "extends": list(cfg.bases),
        "overrides": list(cfg.overrides),
        "versions": _versions(),
        "platform": platform.platform(),
        "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    }
