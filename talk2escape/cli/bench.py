"""``t2e bench``: benchmarks that print JSON."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from talk2escape.cli.common import ConfigOpt, SetOpt, build_config, print_json

app = typer.Typer(no_args_is_help=True)
EPISODE_BENCH_DEFAULTS = ["navigation.agent=mapgpt", "dialogue.oracle=geodesic", "dialogue.trigger=deviation"]


@app.command("capture")
def capture(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    captures: int = typer.Option(20, help="Number of four-view captures."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Wall time of rendering a four-view capture (the servo travel is simulated time, reported apart)."""
    from talk2escape.bench.capture import run_capture_bench

    result = run_capture_bench(build_config(config, set_), captures)
    print_json(result) if json_ else typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))


@app.command("console")
def console(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    episode_id: str = typer.Option("3", "--episode", "-e", help="Episode id in the built-in dataset."),
    steps: int = typer.Option(5, "--steps", min=1, help="Reasoning steps (one capture each)."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """The web console's time-to-update after a capture, measured in headless Chromium (goal < 500 ms)."""
    from talk2escape.bench.console import run_console_bench

    result = run_console_bench(build_config(config, set_), episode_id, steps)
    print_json(result) if json_ else typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))


@app.command("payload")
def payload(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    seconds: float = typer.Option(8.0, help="Seconds of loopback streaming."),
    width: int = typer.Option(640),
    height: int = typer.Option(480),
    rate: float = typer.Option(10.0, help="Frames per second the server publishes."),
    domain_id: int = typer.Option(231, "--domain-id", help="DDS domain on lo for the loopback run."),
) -> None:
    """Payload frame (de)serialisation cost and the payload topics over DDS on loopback."""
    from talk2escape.bench.payload import loopback, serialization

    result = {"serialization": serialization(), "loopback": loopback(domain_id, width, height, rate, seconds)}
    print_json(result) if json_ else typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))


@app.command("locomotion")
def locomotion(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    push: bool = typer.Option(False, "--push", help="30 N lateral pushes for 0.2 s every 3 s (reported)."),
    friction: Optional[float] = typer.Option(None, "--friction", help="Floor (and foot) friction, e.g. 0.35."),
    estimator: Optional[str] = typer.Option(None, "--estimator", help="kalman | ground_truth (debugging)."),
    slip_patches: bool = typer.Option(False, "--slip-patches",
                                      help="The field preset's mu 0.25 patches on the profile's path, turn included."),
    payload: float = typer.Option(0.0, "--payload", help="kg added to the simulated trunk (the controller is not told)."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Convex-MPC trot on the reference command profile: real-time factor, MPC time, velocity RMSE, falls."""
    from talk2escape.tuning.testbed import run_locomotion_bench

    if estimator not in (None, "kalman", "ground_truth"):
        raise typer.BadParameter("--estimator: kalman | ground_truth")
    if friction is not None and friction <= 0.0:
        raise typer.BadParameter("--friction: must be > 0")
    if payload < 0.0 or payload > 10.0:
        raise typer.BadParameter("--payload: kg between 0 and 10")
    result = run_locomotion_bench(build_config(config, set_), push=push, friction=friction, estimator=estimator,
                                  slip_patches=slip_patches, payload=payload)
    print_json(result) if json_ else typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))


@app.command("fall-recovery")
def fall_recovery(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    trials: int = typer.Option(10, min=1, max=200, help="Seeded pushes."),
    seed: int = typer.Option(0, help="Seed of the pushes (force, direction)."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Seeded pushes that knock the trotting robot over: recovery rate and time to stand again."""
    import sys

    from talk2escape.bench.fall_recovery import run_fall_recovery_bench

    result = run_fall_recovery_bench(build_config(config, set_), trials=trials, seed=seed,
                                     progress=lambda m: print(m, file=sys.stderr, flush=True))
    print_json(result) if json_ else typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))


