"""Tiny scenarios for the Monte-Carlo and report tests (imported by several test modules)."""

from __future__ import annotations

from pathlib import Path

import yaml

from hpfcan.scenario.config import ScenarioConfig, load_config_text

#: A 3 m x 2 m room at 0.1 m (600 cells) with one 12 dB wall charged on top of the NLOS fit
#: (``wall_rule: every_wall``); the -58 dBm noise floor puts the wall's shadow below 0 dB, so
#: every method has DCZ samples to count.
TINY_SCENARIO = {
    "name": "tiny",
    "seed": 11,
    "workspace": {
        "size_m": [3.0, 2.0],
        "resolution_m": 0.1,
        "obstacles": [
            {"shape": "rectangle", "min_m": [1.4, 0.4], "max_m": [1.6, 1.5], "loss_db": 12}
        ],
    },
    "base_station": {"position_m": [0.6, 0.0]},
    "radio": {"noise_power_dbm": -58.0},
    "channel": {"wall_rule": "every_wall"},
    "agent": {"start_m": [0.3, 1.0], "goal_m": [2.7, 1.0]},
    "montecarlo": {"trajectories": 40, "workers": 1, "min_separation_m": 0.5, "chunk_size": 8},
}


def tiny_config(**montecarlo) -> ScenarioConfig:
    """The tiny scenario with `montecarlo` fields overridden."""
    data = {**TINY_SCENARIO, "montecarlo": {**TINY_SCENARIO["montecarlo"], **montecarlo}}
    return load_config_text(yaml.safe_dump(data), source="<tiny>")


def write_tiny_config(path: Path, **montecarlo) -> Path:
    """Write the tiny scenario (with overrides) as a YAML file; return its path."""
    data = {**TINY_SCENARIO, "montecarlo": {**TINY_SCENARIO["montecarlo"], **montecarlo}}
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path
