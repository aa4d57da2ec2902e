"""``t2e bench mjx``: many Go2s under the JAX controller in MuJoCo MJX vs the CPU controller, same run.

Both run the issue-3 command profile of ``t2e bench locomotion`` (stand, forward 0.5 m/s, turn
1 rad/s, lateral 0.3 m/s, backward, stop), cut at ``seconds``:

* MJX: ``batch`` robots in one jitted rollout (:mod:`talk2escape.tuning.mjx_rollout`). Robot 0 gets
  the profile as it is; robot i > 0 gets it scaled by a factor drawn from [0.5, 1] (seeded), so that
  the batch is not one trajectory copied. ``robot_s_per_wall_s``: simulated robot-seconds per wall
  second of the compiled rollout (compile time apart, in ``compile_s``); controller, MJX physics and
  the metric bookkeeping all inside.
* CPU: the reference :class:`~talk2escape.control.locomotion.LocomotionController` with the
  ground-truth estimator on the full CPU MuJoCo model (``SimGo2``), one robot in this process
  (single-threaded), ``cpu_robot_s_per_wall_s``.
* Equivalence: robot 0's body-frame velocity trace against the CPU trace, tick by tick:
  ``equivalence_vel_rms_mps`` is the RMS of the planar (vx, vy) velocity difference; per axis in
  ``equivalence``. Both see the same commands; the CPU model is the full one (elliptic cone, all
  collision geoms), the MJX one the feet-only scene with its solver settings.

The state in the batched rollouts is the simulator's ground truth (no Kalman filter), as in the CPU
run here.
"""

from __future__ import annotations

import time

import numpy as np

from talk2escape.tuning.testbed import FALL_ANGLE, FALL_HEIGHT, PROFILE, SETTLE_S, make_sim
from talk2escape.config import RunConfig

TICK = 0.002


def cut_profile(profile, seconds: float):
    out, t = [], 0.0
    for name, dur, cmd in profile:
        if t >= seconds - 1e-9:
            break
        out.append((name, min(dur, seconds - t), cmd))
        t += dur
    return tuple(out)


def run_cpu_reference(cfg: RunConfig, profile) -> dict:
    """The CPU controller (ground-truth estimator) on the profile: trace (T, 6), wall time, falls."""
    from talk2escape.control.locomotion import LocomotionController
    from talk2escape.tuning.mjx_rollout import command_schedule

    cfg = cfg.model_copy(deep=True)
    cfg.locomotion.estimator = "ground_truth"
    sim = make_sim(cfg)
    ctrl = LocomotionController(cfg.locomotion, dt=sim.dt)
    ticks = int(round(sum(d for _, d, _ in profile) / TICK))
    cmds, use = command_schedule(profile, ticks, settle_s=SETTLE_S)
    trace = np.zeros((ticks, 6))
    fell = False
    last = None
    t0 = time.perf_counter()
    for k in range(ticks):
        if last is None or np.any(cmds[k] != last):
            ctrl.set_command(*cmds[k])
            last = cmds[k]
        ctrl.estimator.feed(sim.ground_truth())
        sim.write_command(ctrl.update(sim.read_state()))
        sim.step()
        g = sim.ground_truth()
        trace[k] = (g.lin_vel_body[0], g.lin_vel_body[1], g.ang_vel_body[2], g.pos[2], g.rpy[0], g.rpy[1])
        fell |= bool(g.pos[2] < FALL_HEIGHT or abs(g.rpy[0]) > FALL_ANGLE or abs(g.rpy[1]) > FALL_ANGLE)
    wall = time.perf_counter() - t0
    err = (trace[:, :3] - cmds)[use]
    return {"trace": trace, "wall_s": wall, "fell": fell, "mpc_solves": len(ctrl.mpc_ms),
            "rmse": np.sqrt(np.mean(err ** 2, axis=0)), "ticks": ticks}


