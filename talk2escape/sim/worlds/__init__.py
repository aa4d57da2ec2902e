"""World registry: ``make_world(WorldConfig)`` returns something that can add itself to an MjSpec."""

from __future__ import annotations

from typing import Callable

from talk2escape.config import WorldConfig
from talk2escape.sim.worlds.base import DemoRoom, EmptyWorld, OpenRoom, Pose2D, World
from talk2escape.sim.worlds.house import HouseWorld
from talk2escape.sim.worlds.corridor import CorridorWorld

_REGISTRY: dict[str, Callable[[WorldConfig], World]] = {
    "empty": lambda cfg: EmptyWorld(),
    "demo_room": lambda cfg: DemoRoom(),
    "open_room": lambda cfg: OpenRoom(),
    "house": lambda cfg: HouseWorld(seed=cfg.seed),
    "corridor": lambda cfg: CorridorWorld(),
}


def register_world(name: str, factory: Callable[[WorldConfig], World]) -> None:
    _REGISTRY[name] = factory


def make_world(cfg: WorldConfig) -> World:
    try:
        factory = _REGISTRY[cfg.name]
    except KeyError:
        raise ValueError(f"world.name: unknown world {cfg.name!r} (known: {', '.join(sorted(_REGISTRY))})") from None
    return factory(cfg)


def world_for_scene(scene_id: str) -> World:
    """The world an episode's ``scene_id`` names (``t2e/house_s0007`` -> house seed 7).

    Raises :class:`talk2escape.navigation.episodes.UnknownSceneError` for scenes from other datasets.
    """
    from talk2escape.navigation.episodes import UnknownSceneError, scene_world_config

    cfg = scene_world_config(scene_id)
    if cfg.name not in _REGISTRY:
        raise UnknownSceneError(f"scene {scene_id!r}: no world named {cfg.name!r} (known: {', '.join(sorted(_REGISTRY))})")
    return make_world(cfg)


__all__ = ["World", "Pose2D", "EmptyWorld", "DemoRoom", "HouseWorld", "CorridorWorld", "make_world", "register_world",
           "world_for_scene"]