@app.command("odometry")
def odometry(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    faults: str = typer.Option("field", help="Fault preset (none | mild | field)."),
    details: bool = typer.Option(False, help="Add a 'details' entry (arrival, falls, counters, estimated biases)."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Leg-only vs kiss-icp-fused odometry walking the corridor route under faults (drift vs ground truth)."""
    from talk2escape.bench.odometry import BenchUnavailable, run_odometry_bench

    cfg = build_config(config, set_)
    cfg = cfg.with_overrides({"faults.preset": faults})
    try:
        result = run_odometry_bench(cfg, details=details)
    except BenchUnavailable as exc:
        typer.echo(f"bench odometry: {exc}", err=True)
        raise typer.Exit(2)
    print_json(result) if json_ else typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))


@app.command("goto")
def goto(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    targets: int = typer.Option(20, help="Number of random reachable targets."),
    faults: str = typer.Option("mild", "--faults", help="none | mild | field"),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Point-to-point tracker: random targets in an open room; success = within 0.25 m in ground truth."""
    import sys

    from talk2escape.bench.goto import run_goto_bench

    cfg = build_config(config, set_, **{"faults.preset": faults})
    result = run_goto_bench(cfg, targets, progress=lambda m: print(m, file=sys.stderr, flush=True))
    if json_:
        print_json({k: v for k, v in result.items() if k != "per_target"})
    else:
        typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))


@app.command("episode")
def episode(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    episode_id: str = typer.Option("1", "--episode", "-e", help="Episode id in the dataset (default: built-in 1)."),
    faults: str = typer.Option("field", "--faults", help="none | mild | field"),
    data: Optional[Path] = typer.Option(None, "--data", help="R2R-CE episodes file (default: the built-in dataset)."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
    cpu_breakdown: bool = typer.Option(False, "--cpu-breakdown", help="Also CPU time per component (two process_time "
                                       "calls per timed section: the episode runs a few per cent slower)."),
    profile: Optional[Path] = typer.Option(None, "--profile", help="Also run under cProfile: statistics to this "
                                           ".pstats file, the top functions in the result (slower run)."),
) -> None:
    """One fixed episode (field faults, kiss-icp on): real-time factor, wall time per component, metrics."""
    import sys

    from talk2escape.bench.episode import run_episode_bench

    # the fixed episode: the README's rescue episode (mapgpt, geodesic oracle); --set overrides these
    cfg = build_config(config, [*EPISODE_BENCH_DEFAULTS, *(set_ or [])], **{"faults.preset": faults})
    try:
        result = run_episode_bench(cfg, episode_id, data=data, cpu_breakdown=cpu_breakdown, profile=profile,
                                   progress=lambda m: print(f"[bench episode] {m}", file=sys.stderr, flush=True))
    except (KeyError, ValueError, FileNotFoundError) as exc:
        typer.echo(f"bench episode: {exc}", err=True)
        raise typer.Exit(2) from None
    print_json(result) if json_ else typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))