def run_mjx_bench(cfg: RunConfig, batch: int, seconds: float, seed: int = 0, cpu_reference: bool = True,
                  profile=PROFILE) -> dict:
    import jax
    import jax.numpy as jnp

    from talk2escape.control.jax_locomotion import params_from_config
    from talk2escape.tuning.mjx_rollout import command_schedule, compile_rollout, make_rollout

    if batch < 1:
        raise ValueError("--batch: at least 1 robot")
    if not 0.0 < seconds <= sum(d for _, d, _ in profile) + 1e-9:
        raise ValueError(f"--seconds: between 0 and {sum(d for _, d, _ in profile):g} (the profile's length)")
    profile = cut_profile(profile, seconds)
    ticks = int(round(sum(d for _, d, _ in profile) / TICK))
    sim_s = ticks * TICK
    cmds, use = command_schedule(profile, ticks, settle_s=SETTLE_S)
    rng = np.random.default_rng(seed)
    scale = rng.uniform(0.5, 1.0, batch)
    scale[0] = 1.0
    commands = jnp.asarray(cmds, jnp.float32)
    cmd_scale = jnp.asarray(scale, jnp.float32)
    settle = jnp.asarray(use)
    p1 = params_from_config(cfg.locomotion)
    params = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (batch,) + x.shape), p1)

    t_build = time.perf_counter()
    ro = make_rollout(cfg, batch, ticks, record=1)
    build_s = time.perf_counter() - t_build
    compile_s = compile_rollout(ro, params, commands, cmd_scale, settle)
    t0 = time.perf_counter()
    res = ro(params, commands, cmd_scale, settle)
    jax.block_until_ready(res)
    wall = time.perf_counter() - t0
    rmse = np.sqrt(np.asarray(res.sq_err) / np.maximum(np.asarray(res.n_err), 1)[:, None])
    fell = np.asarray(res.fell)
    solves = np.asarray(res.mpc_solves)
    dev = jax.devices()[0]
    out = {
        "robots": batch,
        "device": f"{dev.platform}:{getattr(dev, 'device_kind', str(dev))}",
        "jax": jax.__version__,
        "sim_seconds_per_robot": round(sim_s, 3),
        "ticks": ticks,
        "wall_s": round(wall, 3),
        "compile_s": round(compile_s + build_s, 2),
        "robot_s_per_wall_s": round(batch * sim_s / wall, 2),
        "steps_per_s": round(batch * ticks / wall, 1),
        "mpc_solves_per_s": round(float(solves.sum()) / wall, 1),
        "batched_mpc_ticks": int(np.asarray(res.batch_mpc_ticks)),
        "batched_mpc_solves_per_s": round(batch * int(np.asarray(res.batch_mpc_ticks)) / wall, 1),
        "falls": int(fell.sum()),
        "vel_rmse_mean": [round(float(x), 4) for x in rmse.mean(axis=0)],
        "vel_rmse_robot0": [round(float(x), 4) for x in rmse[0]],
        "mjx": {**cfg.mjx.model_dump(), "timestep": float(ro.model.opt.timestep),
                "collisions": "4 foot spheres vs floor", "state": "ground truth (qpos/qvel), contacts from forces"},
    }
    if cpu_reference:
        cpu = run_cpu_reference(cfg, profile)
        tr_m = np.asarray(res.trace[:, 0, :])
        tr_c = cpu["trace"]
        d = tr_m - tr_c
        cpu_rate = sim_s / cpu["wall_s"]
        out.update({
            "cpu_robot_s_per_wall_s": round(cpu_rate, 3),
            "speedup": round(out["robot_s_per_wall_s"] / cpu_rate, 1),
            "equivalence_vel_rms_mps": round(float(np.sqrt(np.mean(d[:, 0] ** 2 + d[:, 1] ** 2))), 4),
            "equivalence": {
                "vx_rms_mps": round(float(np.sqrt(np.mean(d[:, 0] ** 2))), 4),
                "vy_rms_mps": round(float(np.sqrt(np.mean(d[:, 1] ** 2))), 4),
                "wz_rms_radps": round(float(np.sqrt(np.mean(d[:, 2] ** 2))), 4),
                "height_rms_m": round(float(np.sqrt(np.mean(d[:, 3] ** 2))), 4),
                "cpu_fell": bool(cpu["fell"]),
                "mjx_robot0_fell": bool(fell[0]),
                "cpu_vel_rmse": [round(float(x), 4) for x in cpu["rmse"]],
                "mjx_vel_rmse": out["vel_rmse_robot0"],
                "cpu_mpc_solves": cpu["mpc_solves"],
                "mjx_mpc_solves": int(solves[0]),
            },
            "cpu_wall_s": round(cpu["wall_s"], 3),
        })
    else:
        out.update({"cpu_robot_s_per_wall_s": None, "speedup": None, "equivalence_vel_rms_mps": None})
    return out
