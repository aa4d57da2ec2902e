"""``t2e bench mjx``: many Go2s under the JAX controller in MuJoCo MJX vs the CPU controller, same run.

Both run the reference command profile of ``t2e bench locomotion`` (stand, forward 0.5 m/s, turn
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

import os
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


# Robots per compiled rollout when --chunk-batch is not given: a larger population runs as several sequential
# chunks of this size through the same compiled program (measured on one H100: docs/mjx.md, "Large batches").
MAX_CHUNK = 65536
# Leave this share of the device's memory limit free when sizing a chunk from XLA's memory analysis.
MEMORY_HEADROOM = 0.85


def default_cache_dir() -> str:
    """JAX's persistent compilation cache for ``t2e bench mjx``: $T2E_JAX_CACHE, else ~/.cache/talk2escape/jax."""
    return os.environ.get("T2E_JAX_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "talk2escape", "jax")


def enable_compile_cache(path: str) -> str:
    """Turn on JAX's persistent compilation cache in ``path`` (before the first compilation of the process).

    Every program that takes at least half a second to compile is written there; a later process that
    lowers the same program (same shapes, settings, JAX/XLA version and device) loads it instead of
    compiling. XLA's per-fusion autotuning results are cached beside it (JAX's default).
    """
    import jax

    path = os.path.abspath(os.path.expanduser(path))
    os.makedirs(path, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    return path


class _CacheEvents:
    """Counts JAX's persistent-cache hits and misses (jax.monitoring events) while it is registered."""

    def __init__(self):
        self.hits = self.misses = 0

    def __call__(self, event: str, **_):
        if event == "/jax/compilation_cache/cache_hits":
            self.hits += 1
        elif event == "/jax/compilation_cache/cache_misses":
            self.misses += 1


def device_memory(dev) -> dict | None:
    """The device allocator's statistics (bytes) where the backend has them (GPUs do, CPU JAX does not)."""
    try:
        st = dev.memory_stats()
    except Exception:  # noqa: BLE001
        return None
    if not st:
        return None
    return {k: int(st[k]) for k in ("peak_bytes_in_use", "bytes_in_use", "bytes_limit", "largest_alloc_size")
            if k in st}


def xla_bytes(memory: dict | None) -> int | None:
    """Device bytes one execution of a compiled program needs by XLA's analysis (arguments + outputs + temporaries)."""
    if not memory:
        return None
    return memory.get("argument", 0) + memory.get("output", 0) - memory.get("alias", 0) + memory.get("temp", 0)


def plan_chunks(batch: int, chunk_batch: int | None = None, max_chunk: int = MAX_CHUNK) -> tuple[int, int]:
    """(chunks, robots per chunk) for a population of ``batch``: one chunk where it fits ``max_chunk``."""
    cb = int(chunk_batch) if chunk_batch else min(batch, int(max_chunk))
    if cb < 1:
        raise ValueError("--chunk-batch: at least 1 robot")
    cb = min(cb, batch)
    return -(-batch // cb), cb


def _say(log, msg: str):
    if log is not None:
        log(msg)


def run_mjx_bench(cfg: RunConfig, batch: int, seconds: float, seed: int = 0, cpu_reference: bool = True,
                  profile=PROFILE, chunk_batch: int | None = None, compile_cache: str | None = None,
                  log=None, breakdown: bool = False) -> dict:
    """The benchmark (module doc). ``batch`` robots run as ``chunks`` sequential rollouts of ``chunk_batch`` robots
    through one compiled program (one chunk when the batch fits, see :func:`plan_chunks`); a last, partial
    chunk is padded with extra robots whose results are dropped. ``compile_cache``: a folder for JAX's
    persistent compilation cache (None: off). ``log``: a callable for progress lines (stderr in the CLI).
    ``breakdown``: also :func:`time_tick_parts` at the chunk size (``tick_parts``)."""
    import jax
    import jax.numpy as jnp

    from talk2escape.control.jax_locomotion import params_from_config
    from talk2escape.tuning.mjx_rollout import command_schedule, compile_rollout, make_rollout

    if batch < 1:
        raise ValueError("--batch: at least 1 robot")
    if not 0.0 < seconds <= sum(d for _, d, _ in profile) + 1e-9:
        raise ValueError(f"--seconds: between 0 and {sum(d for _, d, _ in profile):g} (the profile's length)")
    cache_dir = enable_compile_cache(compile_cache) if compile_cache else None
    events = _CacheEvents()
    jax.monitoring.register_event_listener(events)
    dev = jax.devices()[0]
    mem0 = device_memory(dev)
    chunks, cb = plan_chunks(batch, chunk_batch)
    profile = cut_profile(profile, seconds)
    ticks = int(round(sum(d for _, d, _ in profile) / TICK))
    sim_s = ticks * TICK
    cmds, use = command_schedule(profile, ticks, settle_s=SETTLE_S)
    rng = np.random.default_rng(seed)
    scale = rng.uniform(0.5, 1.0, batch)
    scale[0] = 1.0
    scale_padded = np.concatenate([scale, np.ones(chunks * cb - batch)])
    commands = jnp.asarray(cmds, jnp.float32)
    settle = jnp.asarray(use)
    p1 = params_from_config(cfg.locomotion)

    def compile_for(cb: int):
        params = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (cb,) + x.shape), p1)
        t = time.perf_counter()
        ro = make_rollout(cfg, cb, ticks, record=1)
        build = time.perf_counter() - t
        _say(log, f"bench mjx: compiling the rollout for {cb} robots x {ticks} ticks "
                  f"(model built in {build:.1f} s)")
        compile_rollout(ro, params, commands, jnp.asarray(scale_padded[:cb], jnp.float32), settle)
        need = xla_bytes(ro.memory)
        _say(log, f"bench mjx: lowered in {ro.lower_s:.1f} s, compiled in {ro.compile_s - ro.lower_s:.1f} s; "
                  f"XLA memory {ro.memory} ({'-' if need is None else f'{need / 2**30:.2f} GiB'})")
        return ro, params, build

    ro, params, build_s = compile_for(cb)
    limit = (mem0 or {}).get("bytes_limit")
    # a chunk that XLA says cannot fit the device: halve it (unless the user chose the size) and compile again
    while chunk_batch is None and limit and cb > 1 and (xla_bytes(ro.memory) or 0) > MEMORY_HEADROOM * limit:
        _say(log, f"bench mjx: {cb} robots need more than {MEMORY_HEADROOM:.0%} of {limit / 2**30:.1f} GiB; halving")
        chunks, cb = plan_chunks(batch, max(1, cb // 2))
        scale_padded = np.concatenate([scale, np.ones(chunks * cb - batch)])
        ro, params, b = compile_for(cb)
        build_s += b
    compile_s = ro.compile_s
    lower_s = ro.lower_s
    _say(log, f"bench mjx: running {batch} robots as {chunks} chunk(s) of {cb}")
    walls, res0 = [], None
    acc = {"sq": [], "n": [], "fell": [], "solves": [], "bticks": []}
    for c in range(chunks):
        sc = jnp.asarray(scale_padded[c * cb:(c + 1) * cb], jnp.float32)
        t0 = time.perf_counter()
        res = ro(params, commands, sc, settle)
        jax.block_until_ready(res)
        walls.append(time.perf_counter() - t0)
        keep = min(cb, batch - c * cb)
        acc["sq"].append(np.asarray(res.sq_err)[:keep])
        acc["n"].append(np.asarray(res.n_err)[:keep])
        acc["fell"].append(np.asarray(res.fell)[:keep])
        acc["solves"].append(np.asarray(res.mpc_solves)[:keep])
        acc["bticks"].append(int(np.asarray(res.batch_mpc_ticks)))
        if c == 0:
            res0 = res
        _say(log, f"bench mjx: chunk {c + 1}/{chunks}: {walls[-1]:.2f} s")
    wall = float(sum(walls))
    sq, n_err = np.concatenate(acc["sq"]), np.concatenate(acc["n"])
    rmse = np.sqrt(sq / np.maximum(n_err, 1)[:, None])
    fell = np.concatenate(acc["fell"])
    solves = np.concatenate(acc["solves"])
    mem = device_memory(dev)
    jax.monitoring.unregister_event_listener(events)
    peak = (mem or {}).get("peak_bytes_in_use")
    out = {
        "robots": batch,
        "device": f"{dev.platform}:{getattr(dev, 'device_kind', str(dev))}",
        "jax": jax.__version__,
        "sim_seconds_per_robot": round(sim_s, 3),
        "ticks": ticks,
        "chunks": chunks,
        "chunk_batch": cb,
        "wall_s": round(wall, 3),
        "chunk_wall_s": [round(w, 3) for w in walls],
        "compile_s": round(compile_s + build_s, 2),
        "compile": {"build_s": round(build_s, 2), "lower_s": round(lower_s, 2),
                    "xla_compile_s": round(compile_s - lower_s, 2),
                    "cache_dir": cache_dir, "cache_hits": events.hits, "cache_misses": events.misses},
        "robot_s_per_wall_s": round(batch * sim_s / wall, 2),
        "steps_per_s": round(batch * ticks / wall, 1),
        "mpc_solves_per_s": round(float(solves.sum()) / wall, 1),
        "batched_mpc_ticks": max(acc["bticks"]),
        "batched_mpc_solves_per_s": round(cb * sum(acc["bticks"]) / wall, 1),
        "falls": int(fell.sum()),
        "vel_rmse_mean": [round(float(x), 4) for x in rmse.mean(axis=0)],
        "vel_rmse_robot0": [round(float(x), 4) for x in rmse[0]],
        "memory": {
            "bytes_per_robot": None if peak is None else int(round(peak / cb)),
            "peak_bytes_in_use": peak,
            "bytes_limit": (mem or {}).get("bytes_limit"),
            "xla": ro.memory,
            "xla_bytes_per_robot": None if xla_bytes(ro.memory) is None else int(round(xla_bytes(ro.memory) / cb)),
        },
        "mjx": {**cfg.mjx.model_dump(), "timestep": float(ro.model.opt.timestep),
                "collisions": "4 foot spheres vs floor", "state": "ground truth (qpos/qvel), contacts from forces"},
    }
    res = res0
    if breakdown:
        parts = time_tick_parts(cfg, cb, log=log)
        tick_ms = 1e3 * (wall / chunks) / ticks
        share = float(np.mean(acc["bticks"])) / ticks
        parts.update({"rollout_tick_ms": round(tick_ms, 3), "mpc_tick_share": round(share, 4),
                      "sum_ms": round(parts["physics_ms"] + parts["controller_ms"] + share * parts["mpc_ms"], 3)})
        out["tick_parts"] = parts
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


def time_tick_parts(cfg: RunConfig, batch: int, steps: int = 25, repeats: int = 3, log=None) -> dict:
    """Where a tick's time goes at ``batch`` robots: each part jitted alone as a ``scan`` of ``steps`` ticks.

    ``physics_ms``: ``mjx.step`` of the batch (standing start, the controller's torques held); ``controller_ms``:
    the controller's two per-tick halves without the MPC (``tick_pre_mpc`` + ``tick_post_mpc``); ``mpc_ms``: one
    batched MPC solve (``tick_mpc``, QP build and ADMM), paid on the ticks where some robot replans
    (``mpc_one_iteration_ms``: the same with one ADMM iteration, i.e. mostly condensing, scaling and the KKT
    factorisation: with zero, XLA would drop the unused factorisation). Milliseconds
    per tick, best of ``repeats``; the rollout's tick costs about physics + controller + (MPC share) x mpc.
    """
    import jax
    import jax.numpy as jnp

    from talk2escape.control.jax_locomotion import (initial_state, params_from_config, robot_constants,
                                                    tick_mpc, tick_post_mpc, tick_pre_mpc)
    from talk2escape.sim.mjx_scene import Go2Layout, build_mjx_model, import_mjx
    from talk2escape.tuning.mjx_rollout import observe

    mjx = import_mjx()

    mcfg = cfg.mjx
    model = build_mjx_model(cfg, mcfg)
    layout = Go2Layout(model)
    mx = mjx.put_model(model)
    consts = robot_constants(cfg.locomotion)
    horizon = int(cfg.locomotion.mpc_horizon)
    threshold, cone = float(mcfg.contact_threshold), mcfg.cone
    d0 = mjx.make_data(mx).replace(qpos=jnp.asarray(layout.qpos_stand), ctrl=jnp.asarray(layout.ctrl_stand))
    d0 = jax.jit(mjx.forward)(mx, d0)
    bc = lambda x: jnp.broadcast_to(x, (batch,) + x.shape)  # noqa: E731
    data = jax.tree_util.tree_map(bc, d0)
    params = jax.tree_util.tree_map(bc, params_from_config(cfg.locomotion))
    cmd = jnp.broadcast_to(jnp.asarray([0.5, 0.0, 0.0], jnp.float32), (batch, 3))
    obs_fn = jax.vmap(lambda d: observe(layout, d, threshold, cone))
    pre = jax.vmap(lambda pp, ss, oo, cc: tick_pre_mpc(pp, consts, ss, oo, cc, horizon))
    post = jax.vmap(lambda pp, ss, cc, oo, mo, nn: tick_post_mpc(pp, consts, ss, cc, oo, mo, nn))
    mpc = jax.vmap(lambda pp, ss, pb: tick_mpc(pp, consts, ss, pb, mcfg.qp_iterations, mcfg.qp_rho, kkt=mcfg.qp_kkt))
    mpc_one_iteration = jax.vmap(lambda pp, ss, pb: tick_mpc(pp, consts, ss, pb, 1, mcfg.qp_rho, kkt=mcfg.qp_kkt))

    def f32(f):
        def g(*a):
            with jax.default_matmul_precision(mcfg.matmul_precision):
                return f(*a)
        return jax.jit(g)

    @f32
    def physics(d):
        return jax.lax.scan(lambda d, _: (jax.vmap(lambda x: mjx.step(mx, x))(d), None), d, None, length=steps)[0]

    @f32
    def controller(s, d):
        obs = obs_fn(d)

        def body(s, _):
            s, ctx, _, need = pre(params, s, obs, cmd)
            s, tau = post(params, s, ctx, obs, (s.forces, s.qp_x, s.qp_y), need)
            return s, None
        return jax.lax.scan(body, s, None, length=steps)[0]

    def solver(mpc_fn):
        @f32
        def solve(s, d):
            obs = obs_fn(d)
            _, _, problem, _ = pre(params, s, obs, cmd)

            def body(s, _):  # the warm start carries from solve to solve, so that XLA cannot hoist the solve
                f, x, y = mpc_fn(params, s, problem)
                return s._replace(forces=f, qp_x=x, qp_y=y, has_qp=jnp.ones_like(s.has_qp)), None
            return jax.lax.scan(body, s, None, length=steps)[0]
        return solve

    state = jax.jit(jax.vmap(lambda p, o: initial_state(p, o, horizon)))(params, obs_fn(data))
    out = {"batch": batch, "steps": steps}
    for name, fn, args in (("physics_ms", physics, (data,)), ("controller_ms", controller, (state, data)),
                           ("mpc_ms", solver(mpc), (state, data)),
                           ("mpc_one_iteration_ms", solver(mpc_one_iteration), (state, data))):
        t0 = time.perf_counter()
        comp = fn.lower(*args).compile()
        c = time.perf_counter() - t0
        jax.block_until_ready(comp(*args))
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(comp(*args))
            best = min(best, time.perf_counter() - t0)
        out[name] = round(1e3 * best / steps, 3)
        out[name.replace("_ms", "_compile_s")] = round(c, 1)
        _say(log, f"bench mjx: {name} {out[name]} ms per tick at {batch} robots (compiled in {c:.1f} s)")
    return out
