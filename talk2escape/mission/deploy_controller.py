"""The deployment's low-level controller: our MPC locomotion on ``rt/lowcmd`` in a process of its own.

Why a process: the navigation stack does work that holds Python's GIL for milliseconds to a tenth
of a second at a time (kiss-icp registration, the tracker's IPOPT planner, PNG encoding, the MLLM
client). In one process that work would stall the 500 Hz leg controller, and a trotting robot whose
swing legs miss a few commands falls. So ``t2e deploy --mode lowlevel`` runs the controller here, as
the Go2 runs its own sport service: the controller process releases the robot's sport service
(motion_switcher), then serves the same sport API under the name ``t2e_sport`` (Move, StopMove,
StandUp, StandDown, Damp, ...) with the project's :class:`~talk2escape.control.sport_service.SportService`
and publishes its estimate on ``rt/t2e/sportmodestate``; the navigation process drives it exactly as
it drives the Go2's own controller in ``--mode sport``. The watchdog runs here, next to the motors.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import queue
import sys
import threading
import time
from typing import Callable

from talk2escape.config import RunConfig

TOPIC_LOCAL_SPORTMODESTATE = "rt/t2e/sportmodestate"  # the estimate of the deployment's own controller


LOG_EVERY_TICKS = 50  # a batch of the 500 Hz log every 0.1 s


def _controller_main(conn, cfg_json: str, network: str, domain_id: int, log_queue=None) -> None:  # pragma: no cover

    from talk2escape.control.kinematics import LegKinematics
    from talk2escape.control.sport_service import SportService
    from talk2escape.mission.lowlevel_log import LowLevelBuffer
    from talk2escape.robot.sport_rpc import LOCAL_SPORT_SERVICE, start_sport_server
    from talk2escape.robot.unitree import RobotConnectionError, SafetyStop, UnitreeGo2
    from talk2escape.robot.unitree_dds import DdsError, RawWriter, raise_priority
    from talk2escape.robot.unitree_wire import encode_sportmodestate

    import os

    os.dup2(2, 1)  # Unitree's SDK prints to stdout; the deployment's stdout carries its --json result only
    sys.stdout = sys.stderr
    cfg = RunConfig.from_dict(json.loads(cfg_json))
    if cfg.deploy.swing_damping_on_board:
        cfg.locomotion.swing_joint_damping = True  # a network link adds latency: damping on the motor boards
    raise_priority(cfg.deploy.nice)
    sys.setswitchinterval(0.0005)
    try:
        robot = UnitreeGo2(cfg, network, domain_id, lowlevel=True)
        robot.wait_for_state(timeout=2.0)
        # built before the release (half a second and more of set-up): the motors go limp when the sport
        # service lets go, and our controller must be ready to command them
        service = SportService(cfg, robot.dt)
        robot.release_sport_service()
        from unitree_sdk2py.idl.unitree_go.msg.dds_ import SportModeState_

        est_writer = RawWriter(TOPIC_LOCAL_SPORTMODESTATE, SportModeState_)
    except (RobotConnectionError, DdsError) as exc:
        conn.send(("error", str(exc)))
        return
    service.ctrl.fall_recovery = cfg.deploy.auto_recover  # a fall: damp, roll over, stand up (--auto-recover)
    robot.recovering = lambda: service.ctrl.recovering
    requests: queue.SimpleQueue = queue.SimpleQueue()
    calls: dict = {}
    server = start_sport_server(LOCAL_SPORT_SERVICE, lambda: service, lambda n, f, p: requests.put((n, f, p)),
                                lambda: robot.time, lambda: robot.latest.q, calls)
    kin = LegKinematics(cfg.locomotion.payload_mass)
    from talk2escape.robot.unitree_dds import make_realtime

    note = make_realtime(cfg.deploy.realtime_priority)  # the loop, its watchdog and the DDS threads
    if note:
        print(f"t2e deploy: {note}", file=sys.stderr, flush=True)
    every = max(1, round(cfg.deploy.rate_hz / 100.0))  # estimate at 100 Hz
    robot.arm()
    conn.send(("ready", {"rate_hz": cfg.deploy.rate_hz}))
    k = 0
    sit = False
    log = LowLevelBuffer() if log_queue is not None else None

    def flush_log() -> None:
        if log is not None:
            batch = log.take()
            if batch:
                log_queue.put(batch)  # the queue's feeder thread pickles and sends: this call does not block

    try:
        while True:
            if conn.poll():
                msg = conn.recv()
                if msg[0] == "stop":
                    sit = bool(msg[1])
                    break
            states = robot.read_states()  # every state since the last tick, oldest first
            while True:
                try:
                    _, fn, p = requests.get_nowait()
                except queue.Empty:
                    break
                fn(p)
            for state in states:
                cmd = service.update(state)
                if log is not None:
                    log.state(state)
                    if service.ctrl.estimate is not None:
                        log.estimate(state.time, service.ctrl.estimate)
            if service.ctrl.recovery_failed:
                robot.trip("a fall the recovery stand could not get up from: damping")
            robot.write_command(cmd)
            if log is not None:
                log.command(robot.now(), cmd)
            k += 1
            if k % LOG_EVERY_TICKS == 0:
                flush_log()
            est = service.ctrl.estimate
            if est is not None and k % every == 0:
                legs = kin.compute(state.q, state.dq)
                est_writer.write(encode_sportmodestate(
                    time_s=state.time, mode=service.mode_code, gait_type=service.gait_type, position=est.pos,
                    velocity=est.vel, yaw_speed=float((est.R @ est.omega_body)[2]), body_height=float(est.pos[2]),
                    quaternion=state.imu_quat, gyroscope=state.imu_gyro, accelerometer=state.imu_accel,
                    foot_force=state.foot_force, foot_position_body=legs.foot_pos, foot_speed_body=legs.foot_vel))
            robot.step()
        if sit:  # lie down, then damp
            service.stand_down(robot.time, robot.latest.q)
            t0 = robot.time
            while robot.time - t0 < cfg.bridge.stand_down_time + 0.3:
                state = robot.read_state()
                robot.write_command(service.update(state))
                robot.step()
            service.damp(robot.time)
            for _ in range(int(0.2 / robot.dt)):
                robot.write_command(service.update(robot.read_state()))
                robot.step()
        flush_log()
        conn.send(("stopped", {"ticks": robot.stats.ticks, "overruns": robot.stats.overruns, "calls": calls,
                               "commands_sent": robot.stats.commands_sent}))
    except SafetyStop as exc:
        flush_log()
        conn.send(("tripped", exc.cause, {"state_age_at_trip_ms": robot.trip_state_age_ms,
                                          "ticks": robot.stats.ticks, "overruns": robot.stats.overruns}))
        # the watchdog thread keeps the motors damped until the deployment lets go
        while True:
            if conn.poll(0.1):
                if conn.recv()[0] == "stop":
                    break
    except (EOFError, BrokenPipeError):  # the deployment died: damp and go
        robot.trip("the navigation process went away: damping")
        time.sleep(0.2)
    finally:
        robot.close()
        del server


class ControllerProcess:
    """The parent's handle on the controller process. ``on_log(topic, batch)`` receives its 500 Hz log (in a
    thread of this process, a batch a tenth of a second)."""

    def __init__(self, cfg: RunConfig, network: str, domain_id: int,
                 on_log: Callable[[str, dict], None] | None = None):
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._log_queue = ctx.Queue() if on_log is not None else None
        self.proc = ctx.Process(target=_controller_main, name="t2e-go2-controller", daemon=True,
                                args=(child, json.dumps(cfg.model_dump(mode="json")), network, domain_id,
                                      self._log_queue))
        self.tripped: str | None = None
        self.final: dict | None = None
        self._drain = None
        if on_log is not None:
            self._drain = threading.Thread(target=self._drain_log, args=(on_log,), name="t2e-lowlevel-log",
                                           daemon=True)
            self._drain.start()

    def _drain_log(self, on_log) -> None:
        while True:
            try:
                batches = self._log_queue.get()
            except (EOFError, OSError, ValueError):
                return
            if batches is None:
                return
            for topic, batch in batches.items():
                on_log(topic, batch)

    def finish_log(self, timeout: float = 5.0) -> None:
        """Wait for the last batches (after :meth:`stop`), then end the drain."""
        if self._drain is None:
            return
        self._log_queue.put(None)
        self._drain.join(timeout)

    def start(self, timeout: float) -> None:
        from talk2escape.robot.unitree import RobotConnectionError

        self.proc.start()
        if not self._conn.poll(timeout):
            self.proc.kill()
            raise RobotConnectionError(f"the low-level controller process did not start within {timeout:g} s")
        kind, detail, *_ = self._conn.recv()
        if kind == "error":
            self.proc.join(5)
            raise RobotConnectionError(detail)

    def poll(self) -> str | None:
        """The cause, once the controller's watchdog damped the motors or the process died."""
        if self.tripped is None:
            try:
                while self._conn.poll():
                    kind, detail, *extra = self._conn.recv()
                    if kind == "tripped":
                        self.tripped = detail
                        self.final = {"tripped": detail, **(extra[0] if extra else {})}
                    elif kind == "stopped":
                        self.final = detail
            except (EOFError, OSError):
                pass
            if self.tripped is None and not self.proc.is_alive() and (self.final or {}).get("ticks") is None:
                self.tripped = f"the low-level controller process died (exit code {self.proc.exitcode}): damping"
        return self.tripped

    def stop(self, sit: bool, timeout: float = 10.0) -> dict | None:
        try:
            self._conn.send(("stop", sit))
        except (BrokenPipeError, OSError):
            pass
        t_end = time.monotonic() + timeout
        while self.proc.is_alive() and time.monotonic() < t_end:
            self.poll()
            time.sleep(0.05)
        self.poll()
        if self.proc.is_alive():
            self.proc.kill()
        return self.final