@app.command("mjx")
def mjx_bench(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    batch: Optional[int] = typer.Option(None, "--batch", help="Robots in one batch (default: 4096 on a GPU, 4 on CPU)."),
    seconds: Optional[float] = typer.Option(None, "--seconds",
                                            help="Simulated seconds of the profile (default: all 18 on a GPU, 3 on CPU)."),
    cpu_reference: bool = typer.Option(True, "--cpu-reference/--no-cpu-reference",
                                       help="Also run the CPU controller (speed and equivalence)."),
    chunk_batch: Optional[int] = typer.Option(None, "--chunk-batch",
                                              help="Robots per compiled rollout; a larger --batch runs as sequential "
                                                   "chunks of this size (default: up to 65536, smaller where XLA's "
                                                   "memory analysis says it does not fit)."),
    compile_cache: Optional[Path] = typer.Option(None, "--compile-cache",
                                                 help="Folder of JAX's persistent compilation cache (default: "
                                                      "$T2E_JAX_CACHE, else ~/.cache/talk2escape/jax)."),
    no_compile_cache: bool = typer.Option(False, "--no-compile-cache", help="Compile without the persistent cache."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress lines on stderr."),
    breakdown: bool = typer.Option(False, "--breakdown", help="Also time physics, controller and one MPC solve "
                                   "per tick, each alone, at the chunk size (\"tick_parts\" in the output)."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """The JAX controller on MuJoCo MJX, batched, vs the CPU controller: throughput and equivalence."""
    try:
        import jax
        from talk2escape.sim.mjx_scene import import_mjx
        import_mjx()
    except ImportError as exc:
        typer.echo(f"bench mjx: needs the 'mjx' extra (pip install '.[mjx]'): {exc}", err=True)
        raise typer.Exit(2)
    from talk2escape.bench.mjx import default_cache_dir, run_mjx_bench

    gpu = jax.devices()[0].platform != "cpu"
    batch = batch if batch is not None else (4096 if gpu else 4)
    seconds = seconds if seconds is not None else (18.0 if gpu else 3.0)
    cache = None if no_compile_cache else str(compile_cache or default_cache_dir())
    t_start = time.perf_counter()
    log = None if quiet else (lambda msg: typer.echo(f"[{time.perf_counter() - t_start:6.1f} s] {msg}", err=True))
    try:
        result = run_mjx_bench(build_config(config, set_), batch=batch, seconds=seconds, cpu_reference=cpu_reference,
                               chunk_batch=chunk_batch, compile_cache=cache, log=log, breakdown=breakdown)
    except ValueError as exc:
        typer.echo(f"bench mjx: {exc}", err=True)
        raise typer.Exit(2)
    print_json(result) if json_ else typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))


@app.command("mjx-tune")
def mjx_tune(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    population: int = typer.Option(16, help="Parameter sets per generation."),
    seeds: int = typer.Option(64, help="Disturbance seeds per parameter set (robots = population x seeds)."),
    generations: int = typer.Option(8, help="CMA-ES generations (one batched rollout each)."),
    cpu: bool = typer.Option(True, "--cpu/--no-cpu", help="Re-score default and best on the CPU controller."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """CMA-ES over the example locomotion space, each generation one MJX rollout (the mjx backend of tuning)."""
    try:
        import jax  # noqa: F401
        from talk2escape.sim.mjx_scene import import_mjx
        import_mjx()
    except ImportError as exc:
        typer.echo(f"bench mjx-tune: needs the 'mjx' extra (pip install '.[mjx]'): {exc}", err=True)
        raise typer.Exit(2)
    from talk2escape.tuning.mjx_population import run_population_search

    if population < 2 or seeds < 1 or generations < 1:
        raise typer.BadParameter("--population >= 2, --seeds >= 1, --generations >= 1")
    result = run_population_search(build_config(config, set_), population, seeds, generations, cpu=cpu)
    print_json(result) if json_ else typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))


@app.command("bridge")
def bridge(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    domain_id: int = typer.Option(201, "--domain-id", help="DDS domain on lo for the run."),
    roundtrips: int = typer.Option(2000, help="LowCmd -> LowState round trips to time."),
    seconds: float = typer.Option(3.0, help="Seconds of rt/lowstate counting."),
    poll_us: float = typer.Option(100.0, "--poll-us", help="How often the client polls rt/lowstate (us); the "
                                  "bridge's own wait for a command is bridge.cmd_poll_s."),
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """`t2e sim serve` from a client on loopback: rt/lowstate rate, LowCmd->LowState round trip, real-time
    factor while serving, sport Move tracking (ground truth)."""
    from talk2escape.bench.bridge import run_bridge_bench

    extra = [a for s in (set_ or []) for a in ("--set", s)]
    result = run_bridge_bench(domain_id, rate_window_s=seconds, roundtrips=roundtrips, bridge_args=extra,
                              poll_s=poll_us * 1e-6)
    print_json(result) if json_ else typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))


