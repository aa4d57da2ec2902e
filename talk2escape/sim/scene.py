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


@dataclass
class Scene:
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    world: World
    start: Pose2D


def build_spec(cfg: RunConfig, world: World | None = None, start: Pose2D | None = None) -> tuple[mujoco.MjSpec, World, Pose2D]:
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
    _add_keyframes(spec, start, cfg)
    return spec, world, start


def _add_keyframes(spec: mujoco.MjSpec, start: Pose2D, cfg: RunConfig) -> None:
    quat = [math.cos(start.yaw / 2), 0, 0, math.sin(start.yaw / 2)]
    lift = cfg.sim.hang_clearance_m if cfg.sim.hang else 0.0  # a hung robot starts where the stand holds it
    for name, z, q in (("stand", go2.STAND_BASE_HEIGHT, go2.STAND_Q), ("lie", go2.LIE_BASE_HEIGHT, go2.LIE_Q)):
        z = go2.STAND_BASE_HEIGHT + lift if lift else z
        qpos = [start.x, start.y, z, *quat, *go2.to_mujoco(q), 0.0]  # + servo angle
        spec.add_key(name=name, qpos=qpos)


def build_scene(cfg: RunConfig, world: World | None = None, start: Pose2D | None = None) -> Scene:
    spec, world, start = build_spec(cfg, world, start)
    model = spec.compile()
    # near/far clipping relative to the model extent: keep 5 cm .. 40 m whatever the world size
    model.vis.map.znear = 0.05 / model.stat.extent
    model.vis.map.zfar = 40.0 / model.stat.extent
    return Scene(spec=spec, model=model, world=world, start=start)
