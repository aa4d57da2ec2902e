"""``t2e sim``: export the scene, render the four views, videos, serve the robot over DDS, reality files."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from talk2escape.cli.common import ConfigOpt, SetOpt, build_config

app = typer.Typer(no_args_is_help=True)


@app.command("export")
def export(
    out: Path = typer.Option(..., "--out", help="Folder for scene.xml, assets and config.yaml."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Write the composed scene as standalone MJCF (open it with `python -m mujoco.viewer --mjcf=...`)."""
    from talk2escape.sim.export import export_scene

    cfg = build_config(config, set_)
    path = export_scene(cfg, out)
    typer.echo(f"wrote {path}  (view it: python -m mujoco.viewer --mjcf={path})")


@app.command("views")
def views(
    out: Path = typer.Option(..., "--out", help="Folder for the PNG files."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
    settle: float = typer.Option(0.5, help="Seconds of simulated standing before the sweep."),
) -> None:
    """Sweep the servo camera to 0/90/180/270 deg and save RGB, depth, labels and a contact sheet."""
    import imageio.v3 as iio
    import numpy as np

    from talk2escape.robot.capture import capture_views
    from talk2escape.sim.robot import SimGo2
    from talk2escape.sim.views import contact_sheet, depth_to_color, segmentation_to_color

    cfg = build_config(config, set_)
    out.mkdir(parents=True, exist_ok=True)
    cfg.save(out)
    robot = SimGo2(cfg)
    for _ in range(int(settle / robot.dt)):
        robot.step()
    start = robot.ground_truth().matrix()  # odometry frame = where the robot stood when it started
    views_ = capture_views(robot, cfg.servo, np.linalg.inv(start) @ robot.ground_truth().matrix())
    for v in views_:
        stem = out / f"view_{v.heading_deg:03d}"
        iio.imwrite(f"{stem}_rgb.png", v.rgb)
        iio.imwrite(f"{stem}_depth.png", depth_to_color(v.depth, cfg.camera.depth_max))
        iio.imwrite(f"{stem}_labels.png", segmentation_to_color(v.segmentation))
        np.save(f"{stem}_depth_m.npy", v.depth)
        labels = [v.frame.labels[i] for i in np.unique(v.segmentation) if i]
        typer.echo(f"{v.heading_deg:3d} deg: servo {np.degrees(v.servo_angle):6.1f} deg, t={v.time:.3f} s, "
                   f"labels: {', '.join(labels)}")
    iio.imwrite(out / "contact_sheet.png", contact_sheet(views_, cfg.camera.depth_max))
    typer.echo(f"wrote {out}/contact_sheet.png")
    robot.close()


@app.command("walk")
def walk(
    out: Path = typer.Option(..., "--out", help="Video file: .mp4 or .gif."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
    fps: int = typer.Option(30, help="Frames per second of the video."),
    width: int = typer.Option(640),
    height: int = typer.Option(480),
) -> None:
    """Render the MPC trot offscreen (stand, walk forward, turn, stop) with a camera that tracks the base."""
    from talk2escape.tuning.testbed import render_walk

    if out.suffix.lower() not in (".mp4", ".gif"):
        raise typer.BadParameter("--out must end in .mp4 or .gif")
    out.parent.mkdir(parents=True, exist_ok=True)
    info = render_walk(build_config(config, set_), str(out), fps=fps, width=width, height=height)
    typer.echo(f"wrote {info['out']}: {info['frames']} frames, {info['sim_time_s']:.1f} s simulated, "
               f"final pose {info['final_pose']}, mode {info['final_mode']}")


def _load_reality_into(cfg, spec: str, out: Optional[Path]):
    """``cfg`` with the reality ``spec`` in its robot section, and its world keys for the bridge's scene (None when
    nominal); one log line without the values (the deploy side must not learn them), the values only into
    ``out``. A bad reality: one line and exit 2."""
    from talk2escape.config import ConfigError
    from talk2escape.sim.reality import apply_reality, load_reality

    try:
        r = load_reality(spec)
        cfg = apply_reality(cfg, r)
    except (ValueError, ConfigError) as exc:
        typer.echo(f"t2e sim serve: --reality: {' '.join(str(exc).split())}", err=True)
        raise typer.Exit(2) from None
    if out is not None:
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(f"# the reality t2e sim serve simulated (--reality {spec})\n" + r.to_yaml())
        except OSError as exc:
            typer.echo(f"t2e sim serve: --reality-out {out}: {exc.strerror or exc}", err=True)
            raise typer.Exit(2) from None
    where = f"; its values are in {out}" if out is not None else "; its values are not shown"
    typer.echo(f"t2e sim serve: reality loaded from {spec}{where}", err=True)
    missing = r.unsimulated()
    if missing:
        typer.echo(f"t2e sim serve: reality keys accepted but not simulated: {', '.join(missing)}", err=True)
    return cfg, r.world_reality()


def _log_world_reality(robot) -> None:
    """Which world keys the scene holds and which it skipped (names only: the values stay in this process)."""
    live = robot.scene.live
    if live is None:
        return
    if live.simulated:
        typer.echo(f"t2e sim serve: reality world keys simulated: {', '.join(live.simulated)}", err=True)
    for note in live.notes:
        typer.echo(f"t2e sim serve: {note}", err=True)


@app.command("reality")
def reality_cmd(
    example: bool = typer.Option(False, "--example", help="Print a commented example reality file."),
    random_seed: Optional[int] = typer.Option(None, "--random", help="Print a reality drawn from the plausible ranges "
                                              "with this seed (what --reality random:SEED simulates)."),
    check: Optional[Path] = typer.Option(None, "--check", help="Validate a reality file (prints ok or the error)."),
) -> None:
    """Reality files for `t2e sim serve --reality`: how the simulated Go2 differs from the nominal model."""
    from talk2escape.sim.reality import EXAMPLE_YAML, load_reality, random_reality

    if sum((example, random_seed is not None, check is not None)) != 1:
        typer.echo("t2e sim reality: give one of --example, --random SEED, --check FILE", err=True)
        raise typer.Exit(2)
    if example:
        typer.echo(EXAMPLE_YAML, nl=False)
    elif random_seed is not None:
        if random_seed < 0:
            typer.echo("t2e sim reality: --random: the seed must be >= 0", err=True)
            raise typer.Exit(2)
        typer.echo(f"# t2e sim reality --random {random_seed}\n" + random_reality(random_seed).to_yaml(), nl=False)
    else:
        try:
            r = load_reality(check)
        except ValueError as exc:
            typer.echo(f"t2e sim reality: {' '.join(str(exc).split())}", err=True)
            raise typer.Exit(2) from None
        typer.echo(f"{check}: ok ({'nominal' if r.is_nominal() else 'keys: ' + ', '.join(r.model_dump(exclude_none=True))})")


@app.command("serve")
def serve(
    network: str = typer.Option("lo", "--network", help="Network interface DDS binds to (lo for this machine)."),
    domain_id: int = typer.Option(0, "--domain-id", help="DDS domain id (the real Go2 uses 0)."),
    world: Optional[str] = typer.Option(None, "--world", help="World name (demo_room, house, open_room, ...) or an "
                                        "episode scene id (t2e/house_s0007). Default: world.name."),
    faults: Optional[str] = typer.Option(None, "--faults", help="none | mild | field"),
    payload: bool = typer.Option(True, "--payload/--no-payload", help="Serve the servo camera topics."),
    seconds: Optional[float] = typer.Option(None, "--seconds", help="Stop after this much simulated time."),
    reality: Optional[str] = typer.Option(None, "--reality", help="A reality for the simulated robot: FILE.yaml or "
                                          "random:SEED (how it differs from the nominal model; `t2e sim reality "
                                          "--example`). Its values stay in this process."),
    reality_out: Optional[Path] = typer.Option(None, "--reality-out", help="Write the reality's values here (YAML), "
                                               "for a benchmark that needs the truth afterwards."),
    hang: bool = typer.Option(False, "--hang", help="Hold the trunk as a test stand does (sim.hang_clearance_m above "
                              "the standing height, feet in the air), for a hanging excitation plan."),
    episode: Optional[str] = typer.Option(None, "--episode", "-e", help="Serve this episode's house with the robot "
                                          "at its start (a deployment then drives the episode; t2e validate "
                                          "--episode re-runs it)."),
    data: Optional[Path] = typer.Option(None, "--data", help="Episodes file or shipped split for --episode "
                                        "(default: the built-in dataset)."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """The MuJoCo Go2 with its payload as a DDS robot: rt/lowstate, rt/lowcmd, rt/sportmodestate, the sport and
    motion_switcher services, the payload topics. Prints one line when ready; stops on SIGINT/SIGTERM."""
    import json
    import signal
    import sys

    from talk2escape.robot.unitree_dds import DdsError

    cfg = build_config(config, set_, **{"faults.preset": faults, "sim.hang": True if hang else None})
    world_reality = None
    if reality is not None:
        cfg, world_reality = _load_reality_into(cfg, reality, reality_out)
    elif reality_out is not None:
        typer.echo("t2e sim serve: --reality-out needs --reality", err=True)
        raise typer.Exit(2)
    sys.setswitchinterval(0.0005)  # DDS and payload threads must not hold the GIL for the default 5 ms
    from talk2escape.robot.unitree_dds import raise_priority

    note = raise_priority(cfg.bridge.nice)
    if note:
        typer.echo(f"t2e sim serve: {note}", err=True)
    import os

    sys.stdout.flush()
    real_stdout = os.dup(1)
    os.dup2(2, 1)  # Unitree's SDK servers print as they start: keep stdout for the one ready line
    start = None
    if episode is not None:
        from talk2escape.navigation.episodes import find_episode, load_default_episodes, load_episodes

        try:
            ep = find_episode(load_episodes(data) if data else load_default_episodes(), episode)
        except (KeyError, FileNotFoundError, ValueError) as exc:
            typer.echo(f"t2e sim serve: --episode {episode}: {exc}", err=True)
            raise typer.Exit(2) from None
        world = ep.scene_id
        start = (float(ep.start_ours[0]), float(ep.start_ours[1]), float(ep.start_yaw))
    try:
        from talk2escape.sim.bridge import SimBridge

        bridge = SimBridge(cfg, world_name=world, start=start, payload=payload, world_reality=world_reality)
        _log_world_reality(bridge.robot)
        bridge.open(domain_id, network)
    except (DdsError, ValueError) as exc:
        typer.echo(f"t2e sim serve: {exc}", err=True)
        raise typer.Exit(2) from None
    finally:
        sys.stdout.flush()
        os.dup2(real_stdout, 1)
        os.close(real_stdout)

    def on_signal(signum, frame):
        bridge.stop()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    def ready() -> None:
        print(f"t2e sim serve: ready on {network} domain {domain_id} (world {bridge.world_name}, faults "
              f"{cfg.faults.preset}{', reality' if reality else ''}{', hung' if cfg.sim.hang else ''}): rt/lowstate {cfg.bridge.rate_hz:g} Hz, sport and motion_switcher services"
              f"{', payload topics' if payload else ''}", flush=True)

    from talk2escape.robot.unitree_dds import make_realtime

    note = make_realtime(cfg.bridge.realtime_priority)  # after set-up: the render process stays normal
    if note:
        typer.echo(f"t2e sim serve: {note}", err=True)
    try:
        bridge.serve(ready=ready, max_sim_s=seconds)
    finally:
        summary = bridge.summary()
        bridge.close()
        print("t2e sim serve: stopped " + json.dumps(summary), file=sys.stderr, flush=True)
    import os

    sys.stdout.flush()
    os._exit(0)  # CycloneDDS' Python threads can hang the interpreter's teardown; everything is written
