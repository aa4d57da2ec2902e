"""Compose robot, payload and world into one MjSpec (no XML string gluing)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from talk2escape.config import RunConfig
from talk2escape.robot import go2
from talk2escape.sim.faults import add_slip_patches, resolve_faults
from talk2escape.sim.go2_model import add_go2, add_test_stand
from talk2escape.sim.payload import add_servo_camera
from talk2escape.sim.worlds import Pose2D, World, make_world
from talk2escape.sim.worlds.reality_world import LiveWorld, WorldReality, add_world_reality


@dataclass
class Scene:
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    world: World
    start: Pose2D
    live: LiveWorld | None = None  # a reality's people and reflective surfaces (sim/worlds/reality_world.py)


def build_spec(cfg: RunConfig, world: World | None = None, start: Pose2D | None = None) -> tuple[mujoco.MjSpec, World, Pose2D]:
    spec, world, start, _ = _compose(cfg, world, start, None)
    return spec, world, start


def _compose(cfg: RunConfig, world: World | None, start: Pose2D | None,
             world_reality: WorldReality | None) -> tuple[mujoco.MjSpec, World, Pose2D, LiveWorld | None]:
    world = world or make_world(cfg.world)
    start = start or world.spawn
    spec = mujoco.MjSpec()
    spec.compiler.degree = False  # radians everywhere
    spec.modelname = f"talk2escape_{world.name}"
    spec.option.timestep = cfg.sim.timestep
    spec.option.gravity = [0.0, 0.0, -cfg.sim.gravity]
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0  # stiffer tangential contact: feet stick instead of creeping
    spec.visual.global_.offwidth = max(640, cfg.camera.width)
    spec.visual.global_.offheight = max(480, cfg.camera.height)
    spec.visual.quality.shadowsize = 0 if not cfg.camera.shadows else 2048
    world.add_to(spec)
    params = resolve_faults(cfg.faults, cfg.seed)
    add_slip_patches(spec, params, around=(start.x, start.y))

    frame = spec.worldbody.add_frame(pos=[start.x, start.y, 0.0],
                                     quat=[math.cos(start.yaw / 2), 0, 0, math.sin(start.yaw / 2)])
    add_go2(cfg.robot, spec, frame)
    if cfg.sim.hang:  # a test stand holds the trunk with the feet in the air
        add_test_stand(spec, [start.x, start.y, go2.STAND_BASE_HEIGHT + cfg.sim.hang_clearance_m],
                       [math.cos(start.yaw / 2), 0, 0, math.sin(start.yaw / 2)])
    add_servo_camera(spec, cfg.servo, cfg.camera)
    # after the robot: the persons' joints come after the robot's in qpos (qpos[0:7] stays the base)
    live = add_world_reality(spec, world, start, world_reality) if world_reality is not None and world_reality.any \
        else None
    _add_keyframes(spec, start, cfg, live.qpos0 if live is not None else [])
    return spec, world, start, live


def _add_keyframes(spec: mujoco.MjSpec, start: Pose2D, cfg: RunConfig, extra_qpos: list[float]) -> None:
    quat = [math.cos(start.yaw / 2), 0, 0, math.sin(start.yaw / 2)]
    lift = cfg.sim.hang_clearance_m if cfg.sim.hang else 0.0  # a hung robot starts where the stand holds it
    for name, z, q in (("stand", go2.STAND_BASE_HEIGHT, go2.STAND_Q), ("lie", go2.LIE_BASE_HEIGHT, go2.LIE_Q)):
        z = go2.STAND_BASE_HEIGHT + lift if lift else z
        qpos = [start.x, start.y, z, *quat, *go2.to_mujoco(q), 0.0, *extra_qpos]  # + servo angle, + persons
        spec.add_key(name=name, qpos=qpos)


def build_scene(cfg: RunConfig, world: World | None = None, start: Pose2D | None = None,
                world_reality: WorldReality | None = None) -> Scene:
    spec, world, start, live = _compose(cfg, world, start, world_reality)
    model = spec.compile()
    # near/far clipping relative to the model extent: keep 5 cm .. 40 m whatever the world size
    model.vis.map.znear = 0.05 / model.stat.extent
    model.vis.map.zfar = 40.0 / model.stat.extent
    return Scene(spec=spec, model=model, world=world, start=start, live=live)
