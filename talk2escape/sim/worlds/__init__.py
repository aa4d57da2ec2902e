"""World registry: ``make_world(WorldConfig)`` returns something that can add itself to an MjSpec."""

from __future__ import annotations

from typing import Callable

from talk2escape.config import WorldConfig
from talk2escape.sim.worlds.base import DemoRoom, EmptyWorld, Pose2D, World

_REGISTRY: dict[str, Callable[[WorldConfig], World]] = {
    "empty": lambda cfg: EmptyWorld(),
    "demo_room": lambda cfg: DemoRoom(),
}


def register_world(name: str, factory: Callable[[WorldConfig], World]) -> None:
    _REGISTRY[name] = factory


def make_world(cfg: WorldConfig) -> World:
    try:
        factory = _REGISTRY[cfg.name]
    except KeyError:
        raise ValueError(f"world.name: unknown world {cfg.name!r} (known: {', '.join(sorted(_REGISTRY))})") from None
    return factory(cfg)


__all__ = ["World", "Pose2D", "EmptyWorld", "DemoRoom", "make_world", "register_world"]
