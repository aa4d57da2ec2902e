"""Map fusion cost: one reasoning step's four depth views into a TSDF volume, per backend.

The views are real renders: a simulated Go2 in a procedural house is placed at ``steps`` spots spread
over the house (farthest-point sampling of its free cells, from the spawn), stands, and sweeps its
camera to 0/90/180/270 degrees (:func:`~talk2escape.robot.capture.capture_views`); the camera poses
are the ground truth (odometry frame = world frame), which changes no cost. Each backend then fuses
the steps in order into a fresh volume, ``repeats`` times, after one warm-up step (numba's
compilation, Open3D's allocations), and reports wall milliseconds per four-view step:

* ``numba``: :class:`~talk2escape.perception.volumetric_map.VolumetricMap` (dense projective TSDF over
  the obstacle band); ``products_ms``: the floor grid, frontiers and the inflated traversable grid
  after each step.
* ``open3d_vbg``: Open3D's tensor ``VoxelBlockGrid`` on the CPU, fed the same self-masked depth with
  the pixels above the band dropped (the same voxels' worth of work); ``readback_ms``: copying its
  active voxels (coordinates, TSDF, weight) to numpy, what a floor grid would be built from.
* ``open3d_scalable``: Open3D's legacy ``ScalableTSDFVolume``; ``surface_points``: what
  ``extract_point_cloud`` finds after the last step (it only exposes the surface, not free space).
* ``vdbfusion``: reported as unavailable where it does not import (its wheels stop at CPython 3.10).

Run as ``python -m talk2escape.bench.map_fusion`` (prints the JSON); :func:`run_map_fusion_bench`
returns the dict and prints nothing.
"""

from __future__ import annotations

import json
import math
import os
import time
from typing import Callable, Sequence

import numpy as np

from talk2escape.config import RunConfig, WorldConfig
from talk2escape.perception.volumetric_map import VolumetricMap, VolumetricMapConfig, masked_depth
from talk2escape.robot.capture import capture_views
from talk2escape.robot.interface import View

BACKENDS = ("numba", "open3d_vbg", "open3d_scalable", "vdbfusion")
SETTLE_S = 0.2  # s standing after a spot is set, before the sweep


def capture_house_steps(steps: int, seed: int = 0, width: int = 320, height: int = 240) -> list[list[View]]:
    """Four-view captures at ``steps`` spots spread over house ``seed`` (ground-truth poses)."""
    from talk2escape.sim.robot import SimGo2
    from talk2escape.sim.worlds.house import HouseWorld

    cfg = RunConfig(world=WorldConfig(name="house", seed=seed)).with_overrides(
        {"camera.width": width, "camera.height": height})
    house = HouseWorld(seed)
    robot = SimGo2(cfg)
    rng = np.random.default_rng(seed)
    try:
        out = []
        for x, y in spread_spots(house, steps):
            place_robot(robot, x, y, float(rng.uniform(-math.pi, math.pi)))
            out.append(capture_views(robot, cfg.servo, lambda: robot.ground_truth().matrix()))
        return out
    finally:
        robot.close()


def spread_spots(house, n: int) -> list[tuple[float, float]]:
    """``n`` free spots (robot radius clear) spread over the house: farthest-point sampling from the spawn."""
    grid = house.geodesic().grid
    free = grid.cell_to_world(np.argwhere(grid.free))
    spawn = np.array([house.spawn.x, house.spawn.y])
    spots = [spawn]
    d = np.linalg.norm(free - spawn, axis=1)
    while len(spots) < n:
        k = int(np.argmax(d))
        spots.append(free[k])
        d = np.minimum(d, np.linalg.norm(free - free[k], axis=1))
    return [(float(p[0]), float(p[1])) for p in spots]


