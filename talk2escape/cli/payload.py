"""``t2e payload serve``: the servo camera on the robot's onboard computer, published over DDS."""

from __future__ import annotations

import signal
import socket
import threading
from pathlib import Path
from typing import Optional

import typer

from talk2escape.cli.common import ConfigOpt, SetOpt, build_config

app = typer.Typer(no_args_is_help=True)


def _fail(message: str, code: int = 2) -> None:
    typer.echo(f"t2e payload serve: {message}", err=True)
    raise typer.Exit(code)


def check_interface(network: str) -> None:
    interfaces = [name for _, name in socket.if_nameindex()]
    if network not in interfaces:
        _fail(f"no network interface {network!r} on this computer (have: {', '.join(interfaces)})")


def init_dds(network: str, domain_id: int) -> None:
    """``ChannelFactoryInitialize`` with a clear error for a missing package or interface."""
    check_interface(network)
    try:
        from unitree_sdk2py.core.channel import ChannelFactoryInitialize
    except ImportError as e:
        _fail(f"unitree_sdk2py is not installed ({e}): pip install '.[hardware]'")
    try:
        ChannelFactoryInitialize(domain_id, network)
    except Exception as e:
        _fail(f"cannot start DDS on {network} (domain {domain_id}): {e}")


@app.command("serve")
def serve(
    network: str = typer.Option(..., "--network", help="Network interface that reaches the robot, e.g. eth0."),
    domain_id: int = typer.Option(0, "--domain-id", min=0, max=232, help="DDS domain (the Go2 uses 0)."),
    servo_port: Optional[str] = typer.Option(None, "--servo-port",
                                             help="Dynamixel serial device (default /dev/ttyUSB0)."),
    servo_id: Optional[int] = typer.Option(None, "--servo-id", help="Dynamixel id (default 1)."),
    baud: Optional[int] = typer.Option(None, "--baud", help="Dynamixel baud rate (default 57600)."),
    width: Optional[int] = typer.Option(None, "--width", help="RealSense resolution (default 640)."),
    height: Optional[int] = typer.Option(None, "--height", help="RealSense resolution (default 480)."),
    fps: Optional[int] = typer.Option(None, "--fps", help="RealSense stream rate (default 30)."),
    frame_rate: Optional[float] = typer.Option(None, "--frame-rate", help="Frames published per second (default 10)."),
    servo_rate: Optional[float] = typer.Option(None, "--servo-rate",
                                               help="Servo states published per second (default 100)."),
    clock: Optional[str] = typer.Option(None, "--clock", help="lowstate (the robot's tick, default) | host."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Publish the Dynamixel servo and the RealSense camera on rt/t2e/payload/* until SIGINT/SIGTERM."""
    cfg = build_config(config, set_, **{
        "payload.servo_port": servo_port, "payload.servo_id": servo_id, "payload.baud": baud,
        "payload.camera_width": width, "payload.camera_height": height, "payload.camera_fps": fps,
        "payload.frame_rate_hz": frame_rate, "payload.servo_rate_hz": servo_rate, "payload.clock": clock})
    p = cfg.payload
    check_interface(network)

    from talk2escape.robot.payload_hw import DynamixelServo, HardwarePayload, PayloadHardwareError, RealSenseCamera

    # devices first: a missing one fails before anything joins the network
    servo = camera = None
    try:
        servo = DynamixelServo(p.servo_port, p.baud, p.servo_id, max_speed_rad_s=cfg.servo.max_speed,
                               direction=p.servo_direction)
        camera = RealSenseCamera(p.camera_width, p.camera_height, p.camera_fps, serial=p.camera_serial)
    except PayloadHardwareError as e:
        if servo is not None:
            servo.close()
        _fail(str(e))

    from talk2escape.robot.payload_dds import LowStateClock, PayloadServer, PayloadTimeout

    init_dds(network, domain_id)
    if p.clock == "lowstate":
        try:
            robot_clock = LowStateClock(p.tick_s)
        except PayloadTimeout as e:
            camera.close()
            servo.close()
            _fail(f"{e} (--clock host)")
    else:
        import time

        robot_clock = time.time
    payload = HardwarePayload(servo, camera, robot_clock)
    server = PayloadServer(payload, robot_clock, frame_rate_hz=p.frame_rate_hz, servo_rate_hz=p.servo_rate_hz)

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    server.start()
    k = camera.intrinsics
    typer.echo(f"payload ready on {network} domain {domain_id}: Dynamixel id {p.servo_id} on {p.servo_port} "
               f"({p.baud} baud), RealSense {k.width}x{k.height}@{p.camera_fps}; frames at {p.frame_rate_hz:g} Hz, "
               f"servo state at {p.servo_rate_hz:g} Hz, clock {p.clock}", err=False)
    while not stop.is_set():
        stop.wait(0.5)
    server.stop()
    payload.close()
    s = server.stats
    typer.echo(f"payload stopped: {s.frames_published} frames, {s.servo_states_published} servo states, "
               f"{s.commands_applied} commands ({s.frames_failed} frames failed"
               + (f"; last error {s.last_error}" if s.last_error else "") + ")")
