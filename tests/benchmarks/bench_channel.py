"""Channel-map timings: the WINNER II A1 map of a 10 m x 10 m room at 0.025 m, 4 antennas.

Run with `make bench` (pytest-benchmark). The target is seconds, not minutes.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from hpfcan.radio.channel import compute_channel_map
from hpfcan.scenario.config import load_config_text
from hpfcan.scenario.workspace import build_workspace


def _paper_room(**channel):
    data = {
        "name": "bench-winner",
        "seed": 1,
        "workspace": {
            "size_m": [10.0, 10.0],
            "resolution_m": 0.025,
            "obstacles": [
                {"shape": "rectangle", "min_m": [1.0, 2.0], "max_m": [4.0, 2.6], "loss_db": 12},
                {"shape": "rectangle", "min_m": [4.4, 4.6], "max_m": [5.6, 5.4], "loss_db": 12},
                {"shape": "circle", "center_m": [7.0, 7.0], "radius_m": 0.5, "loss_db": 5},
            ],
        },
        "base_station": {"position_m": [5.0, 0.0], "antennas": 4},
        "channel": {"model": "winner2_a1", **channel},
        "agent": {"start_m": [1.0, 9.0], "goal_m": [9.0, 9.0]},
    }
    cfg = load_config_text(yaml.safe_dump(data))
    return cfg, build_workspace(cfg.workspace)


@pytest.mark.parametrize(
    "channel",
    [{}, {"plan_map": "local_mean"}, {"consistency": "independent"}],
    ids=["spatial", "spatial-local-mean", "independent"],
)
def test_winner_map_10m_at_25mm(benchmark, channel):
    cfg, ws = _paper_room(**channel)
    result = benchmark.pedantic(compute_channel_map, args=(cfg, ws), rounds=3, iterations=1)
    assert result.h.shape == (400, 400, 4)


def test_exact_snr_along_a_path(benchmark):
    """SNR of a 15 m path sampled every 5 cm (300 points), evaluated exactly from h."""
    cfg, ws = _paper_room()
    channel = compute_channel_map(cfg, ws)
    t = np.linspace(0, 1, 300)[:, None]
    path = (1 - t) * np.array([1.0, 9.0]) + t * np.array([9.0, 9.0])
    path[:, 1] -= 6 * np.sin(np.pi * t[:, 0])
    snr = benchmark(channel.sample_snr_db, path, "zf")
    assert snr.shape == (300,)