def place_robot(robot, x: float, y: float, yaw: float) -> None:
    """Put the standing simulated robot at (x, y, yaw) and let it settle (the sim-only shortcut a
    benchmark takes instead of walking there)."""
    import mujoco

    d = robot.data
    d.qpos[0:2] = (x, y)
    d.qpos[3:7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    d.qvel[:] = 0.0
    mujoco.mj_forward(robot.model, d)
    for _ in range(round(SETTLE_S / robot.dt)):
        robot.step()


def _stats(ms: Sequence[float]) -> dict:
    a = np.asarray(ms, float)
    return {"mean": round(float(a.mean()), 2), "p95": round(float(np.percentile(a, 95)), 2),
            "max": round(float(a.max()), 2)}


def _timed_passes(run_step: Callable[[object, list[View]], dict[str, float]], new_state: Callable[[], object],
                  captures: list[list[View]], repeats: int) -> dict[str, list[float]]:
    run_step(new_state(), captures[0])  # warm-up: compilation, first allocations
    times: dict[str, list[float]] = {}
    for _ in range(repeats):
        state = new_state()
        for views in captures:
            for key, ms in run_step(state, views).items():
                times.setdefault(key, []).append(ms)
    return times


def _bench_numba(captures, cfg: VolumetricMapConfig, repeats: int) -> dict:
    def step(m: VolumetricMap, views) -> dict[str, float]:
        t0, c0 = time.perf_counter(), time.process_time()
        m.integrate(views)
        t1, c1 = time.perf_counter(), time.process_time()
        m.occupancy_grid(), m.frontiers(), m.traversable()
        t2, c2 = time.perf_counter(), time.process_time()
        return {"fusion_ms": (t1 - t0) * 1e3, "fusion_cpu_ms": (c1 - c0) * 1e3,
                "products_ms": (t2 - t1) * 1e3, "products_cpu_ms": (c2 - c1) * 1e3}

    times = _timed_passes(step, lambda: VolumetricMap(cfg), captures, repeats)
    return {key: _stats(v) for key, v in times.items()}


def _band_masked_depth(view: View, cfg: VolumetricMapConfig) -> np.ndarray:
    """The depth the numba map fuses (self and near returns removed), also without the pixels whose
    points lie above the obstacle band: the Open3D volumes then do the same voxels' worth of work."""
    K = view.intrinsics
    pose = np.asarray(view.pose_odom, float)
    depth = masked_depth(view, cfg)
    v, u = np.mgrid[0:K.height, 0:K.width]
    z_odom = pose[2, 0] * (u - K.cx) / K.fx * depth + pose[2, 1] * (v - K.cy) / K.fy * depth + pose[2, 2] * depth + pose[2, 3]
    depth[z_odom > cfg.floor_z + cfg.obstacle_max_height + cfg.truncation] = 0.0
    return depth


def _bench_open3d_vbg(captures, cfg: VolumetricMapConfig, repeats: int) -> dict:
    import open3d as o3d
    import open3d.core as o3c

    device = o3c.Device("CPU:0")
    trunc_mult = cfg.truncation / cfg.voxel_size

    def new():
        return o3d.t.geometry.VoxelBlockGrid(attr_names=("tsdf", "weight"), attr_dtypes=(o3c.float32, o3c.float32),
                                             attr_channels=((1), (1)), voxel_size=cfg.voxel_size, block_resolution=8,
                                             block_count=40000, device=device)

    def step(vbg, views) -> dict[str, float]:
        t0, c0 = time.perf_counter(), time.process_time()
        touched = []
        for view in views:
            masked = _band_masked_depth(view, cfg)
            if not np.any((masked > 0) & (masked <= cfg.max_depth)):
                continue  # Open3D aborts on a frame that touches no block (a close wall above the band)
            depth = o3d.t.geometry.Image(o3c.Tensor(masked))
            intr = o3c.Tensor(view.intrinsics.matrix(), o3c.float64)
            extr = o3c.Tensor(np.linalg.inv(view.pose_odom), o3c.float64)
            blocks = vbg.compute_unique_block_coordinates(depth, intr, extr, 1.0, cfg.max_depth, trunc_mult)
            vbg.integrate(blocks, depth, intr, extr, 1.0, cfg.max_depth, trunc_mult)
            touched.append(blocks)
        t1, c1 = time.perf_counter(), time.process_time()
        # the floor grid needs the voxels this step changed: those of the blocks it touched
        if touched:
            buf, found = vbg.hashmap().find(o3c.concatenate(touched, 0))
            coords, flat = vbg.voxel_coordinates_and_flattened_indices(buf[found])
            coords.numpy(), vbg.attribute("tsdf").reshape((-1,))[flat].numpy(), vbg.attribute("weight").reshape((-1,))[flat].numpy()
        t2, c2 = time.perf_counter(), time.process_time()
        return {"fusion_ms": (t1 - t0) * 1e3, "fusion_cpu_ms": (c1 - c0) * 1e3,
                "readback_ms": (t2 - t1) * 1e3, "readback_cpu_ms": (c2 - c1) * 1e3}

    times = _timed_passes(step, new, captures, repeats)
    return {key: _stats(v) for key, v in times.items()}


def _bench_open3d_scalable(captures, cfg: VolumetricMapConfig, repeats: int) -> dict:
    import open3d as o3d

    integration = o3d.pipelines.integration

    def new():
        return integration.ScalableTSDFVolume(voxel_length=cfg.voxel_size, sdf_trunc=cfg.truncation,
                                              color_type=integration.TSDFVolumeColorType.NoColor)

    def step(vol, views) -> dict[str, float]:
        t0, c0 = time.perf_counter(), time.process_time()
        for view in views:
            K = view.intrinsics
            rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
                o3d.geometry.Image(np.ascontiguousarray(view.rgb)), o3d.geometry.Image(_band_masked_depth(view, cfg)),
                depth_scale=1.0, depth_trunc=cfg.max_depth, convert_rgb_to_intensity=False)
            vol.integrate(rgbd, o3d.camera.PinholeCameraIntrinsic(K.width, K.height, K.fx, K.fy, K.cx, K.cy),
                          np.linalg.inv(view.pose_odom))
        return {"fusion_ms": (time.perf_counter() - t0) * 1e3, "fusion_cpu_ms": (time.process_time() - c0) * 1e3}

    times = _timed_passes(step, new, captures, repeats)
    vol = new()
    for views in captures:
        step(vol, views)
    return {**{key: _stats(v) for key, v in times.items()}, "surface_points": len(vol.extract_point_cloud().points)}