@app.command("deploy")
def deploy_bench(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    domain_id: int = typer.Option(202, "--domain-id", help="DDS domain on lo for the run."),
    out: Optional[Path] = typer.Option(None, "--out", help="Folder for the run folder."),
    fault: bool = typer.Option(False, "--fault", help="The bridge stops publishing rt/lowstate 8 s after our "
                               "controller takes over: the watchdog must damp."),
    max_steps: int = typer.Option(4, "--max-steps"),
) -> None:
    """`t2e deploy --trigger repeat --mllm offline` against `t2e sim serve`, judged by the bridge's ground truth:
    did the robot walk to the waypoints it chose."""
    from talk2escape.bench.bridge import run_deploy_bench

    bridge_args = ["--set", "bridge.frame_rate_hz=2"] + (["--set", "bridge.stop_lowstate_after_s=8"] if fault else [])
    deploy_args = ["--instruction", "Walk forward to the table and stop.", "--trigger", "repeat", "--mllm", "offline",
                   "--max-steps", str(max_steps), "--set", "navigation.depth_odometry=false"]
    result = run_deploy_bench(domain_id, out, deploy_args, bridge_args)
    print_json(result) if json_ else typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))


@app.command("sysid")
def sysid(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    reality: str = typer.Option("random:1", "--reality", help="random:SEED or FILE.yaml: the robot the bridge plays."),
    seconds: float = typer.Option(60.0, "--seconds", help="Excitation seconds of the fit log."),
    heldout_seconds: float = typer.Option(40.0, "--heldout-seconds", help="Excitation seconds of the held-out log."),
    workers: int = typer.Option(2, "--workers", help="Threads replaying the logs in the fit."),
    window_stride: int = typer.Option(1, "--window-stride", min=1, help="The fit's last pass replays every n-th "
                                      "window (t2e sysid fit --window-stride)."),
    domain_id: int = typer.Option(213, "--domain-id", help="DDS domain on lo."),
    out: Optional[Path] = typer.Option(None, "--out", help="Keep the logs, the fit and truth.yaml here (an earlier "
                                                                "run's folder, with both logs, truth.yaml and "
                                                                "bridge.json, is fitted again, not collected)."),
) -> None:
    """The identification chain on loopback: serve a reality, collect, fit, replay a held-out log; truth last."""
    from talk2escape.bench.sysid import SysidBenchError, run_sysid_bench

    try:
        result = run_sysid_bench(reality, seconds, heldout_seconds, domain_id, workers, out, window_stride)
    except SysidBenchError as exc:
        typer.echo(f"t2e bench sysid: {exc}", err=True)
        raise typer.Exit(1) from None
    print_json(result) if json_ else typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))


@app.command("map-fusion")
def map_fusion(
    json_: bool = typer.Option(False, "--json", help="Print JSON only."),
    steps: int = typer.Option(8, "--steps", help="4-view steps through a house (each fused once per repeat)."),
    backend: str = typer.Option("numba", "--backend", help="numba (the agent's) | open3d_vbg | open3d_scalable | "
                                "vdbfusion | all"),
    width: int = typer.Option(320, "--width", help="Depth image width (px)."),
    height: int = typer.Option(240, "--height", help="Depth image height (px)."),
    repeats: int = typer.Option(3, "--repeats", help="Passes over the steps, each into a fresh map."),
) -> None:
    """The GTA-style agent's map: ms per 4-view step to fuse the depth views and derive the floor grid and frontiers."""
    from talk2escape.bench.map_fusion import BACKENDS, run_map_fusion_bench

    if backend != "all" and backend not in BACKENDS:
        typer.echo(f"--backend {backend!r}: expected all or one of {', '.join(BACKENDS)}", err=True)
        raise typer.Exit(2)
    result = run_map_fusion_bench(steps, backend, width=width, height=height, repeats=repeats)
    print_json(result) if json_ else typer.echo("\n".join(f"{k}: {v}" for k, v in result.items()))
