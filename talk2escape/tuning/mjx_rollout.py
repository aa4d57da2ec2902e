"""Batched closed-loop rollouts: the JAX controller driving many Go2s in MuJoCo MJX, in one ``jit``.

This is the wiring between the simulator (``talk2escape.sim.mjx_scene``) and the controller
(``talk2escape.control.jax_locomotion``): the ground truth the controller reads (base pose and
velocity from ``qpos``/``qvel``, foot contacts from the contact forces) reaches it only here.

:func:`make_rollout` returns a jitted ``rollout(params, commands, cmd_scale, settle, pushes) -> RolloutResult``:
``jax.lax.scan`` over 500 Hz ticks of ``batched_tick`` + ``mjx.step``, ``vmap`` over robots inside.
Per robot it accumulates the velocity-tracking error (after each command change's settling time),
falls (base below 0.15 m or |roll|/|pitch| above 0.8 rad, the CPU benchmark's rule; a diverged,
non-finite state too), peak roll and
pitch, and keeps the full body-frame velocity trace of the first ``record`` robots.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from talk2escape.config import RunConfig
from talk2escape.control.jax_locomotion import (LocoParams, Observation, RobotConstants, batched_tick,
                                                initial_state, quat_to_R, robot_constants, rpy_from_R)
from talk2escape.sim.mjx_scene import Go2Layout, build_mjx_model, foot_normal_forces, import_mjx

mjx = import_mjx()

FALL_HEIGHT = 0.15
FALL_ANGLE = 0.8
TICK = 0.002


class RolloutResult(NamedTuple):
    sq_err: jax.Array  # (B, 3) summed squared error of (vx, vy, wz) body frame against the command
    n_err: jax.Array  # (B,) ticks that entered sq_err
    fell: jax.Array  # (B,) bool
    max_roll: jax.Array  # (B,)
    max_pitch: jax.Array  # (B,)
    mpc_solves: jax.Array  # (B,) MPC solves each robot used
    batch_mpc_ticks: jax.Array  # () ticks on which the batch ran its MPC
    trace: jax.Array  # (T, record, 6): vx, vy, wz (body), z, roll, pitch of the first robots
    final_pos: jax.Array  # (B, 3)


@dataclass
class Rollout:
    fn: object  # the jitted rollout
    model: mujoco.MjModel
    layout: Go2Layout
    constants: RobotConstants
    batch: int
    ticks: int
    compile_s: float | None = None
    lower_s: float | None = None  # tracing and lowering to StableHLO (paid again on a compilation-cache hit)
    memory: dict | None = None  # XLA's memory analysis of the compiled rollout (bytes)

    def __call__(self, params: LocoParams, commands, cmd_scale, settle, pushes=None) -> RolloutResult:
        return self.fn(params, commands, cmd_scale, settle, pushes)


def observe(layout: Go2Layout, d, contact_threshold: float, cone: str) -> Observation:
    qadr, vadr = jnp.asarray(layout.qadr), jnp.asarray(layout.vadr)
    return Observation(q=d.qpos[qadr], dq=d.qvel[vadr], pos=d.qpos[0:3], quat=d.qpos[3:7], vel=d.qvel[0:3],
                       omega_body=d.qvel[3:6],
                       foot_contact=foot_normal_forces(layout, d, cone) > contact_threshold)


def make_rollout(cfg: RunConfig, batch: int, ticks: int, record: int = 1, friction: float | None = None) -> Rollout:
    """A jitted batched rollout of ``ticks`` 500 Hz ticks for ``batch`` robots (compiled on first call).

    Call it with ``params`` (LocoParams, leading axis ``batch``), ``commands`` (ticks, 3) the body
    velocity command profile (within the controller's limits), ``cmd_scale`` (batch,) each robot's
    factor on it, ``settle`` (ticks,) bool: which ticks count for the tracking error, and ``pushes``
    (batch, K, 5) or None: K pushes per robot, each ``[first tick, last tick, fx, fy, fz]`` (world
    force on the base while first <= tick <= last).
    """
    mcfg = cfg.mjx
    if getattr(cfg.locomotion, "swing_joint_damping", False):
        raise ValueError("locomotion.swing_joint_damping: not implemented in the JAX controller (mjx backend)")
    model = build_mjx_model(cfg, mcfg, friction)
    if abs(model.opt.timestep - TICK) > 1e-12:
        raise ValueError(f"sim.timestep: the batched rollout runs one physics step per 500 Hz tick, got {model.opt.timestep}")
    layout = Go2Layout(model)
    mx = mjx.put_model(model)
    consts = robot_constants(cfg.locomotion)
    horizon = int(cfg.locomotion.mpc_horizon)
    record = max(1, min(int(record), batch))
    act = jnp.asarray(layout.act)
    base_body = model.body("base").id
    d0 = mjx.make_data(mx).replace(qpos=jnp.asarray(layout.qpos_stand), ctrl=jnp.asarray(layout.ctrl_stand))
    d0 = jax.jit(mjx.forward)(mx, d0)  # one compiled program (cacheable), not hundreds of op-by-op ones
    threshold, cone = float(mcfg.contact_threshold), mcfg.cone

    def run(params: LocoParams, commands, cmd_scale, settle, pushes):
        with jax.default_matmul_precision(mcfg.matmul_precision):
            return _run(params, commands, cmd_scale, settle, pushes)

    def _run(params: LocoParams, commands, cmd_scale, settle, pushes):
        data = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (batch,) + x.shape), d0)
        obs0 = jax.vmap(lambda d: observe(layout, d, threshold, cone))(data)
        state = jax.vmap(lambda p, o: initial_state(p, o, horizon))(params, obs0)
        zeros_b = jnp.zeros(batch)
        acc0 = (jnp.zeros((batch, 3)), jnp.zeros(batch), jnp.zeros(batch, bool), zeros_b, zeros_b, jnp.asarray(0))

        def tick(carry, inp):
            data, state, acc = carry
            k, cmd1, use = inp
            cmd = cmd1[None, :] * cmd_scale[:, None]
            if pushes is None:
                push = jnp.zeros((batch, 3), cmd.dtype)
            else:
                on = (k >= pushes[:, :, 0]) & (k <= pushes[:, :, 1])  # (B, K)
                push = jnp.sum(jnp.where(on[:, :, None], pushes[:, :, 2:5], 0.0), axis=1)
            use = jnp.broadcast_to(use, (batch,))
            obs = jax.vmap(lambda d: observe(layout, d, threshold, cone))(data)
            state, tau = batched_tick(params, consts, state, obs, cmd, horizon, mcfg.qp_iterations, mcfg.qp_rho,
                                      qp_kkt=mcfg.qp_kkt)
            ctrl = data.ctrl.at[:, act].set(tau)
            xfrc = data.xfrc_applied.at[:, base_body, :3].set(push)
            data = data.replace(ctrl=ctrl, xfrc_applied=xfrc)
            data = jax.vmap(lambda d: mjx.step(mx, d))(data)
            # metrics on the state the step produced (as the CPU benchmark does)
            R = jax.vmap(quat_to_R)(data.qpos[:, 3:7])
            rpy = jax.vmap(rpy_from_R)(R)
            v_body = jnp.einsum("bji,bj->bi", R, data.qvel[:, 0:3])
            meas = jnp.concatenate([v_body[:, :2], data.qvel[:, 5:6]], 1)
            err = meas - cmd
            sq, n, fell, mr, mp, mt = acc
            usef = use.astype(err.dtype)
            sq = sq + err * err * usef[:, None]
            n = n + usef
            # a robot whose simulation diverged (non-finite state) counts as fallen
            finite = jnp.all(jnp.isfinite(data.qpos), axis=1) & jnp.all(jnp.isfinite(data.qvel), axis=1)
            down = (data.qpos[:, 2] < FALL_HEIGHT) | (jnp.abs(rpy[:, 0]) > FALL_ANGLE) | (jnp.abs(rpy[:, 1]) > FALL_ANGLE)
            down = down | ~finite
            fell = fell | down
            mr = jnp.maximum(mr, jnp.abs(rpy[:, 0]))
            mp = jnp.maximum(mp, jnp.abs(rpy[:, 1]))
            rec = jnp.concatenate([meas[:record], data.qpos[:record, 2:3], rpy[:record, :2]], 1)
            return (data, state, (sq, n, fell, mr, mp, mt)), rec

        steps = jnp.arange(ticks)
        (data, state, acc), trace = jax.lax.scan(tick, (data, state, acc0), (steps, commands, settle))
        sq, n, fell, mr, mp, _ = acc
        return RolloutResult(sq_err=sq, n_err=n, fell=fell, max_roll=mr, max_pitch=mp, mpc_solves=state.mpc_solves,
                             batch_mpc_ticks=jnp.max(state.mpc_solves), trace=trace, final_pos=data.qpos[:, 0:3])

    fn = jax.jit(run)
    return Rollout(fn=fn, model=model, layout=layout, constants=consts, batch=batch, ticks=ticks)


def compile_rollout(ro: Rollout, params: LocoParams, commands, cmd_scale, settle, pushes=None) -> float:
    """Compile ahead of time (so that timing excludes it); returns the wall time of lowering + compiling.

    ``ro.lower_s`` is the tracing/lowering part; with JAX's persistent compilation cache on
    (``jax_compilation_cache_dir``) the compile part of a second run is a cache load. ``ro.memory``
    holds XLA's memory analysis of the compiled program (arguments, outputs, temporaries: bytes).
    """
    t0 = time.perf_counter()
    lowered = ro.fn.lower(params, commands, cmd_scale, settle, pushes)
    ro.lower_s = time.perf_counter() - t0
    compiled = lowered.compile()
    ro.fn = compiled
    ro.compile_s = time.perf_counter() - t0
    ro.memory = compiled_memory(compiled)
    return ro.compile_s


def compiled_memory(compiled) -> dict | None:
    """XLA's memory analysis of a compiled program (bytes), or None where the backend gives none."""
    try:
        m = compiled.memory_analysis()
    except Exception:  # noqa: BLE001 - not every backend/version implements it
        return None
    if m is None:
        return None
    out = {}
    for key in ("argument_size_in_bytes", "output_size_in_bytes", "alias_size_in_bytes", "temp_size_in_bytes",
                "generated_code_size_in_bytes"):
        v = getattr(m, key, None)
        if v is not None:
            out[key.removesuffix("_size_in_bytes")] = int(v)
    return out or None


def command_schedule(profile, ticks: int, dt: float = TICK, settle_s: float = 0.5):
    """(ticks, 3) commands and (ticks,) bool settled flags of a (name, seconds, (vx, vy, wz)) profile.

    The command for tick k is the segment containing t = k dt; the error of the state after tick k
    counts once t + dt is more than ``settle_s`` into its segment (the CPU benchmark's rule).
    """
    bounds = np.cumsum([0.0] + [d for _, d, _ in profile])
    cmds = np.zeros((ticks, 3))
    use = np.zeros(ticks, bool)
    seg = -1
    for k in range(ticks):
        t = k * dt
        while seg + 1 < len(profile) and t >= bounds[seg + 1] - 1e-9:
            seg += 1
        cmds[k] = profile[seg][2]
        use[k] = t + dt - bounds[seg] > settle_s
    return cmds, use
