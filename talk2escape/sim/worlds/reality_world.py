"""The reality stand-in's world keys in the simulated world: ``people`` and ``reflective`` (``sim/reality.py``).

:class:`WorldReality` is what a reality sets (plain data: the bridge hands it to its render process as well, so
both processes build the same scene). :func:`add_world_reality` adds the persons, glass doors and wall mirrors
to the scene's MjSpec after the robot (the persons' joints come after the robot's in ``qpos``) and returns a
:class:`LiveWorld`, the plan; :class:`WorldEffects` is what the simulated robot does with it: the persons'
driver before every physics step (``sim/worlds/people.py``) and the mirrors on every depth image
(``sim/worlds/reflective.py``). Everything is seeded by :attr:`WorldReality.seed` (with the house's own seed).

Both keys need a floor plan: a world with a ``layout`` (``house`` and the episodes' scenes ``t2e/house_s...``).
On any other world (``empty``, ``demo_room``, ``open_room``, ``corridor``) a key is skipped, and
:attr:`LiveWorld.notes` says so (the bridge logs it): there are no rooms to walk between, and no doorways and
walls the simulator knows to put glass and mirrors into. Persons given as explicit ``paths`` (tests, demos)
walk in any world.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from talk2escape.sim.worlds.base import Pose2D
from talk2escape.sim.worlds.layout import Layout
from talk2escape.sim.worlds.people import PeopleDriver, PersonPath, add_people, plan_people
from talk2escape.sim.worlds.reflective import GlassLeaf, Mirror, MirrorDepth, add_reflective, plan_reflective


@dataclass(frozen=True)
class WorldReality:
    """``people`` persons walking between the rooms, ``reflective`` glass doors and mirrors, drawn with ``seed``;
    ``paths``: persons on these walks instead of seeded ones (tests, demos)."""

    people: int = 0
    reflective: bool = False
    seed: int = 0
    paths: tuple[PersonPath, ...] | None = None

    @property
    def any(self) -> bool:
        return self.people > 0 or self.reflective or bool(self.paths)


@dataclass
class LiveWorld:
    """What :func:`add_world_reality` put into a scene."""

    layout: Layout | None
    paths: list[PersonPath] = field(default_factory=list)
    mirrors: list[Mirror] = field(default_factory=list)
    leaves: list[GlassLeaf] = field(default_factory=list)
    qpos0: list[float] = field(default_factory=list)  # the persons' joints at t = 0 (appended to the keyframes)
    simulated: list[str] = field(default_factory=list)  # the keys in the scene
    notes: list[str] = field(default_factory=list)  # one line per key skipped or cut short, and why

    @property
    def active(self) -> bool:
        return bool(self.paths or self.mirrors or self.leaves)


def add_world_reality(spec: mujoco.MjSpec, world, start: Pose2D, wr: WorldReality) -> LiveWorld:
    """Add ``wr`` to ``spec`` (after the robot) for ``world`` with the robot starting at ``start``."""
    layout = getattr(world, "layout", None)
    layout = layout if isinstance(layout, Layout) else None
    name = getattr(world, "name", type(world).__name__)
    live = LiveWorld(layout)
    if wr.reflective:
        if layout is None:
            live.notes.append(f"reality key reflective not simulated on world {name!r}: it has no floor plan "
                              "(glass doors and mirrors go into the doorways and walls of a house world)")
        else:
            live.mirrors, live.leaves = plan_reflective(layout, wr.seed, (start.x, start.y))
            add_reflective(spec, live.mirrors, live.leaves)
            live.simulated.append("reflective")
    paths = list(wr.paths or ())
    if not paths and wr.people > 0:
        if layout is None:
            live.notes.append(f"reality key people not simulated on world {name!r}: it has no floor plan "
                              "(people walk between the rooms of a house world)")
        else:
            paths = plan_people(layout, wr.people, wr.seed, (start.x, start.y), [g.rect for g in live.leaves])
            if len(paths) < wr.people:
                live.notes.append(f"reality key people: only {len(paths)} of {wr.people} persons fit into world "
                                  f"{name!r}")
    if paths:
        live.paths = paths
        live.qpos0 = add_people(spec, paths)
        live.simulated.append("people")
    return live


class WorldEffects:
    """A :class:`LiveWorld` bound to a compiled model: the persons' driver and the mirrors' depth."""

    def __init__(self, live: LiveWorld, model: mujoco.MjModel, depth_min: float, depth_max: float):
        self.live = live
        self.people = PeopleDriver(model, live.paths) if live.paths else None
        self.mirrors = MirrorDepth(live.layout, live.mirrors, depth_min, depth_max) \
            if live.mirrors and live.layout is not None else None

    def reset(self) -> None:
        if self.people is not None:
            self.people.reset()

    def pre_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        if self.people is not None:
            self.people.pre_step(model, data)

    def depth(self, depth: np.ndarray, pose_world: np.ndarray, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
        if self.mirrors is None:
            return depth
        return self.mirrors.apply(depth, pose_world, fx, fy, cx, cy)


__all__ = ["WorldReality", "LiveWorld", "WorldEffects", "add_world_reality"]
