"""Small model scenarios shared by tests, benchmarks and docstrings.

Each function returns a validated :class:`~hpfcan.scenario.config.ScenarioConfig`; keyword overrides
are merged into the corresponding section, e.g. ``empty_room(planner={"start_directions": 36})``.

>>> cfg = empty_room(size_m=(4.0, 3.0), resolution_m=0.1)
>>> cfg.workspace.shape_xy
(40, 30)
"""

from __future__ import annotations

from typing import Any

from hpfcan.scenario.config import ScenarioConfig, parse_config

__all__ = ["scenario", "empty_room", "wall_room", "paper_like_room"]


def scenario(
    size_m=(4.0, 4.0),
    resolution_m: float = 0.05,
    obstacles: list[dict] | None = None,
    start_m=(1.0, 2.0),
    goal_m=(3.0, 2.0),
    bs_m=None,
    **sections: dict[str, Any],
) -> ScenarioConfig:
    """A scenario from a few numbers; `sections` override whole sections' fields."""
    width, _ = size_m
    data: dict[str, Any] = {
        "name": "gallery",
        "seed": 1234,
        "workspace": {
            "size_m": list(size_m),
            "resolution_m": resolution_m,
            "obstacles": obstacles or [],
        },
        "base_station": {"position_m": list(bs_m or (width / 2, 0.0))},
        "agent": {"start_m": list(start_m), "goal_m": list(goal_m)},
    }
    for key, value in sections.items():
        data[key] = {**data.get(key, {}), **value}
    return parse_config(data, source="gallery")


def empty_room(**kwargs) -> ScenarioConfig:
    """No obstacles."""
    return scenario(**kwargs)


def wall_room(**kwargs) -> ScenarioConfig:
    """A 4 m x 4 m room with one heavy wall between start and goal, shadowing the top left."""
    wall = {"shape": "rectangle", "min_m": [1.6, 1.0], "max_m": [2.2, 3.2], "loss_db": 12}
    kwargs.setdefault("obstacles", [wall])
    kwargs.setdefault("start_m", (0.6, 2.8))
    kwargs.setdefault("goal_m", (3.4, 2.8))
    return scenario(**kwargs)


def paper_like_room(resolution_m: float = 0.05, **kwargs) -> ScenarioConfig:
    """A 10 m x 10 m room with the BS at (5, 0) and the obstacles of the issue's example."""
    obstacles = [
        {"shape": "rectangle", "min_m": [1.0, 2.0], "max_m": [4.0, 2.6], "loss_db": 12},
        {"shape": "circle", "center_m": [7.0, 7.0], "radius_m": 0.5, "loss_db": 5},
        {"shape": "polygon", "vertices_m": [[6, 4], [8, 4], [7, 5.5]], "loss_db": 12},
    ]
    kwargs.setdefault("obstacles", obstacles)
    kwargs.setdefault("start_m", (1.0, 9.0))
    kwargs.setdefault("goal_m", (9.0, 9.0))
    return scenario(size_m=(10.0, 10.0), resolution_m=resolution_m, bs_m=(5.0, 0.0), **kwargs)