def _bench_vdbfusion(captures, cfg: VolumetricMapConfig, repeats: int) -> dict:
    from talk2escape.perception.pointcloud import backproject, transform_points

    import vdbfusion  # not installable on CPython 3.11 (wheels up to 3.10, no sdist): ImportError below

    def step(vol, views) -> dict[str, float]:
        t0, c0 = time.perf_counter(), time.process_time()
        for view in views:
            pts = transform_points(view.pose_odom, backproject(_band_masked_depth(view, cfg), view.intrinsics,
                                                               max_range=cfg.max_depth))
            vol.integrate(pts, np.asarray(view.pose_odom, float)[:3, 3])
        return {"fusion_ms": (time.perf_counter() - t0) * 1e3, "fusion_cpu_ms": (time.process_time() - c0) * 1e3}

    times = _timed_passes(step, lambda: vdbfusion.VDBVolume(cfg.voxel_size, cfg.truncation, False), captures, repeats)
    return {key: _stats(v) for key, v in times.items()}


_RUNNERS = {"numba": _bench_numba, "open3d_vbg": _bench_open3d_vbg, "open3d_scalable": _bench_open3d_scalable,
            "vdbfusion": _bench_vdbfusion}


def run_map_fusion_bench(steps: int = 8, backend: str | Sequence[str] = "all", seed: int = 0, width: int = 320,
                         height: int = 240, repeats: int = 3,
                         cfg: VolumetricMapConfig = VolumetricMapConfig()) -> dict:
    """Milliseconds per four-view step (mean, p95, max) for each backend; a backend that does not import
    is reported with ``available: false`` and the reason."""
    names = list(BACKENDS) if backend == "all" else [backend] if isinstance(backend, str) else list(backend)
    unknown = [b for b in names if b not in _RUNNERS]
    if unknown:
        raise ValueError(f"unknown backend(s) {unknown}; choose from {list(BACKENDS)} or 'all'")
    t0 = time.perf_counter()
    captures = capture_house_steps(steps, seed, width, height)
    capture_s = time.perf_counter() - t0
    results = {}
    for name in names:
        try:
            results[name] = {"available": True, **_RUNNERS[name](captures, cfg, repeats)}
        except ImportError as exc:
            results[name] = {"available": False, "reason": f"{type(exc).__name__}: {exc}"}
    return {"image_size": [width, height], "views_per_step": len(captures[0]), "steps": steps, "repeats": repeats,
            "house_seed": seed, "voxel_size": cfg.voxel_size, "truncation": cfg.truncation, "max_depth": cfg.max_depth,
            "band_m": [0.0, cfg.obstacle_max_height], "cpu_count": os.cpu_count(),
            "capture_s": round(capture_s, 2), "backends": results}


def main(argv: Sequence[str] | None = None) -> None:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--backend", default="all", choices=("all",) + BACKENDS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--parallel", action="store_true", help="numba backend on all cores")
    args = parser.parse_args(argv)
    cfg = VolumetricMapConfig(parallel=args.parallel)
    print(json.dumps(run_map_fusion_bench(args.steps, args.backend, args.seed, args.width, args.height, args.repeats,
                                          cfg), indent=2))


if __name__ == "__main__":
    main()
