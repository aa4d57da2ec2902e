"""``t2e sim serve``: the MuJoCo Go2 with its payload as a DDS peer that looks like the real robot.

What a client on the network sees is what the real Go2 offers:

* ``rt/lowstate`` (``unitree_go.msg.dds_.LowState_``) at 500 Hz of simulated time, paced to the wall
  clock: tick in ms of robot time, CRC set, joint states, IMU, foot forces, battery, motor temperatures;
* ``rt/lowcmd`` (``LowCmd_``) applied with the motor board's law (tau + kp (q - q_meas) + kd (dq - dq_meas),
  clipped) at every physics step; packets with a wrong CRC or header are dropped and counted, as the
  motor board does; while the sport service holds the motors, low-level commands are not applied;
* ``rt/sportmodestate`` from the project's own estimator (leg kinematics + IMU Kalman filter), never
  ground truth;
* the ``sport`` RPC service (Damp, BalanceStand, StopMove, StandUp, StandDown, RecoveryStand, Euler,
  Move, SpeedLevel) served with Unitree SDK2's own server classes and carried out by the project's
  MPC locomotion controller, and the ``motion_switcher`` service (CheckMode, SelectMode,
  ReleaseMode): after ReleaseMode the sport controller lets go and ``rt/lowcmd`` drives the motors;
* the payload topics (servo camera frames with segmentation, servo state and command), rendered in a
  separate process so that rendering never stalls physics.

Ground truth stays in this process, except on the topic named ``rt/t2e/sim/truth`` (sim only, for
benchmarks and tests). RPC handlers only queue requests; the physics thread carries them out at the
start of its next tick, so MuJoCo's data is touched by one thread at a time.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import queue
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from talk2escape.config import BridgeConfig, RunConfig
from talk2escape.control.estimation import make_estimator
from talk2escape.control.kinematics import LegKinematics
from talk2escape.control.sport_service import SportService
from talk2escape.robot.interface import CameraFrame, LowCmd, LowState
from talk2escape.robot.unitree_wire import (LOW_CMD_WIRE, MOTOR_MODE_SERVO, SPORT_MODE, LowStateEncoder,
                                            decode_lowcmd, encode_sportmodestate, HEAD, LEVEL_FLAG_LOWLEVEL)
from talk2escape.sim.bridge_msgs import TOPIC_SIM_REMOTE, TOPIC_SIM_TRUTH, SimRemote_, SimTruth_

MOTION_SWITCHER_API_VERSION = "1.0.0.1"
SPORT_MODES_NAMES = ("normal", "ai", "advanced", "mcf")  # what SelectMode accepts

# motion_switcher API ids
API_CHECK_MODE, API_SELECT_MODE, API_RELEASE_MODE = 1001, 1002, 1003



def _rotz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# ---- rendering in its own process ----------------------------------------------------------------
def _render_main(conn, cfg_json: str, world_name: str, start, world_reality=None) -> None:  # pragma: no cover - child process
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    # rendering is not time-critical: below the physics and control loops (normal priority, theirs is
    # raised), and Mesa's rasteriser on one thread, so a frame never takes both cores from them
    os.environ["LP_NUM_THREADS"] = os.environ.get("T2E_RENDER_THREADS", "1")
    try:
        os.setpriority(os.PRIO_PROCESS, 0, 0)
    except OSError:
        pass
    from talk2escape.config import RunConfig
    from talk2escape.sim.robot import SimGo2
    from talk2escape.sim.bridge import make_bridge_world

    cfg = RunConfig.from_dict(json.loads(cfg_json))
    world, start_pose = make_bridge_world(cfg, world_name, start)
    robot = SimGo2(cfg, world=world, start=start_pose, world_reality=world_reality)  # the same scene as physics'
    conn.send("ready")
    while True:
        msg = conn.recv()
        if msg is None:
            break
        qpos, t, servo_angle = msg
        robot.data.qpos[:] = qpos
        robot.data.time = t
        import mujoco

        mujoco.mj_kinematics(robot.model, robot.data)
        mujoco.mj_camlight(robot.model, robot.data)
        frame = robot.grab_frame()  # also applies the camera faults (noise, holes, dropped frames)
        frame.servo_angle = servo_angle
        frame.time = t
        conn.send(frame)
    robot.close()


class SimPayload:
    """The servo and camera of the simulated Go2 behind the payload driver methods, thread-safe.

    The servo is part of the physics (commands and readings under the bridge's lock); camera frames
    are rendered by a child process from a snapshot of the joint positions, so the GIL and the
    renderer's CPU time never stall the physics thread.
    """

    def __init__(self, bridge: "SimBridge"):
        self.bridge = bridge
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        cfg = bridge.cfg.model_copy(deep=True)
        self._proc = ctx.Process(target=_render_main, args=(child, json.dumps(cfg.model_dump(mode="json")),
                                                            bridge.world_name, bridge.start_override,
                                                            bridge.world_reality),
                                 daemon=True, name="t2e-render")
        self._proc.start()
        self._lock = threading.Lock()
        if not self._conn.poll(120.0):
            raise RuntimeError("the render process did not start within 120 s")
        self._conn.recv()

    def command_servo(self, angle: float) -> None:
        with self.bridge.lock:
            self.bridge.robot.command_servo(angle)

    def read_servo(self):
        with self.bridge.lock:
            return self.bridge.robot.read_servo()

    def grab_frame(self) -> CameraFrame:
        b = self.bridge
        with b.lock:
            r = b.robot
            past = r._qpos_history[0] if r._latency_ticks and r._qpos_history else None
            qpos = (past if past is not None else r.data.qpos).copy()
            t, servo = r.time, r.read_servo().angle
        with self._lock:
            self._conn.send((qpos, t, servo))
            frame: CameraFrame = self._conn.recv()
        frame.pose_world = None  # ground truth stays in the simulator
        return frame

    def close(self) -> None:
        try:
            self._conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self._proc.join(timeout=5.0)
        if self._proc.is_alive():
            self._proc.kill()


def make_bridge_world(cfg: RunConfig, world_name: str | None, start=None):
    """The world by registry name (``demo_room``, ``house``, ...) or episode scene id (``t2e/house_s0007``)."""
    from talk2escape.sim.worlds import Pose2D, make_world, world_for_scene

    if world_name and "/" in world_name:
        world = world_for_scene(world_name)
    else:
        wc = cfg.world.model_copy(update={"name": world_name}) if world_name else cfg.world
        world = make_world(wc)
    pose = Pose2D(*start) if start is not None else None
    return world, pose


# ---- the bridge ----------------------------------------------------------------------------------
def _interval_percentiles(intervals) -> dict:
    if not intervals:
        return {}
    v = np.asarray(intervals)
    return {f"lowstate_interval_ms_p{q}": round(float(np.percentile(v, q)), 3) for q in (1, 50, 99)}


@dataclass
class BridgeStats:
    ticks: int = 0
    overruns: int = 0
    lowcmd_received: int = 0
    lowcmd_applied: int = 0
    crc_dropped: int = 0
    header_dropped: int = 0
    lowcmd_ignored_sport: int = 0
    rpc_calls: dict = field(default_factory=dict)
    wall_start: float = 0.0
    sim_start: float = 0.0
    tick_work_ms: list = field(default_factory=list)
    max_gap_ms: float = 0.0  # longest wall time between two rt/lowstate writes
    cmd_late: int = 0  # physics steps that ran with the previous rt/lowcmd (the new one came too late)
    lockstep_waits: int = 0  # steps that waited past their deadline for the controller (bridge.lockstep_wait_s)
    lockstep_wait_s: float = 0.0  # the wall time those waits took together
    first_lowcmd_sim: float | None = None
    lowstate_stopped_wall: float = 0.0
    damping_after_stop_ms: float | None = None  # fault test: silence -> first damping command
    gaps_over_10ms: int = 0
    last_write: float = 0.0
    # the last 20 s of wall time between two rt/lowstate writes: a controller that answers each state
    # at once sees its round trip as one period minus its own reaction, plus this interval's jitter
    write_intervals_ms: deque = field(default_factory=lambda: deque(maxlen=10000))

    def real_time_factor(self, sim_now: float, wall_now: float) -> float:
        wall = wall_now - self.wall_start
        return (sim_now - self.sim_start) / wall if wall > 0 else 0.0


class SimBridge:
    def __init__(self, cfg: RunConfig, world_name: str | None = None, start=None,
                 log: Callable[[str], None] | None = None, payload: bool = True, world_reality=None):
        """``world_reality``: a reality's world keys (``sim/worlds/reality_world.WorldReality``), in this process
        and its render process only."""
        from talk2escape.sim.robot import SimGo2

        self.cfg = cfg
        self.bc: BridgeConfig = cfg.bridge
        self.world_name = world_name or cfg.world.name
        self.start_override = start
        self.world_reality = world_reality
        world, pose = make_bridge_world(cfg, self.world_name, start)
        self.robot = SimGo2(cfg, world=world, start=pose, world_reality=world_reality)
        self.world = world
        self.dt = 1.0 / self.bc.rate_hz
        if abs(self.dt - self.robot.dt) > 1e-9:
            raise ValueError(f"bridge.rate_hz: {self.bc.rate_hz} Hz does not match the robot's control period "
                             f"({1 / self.robot.dt:.0f} Hz)")
        self.lock = threading.RLock()
        self.log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
        self.sport = SportService(cfg, self.dt)
        self.sport_active = True  # the Go2 boots into its sport service ("normal" mode)
        self._requests: queue.SimpleQueue = queue.SimpleQueue()
        self._lowcmd: LowCmd | None = None
        self._fresh_cmd = False  # a command arrived since the last rt/lowstate
        self._fresh_cmd_wall = -math.inf  # when the last one arrived (monotonic s; lockstep waits on it)
        self.stats = BridgeStats()
        self._stop = threading.Event()
        self._encoder = LowStateEncoder()
        self._kin = LegKinematics(cfg.locomotion.payload_mass)
        self._estimator = make_estimator("kalman", self.dt, accel_noise=cfg.locomotion.kf_accel_noise,
                                         foot_vel_noise=cfg.locomotion.kf_foot_vel_noise,
                                         freeze_tol=cfg.locomotion.kf_gain_freeze_tol)
        self._motor_temp = np.full(12, self.bc.motor_ambient_c)
        self._state: LowState = self.robot.read_state()
        self._want_payload = payload
        self.payload = None
        self._payload_server = None
        self.remote = np.zeros(40, np.uint8)  # wireless controller bytes (sim-only topic can press keys)
        self._push_done = False  # the fault test's push (bridge.push_after_s) went out

    # ---- DDS endpoints --------------------------------------------------------------------------
    def open(self, domain_id: int, interface: str) -> None:
        from unitree_sdk2py.idl.unitree_go.msg.dds_ import LowCmd_, LowState_, SportModeState_

        from talk2escape.robot.unitree_dds import (TOPIC_LOWCMD, TOPIC_LOWSTATE, TOPIC_SPORTMODESTATE, RawReader,
                                                   RawWriter, init_dds)

        init_dds(domain_id, interface)
        self.lowstate_writer = RawWriter(TOPIC_LOWSTATE, LowState_)
        self.sportstate_writer = RawWriter(TOPIC_SPORTMODESTATE, SportModeState_)
        self.lowcmd_reader = RawReader(TOPIC_LOWCMD, LowCmd_, depth=64)
        from cyclonedds.pub import DataWriter
        from cyclonedds.topic import Topic

        from talk2escape.robot.unitree_dds import participant

        self.truth_writer = DataWriter(participant(), Topic(participant(), TOPIC_SIM_TRUTH, SimTruth_))
        from cyclonedds.sub import DataReader

        self.remote_reader = DataReader(participant(), Topic(participant(), TOPIC_SIM_REMOTE, SimRemote_))
        self._start_rpc()
        if self._want_payload:
            from talk2escape.robot.payload_dds import PayloadServer

            self.payload = SimPayload(self)
            self._payload_server = PayloadServer(self.payload, clock=lambda: self.robot.time,
                                                 frame_rate_hz=self.bc.frame_rate_hz,
                                                 servo_rate_hz=self.bc.servo_rate_hz)
            self._payload_server.start()

    def _start_rpc(self) -> None:
        from unitree_sdk2py.rpc.server import Server

        from talk2escape.robot.sport_rpc import start_sport_server

        bridge = self
        enqueue = lambda name, fn, p: bridge._requests.put((name, fn, p))  # noqa: E731
        sport_server = start_sport_server("sport", lambda: bridge.sport, enqueue, lambda: bridge.robot.time,
                                          lambda: bridge._state.q, self.stats.rpc_calls)

        def release(parameter: str):
            self.stats.rpc_calls["ReleaseMode"] = self.stats.rpc_calls.get("ReleaseMode", 0) + 1
            enqueue("ReleaseMode", lambda p: bridge._release(), {})
            return 0, ""

        class MotionSwitcherServer(Server):
            def __init__(self):
                super().__init__("motion_switcher")

            def Init(self):
                self._SetApiVersion(MOTION_SWITCHER_API_VERSION)
                self._RegistHandler(API_CHECK_MODE, bridge._check_mode, False)
                self._RegistHandler(API_SELECT_MODE, bridge._select_mode, False)
                self._RegistHandler(API_RELEASE_MODE, release, False)

        ms = MotionSwitcherServer()
        ms.Init()
        ms.Start()
        self._servers = [sport_server, ms]

    def _check_mode(self, parameter: str):
        self.stats.rpc_calls["CheckMode"] = self.stats.rpc_calls.get("CheckMode", 0) + 1
        # what the Go2 answers: the active motion service's name, or empty names once released
        name = "normal" if self.sport_active else ""
        return 0, json.dumps({"form": "0" if name else "", "name": name})

    def _select_mode(self, parameter: str):
        try:
            name = json.loads(parameter).get("name", "")
        except (json.JSONDecodeError, AttributeError):
            return 3, ""
        if name not in SPORT_MODES_NAMES:
            return 7002, ""  # unknown mode
        self.stats.rpc_calls["SelectMode"] = self.stats.rpc_calls.get("SelectMode", 0) + 1
        self._requests.put(("SelectMode", lambda p: self._select_sport(), {}))
        return 0, ""

    def _select_sport(self) -> None:
        if not self.sport_active:
            # a fresh sport controller takes the motors (the RPC handlers look it up through the bridge)
            self.sport = SportService(self.cfg, self.dt)
            self.sport_active = True

    def _release(self) -> None:
        self.sport_active = False
        self._lowcmd = None  # until a valid rt/lowcmd arrives the motors only damp

    # ---- the physics loop ----------------------------------------------------------------------
    def _take_lowcmd(self) -> None:
        for data in self.lowcmd_reader.take():
            self.stats.lowcmd_received += 1
            try:
                buf = LOW_CMD_WIRE.from_bytes(data)
            except ValueError:
                self.stats.header_dropped += 1
                continue
            cmd = decode_lowcmd(buf)
            if not cmd.crc_ok:
                self.stats.crc_dropped += 1  # the motor board ignores a packet whose CRC does not match
                continue
            if cmd.head != HEAD or cmd.level_flag != LEVEL_FLAG_LOWLEVEL:
                self.stats.header_dropped += 1
                continue
            if self.sport_active:
                self.stats.lowcmd_ignored_sport += 1  # the sport service holds the motors
                continue
            on = cmd.mode[:12] == MOTOR_MODE_SERVO  # a motor not in servo mode gives no torque
            self._fresh_cmd = True
            self._fresh_cmd_wall = time.monotonic()
            if self.stats.first_lowcmd_sim is None:
                self.stats.first_lowcmd_sim = self.robot.time
            if (self.stats.lowstate_stopped_wall and self.stats.damping_after_stop_ms is None
                    and not np.any(cmd.kp[:12]) and not np.any(cmd.tau[:12]) and np.all(cmd.kd[:12] > 0)):
                # the first damping command after rt/lowstate fell silent: the client's watchdog at work
                self.stats.damping_after_stop_ms = (time.monotonic() - self.stats.lowstate_stopped_wall) * 1e3
            self._lowcmd = LowCmd(q=np.where(on, cmd.q[:12], 0.0), dq=np.where(on, cmd.dq[:12], 0.0),
                                  kp=np.where(on, cmd.kp[:12], 0.0), kd=np.where(on, cmd.kd[:12], 0.0),
                                  tau=np.where(on, cmd.tau[:12], 0.0))
            self.stats.lowcmd_applied += 1

    def _run_requests(self) -> None:
        while True:
            try:
                name, fn, p = self._requests.get_nowait()
            except queue.Empty:
                return
            if name not in ("ReleaseMode", "SelectMode") and not self.sport_active:
                continue  # sport calls do nothing once the service is released
            fn(p)

    def tick(self, publish_at: float | None = None) -> float:
        """One 500 Hz tick: requests, commands, physics, publication (at ``publish_at`` on the monotonic
        clock when given: the state of simulated time t goes out at its own moment on the wall clock).
        Returns the seconds the physics part took (what the serve loop schedules by)."""
        w0 = time.monotonic()
        state, est, buf = self._step_physics()
        work = time.monotonic() - w0
        if buf is not None:
            if publish_at is not None:
                self._sleep_until(publish_at)
            self._write_lowstate(buf)
        self._after_publish(state, est)
        return work

    def _sleep_until(self, t: float) -> None:
        """Sleep to ``bridge.spin_s`` before ``t``, then spin (a sleep overshoots by tens of us; a spin for
        the whole wait would hold a core at real-time priority)."""
        wait = t - time.monotonic()
        if wait > self.bc.spin_s:
            time.sleep(wait - self.bc.spin_s)
        while time.monotonic() < t:
            pass

    def _step_physics(self):
        r = self.robot
        self._run_requests()
        self._take_lowcmd()
        self.stats.cmd_late += (not self.sport_active and self._lowcmd is not None and not self._fresh_cmd)
        self._fresh_cmd = False
        state = self._state
        with self.lock:
            if self.sport_active:
                cmd = self.sport.update(state)
                est = self.sport.ctrl.estimate
            else:
                cmd = self._lowcmd if self._lowcmd is not None else LowCmd(kd=np.full(12, self.bc.damping_kd))
                est = None
            r.write_command(cmd)
            self._fault_push(r.time)
            r.step()
            state = r.read_state()
        self._state = state
        # motors warm with torque^2 (first order, minutes): what pre-flight and the watchdog read
        tau = state.tau_est
        target = self.bc.motor_ambient_c + self.bc.motor_heating_c_per_nm2 * tau * tau
        self._motor_temp += (target - self._motor_temp) * (self.dt / 120.0)
        self.stats.ticks += 1
        stop_after = self.bc.stop_lowstate_after_s
        silent = (stop_after is not None and self.stats.first_lowcmd_sim is not None
                  and state.time - self.stats.first_lowcmd_sim >= stop_after) or (
            self.bc.stop_lowstate_at_s is not None and state.time >= self.bc.stop_lowstate_at_s)
        if silent and not self.stats.lowstate_stopped_wall:
            self.stats.lowstate_stopped_wall = self.stats.last_write  # the last state that went out
            self.log(f"t2e sim serve: fault test: rt/lowstate stops at t={state.time:.3f} s")
        buf = None
        if not silent:
            buf = self._encoder.encode(q=state.q, dq=state.dq, tau_est=state.tau_est, quaternion=state.imu_quat,
                                       gyroscope=state.imu_gyro, accelerometer=state.imu_accel,
                                       foot_force=state.foot_force, tick=int(round(state.time * 1000)),
                                       motor_temperature=self._motor_temp, power_v=self.bc.battery_v,
                                       bms_soc=self.bc.battery_soc, wireless_remote=self.remote)
        return state, est, buf

    def _write_lowstate(self, buf) -> None:
        self.lowstate_writer.write(buf)
        now = time.monotonic()
        if self.stats.last_write:
            gap = (now - self.stats.last_write) * 1e3
            self.stats.max_gap_ms = max(self.stats.max_gap_ms, gap)
            self.stats.gaps_over_10ms += gap > 10.0
            self.stats.write_intervals_ms.append(gap)
        self.stats.last_write = now

    def _after_publish(self, state, est) -> None:
        """What the controller's round trip does not wait on: the estimate behind the sport topic, the
        sport and truth topics, the wireless controller."""
        if est is None:
            legs = self._kin.compute(state.q, state.dq)
            est = self._estimator.update(state, legs, np.asarray(state.foot_contact, bool))
        self._est = est
        k = self.stats.ticks
        if k % max(1, round(self.bc.rate_hz / self.bc.sportmodestate_hz)) == 0:
            self._publish_sportmodestate(state, est)
        if k % max(1, round(self.bc.rate_hz / self.bc.truth_hz)) == 0:
            self._publish_truth()
            for msg in self.remote_reader.take(4):  # sim only: someone pressed the wireless controller's keys
                if isinstance(msg, SimRemote_):
                    raw = msg.wireless_remote  # cyclonedds hands a uint8 array over as bytes
                    self.remote = (np.frombuffer(bytes(raw), np.uint8) if isinstance(raw, (bytes, bytearray))
                                   else np.asarray(raw, np.uint8)).copy()

    def _fault_push(self, t: float) -> None:
        """The fault test's push (``bridge.push_after_s``): a sideways force on the trunk for a moment, timed
        from the first applied rt/lowcmd (our controller standing), enough to knock the robot over."""
        bc = self.bc
        if bc.push_after_s is None or self.stats.first_lowcmd_sim is None or self._push_done:
            return
        t_push = self.stats.first_lowcmd_sim + bc.push_after_s
        if t >= t_push + bc.push_duration_s:
            self.robot.apply_perturbation(np.zeros(3))
            self._push_done = True
            self.log(f"t2e sim serve: fault test: pushed {bc.push_force_n:g} N at t={t_push:.3f} s")
        elif t >= t_push:
            self.robot.apply_perturbation(np.array([0.0, bc.push_force_n, 0.0]))

    def _publish_sportmodestate(self, state: LowState, est) -> None:
        legs = self._kin.compute(state.q, state.dq)
        omega_world = est.R @ est.omega_body
        buf = encode_sportmodestate(
            time_s=state.time, mode=self.sport.mode_code if self.sport_active else SPORT_MODE["idle"],
            gait_type=self.sport.gait_type if self.sport_active else 0, position=est.pos, velocity=est.vel,
            yaw_speed=float(omega_world[2]), body_height=float(est.pos[2]), quaternion=state.imu_quat,
            gyroscope=state.imu_gyro, accelerometer=state.imu_accel, foot_force=state.foot_force,
            foot_position_body=legs.foot_pos, foot_speed_body=legs.foot_vel)
        self.sportstate_writer.write(buf)

    def _publish_truth(self) -> None:
        gt = self.robot.ground_truth()
        s = self.stats
        now = time.monotonic()
        msg = SimTruth_(sim_time=gt.time, wall_time=now, real_time_factor=float(s.real_time_factor(gt.time, now)),
                        position=[float(v) for v in gt.pos], rpy=[float(v) for v in gt.rpy],
                        lin_vel_world=[float(v) for v in gt.lin_vel_world], ticks=s.ticks, overruns=s.overruns,
                        lowcmd_received=s.lowcmd_received, lowcmd_applied=s.lowcmd_applied,
                        crc_dropped=s.crc_dropped, header_dropped=s.header_dropped,
                        sport_active=bool(self.sport_active),
                        sport_mode=int(self.sport.mode_code if self.sport_active else 0))
        self.truth_writer.write(msg)

    def serve(self, ready: Callable[[], None] | None = None, max_sim_s: float | None = None) -> None:
        """Run ticks paced to the wall clock until :meth:`stop` (or ``max_sim_s`` of simulated time)."""
        period = self.dt
        lead = 0.0005  # s before the deadline the tick's work starts (adapted to the measured work)
        work = []
        from talk2escape.robot.unitree_dds import quiet_gc

        quiet_gc()
        self.stats.wall_start = time.monotonic()
        self.stats.sim_start = self.robot.time
        if ready is not None:
            ready()
        t0 = time.monotonic()
        k = 0
        while not self._stop.is_set():
            k += 1
            deadline = t0 + k * period
            # A motor board applies a command the moment it arrives; a 2 ms physics step cannot. So the
            # step runs as soon as the controller's answer to the last state is here (at the latest so
            # that it is done by the deadline), and its state goes out at the deadline: the state of
            # simulated time t leaves at t on the wall clock, one period after the last, whatever the
            # step cost. Real time holds: one step per period, on the wall clock.
            start_at = deadline - lead
            earliest = deadline - period
            waiting_cmd = not self.sport_active and self._lowcmd is not None
            self._sleep_until(earliest if waiting_cmd else start_at)
            if waiting_cmd:
                # lockstep waits for a controller that answered within the wait; one that went silent
                # (stopped, crashed) gets the free-running robot back: motors holding its last command
                answering = time.monotonic() - self._fresh_cmd_wall < self.bc.lockstep_wait_s
                wait_until = start_at + (self.bc.lockstep_wait_s if answering else 0.0)
                while not self._fresh_cmd and time.monotonic() < wait_until:
                    self._take_lowcmd()
                    if not self._fresh_cmd:
                        time.sleep(self.bc.cmd_poll_s)
                slip = time.monotonic() - start_at
                if self.bc.lockstep_wait_s > 0 and slip > 0:
                    # lockstep: the step waited for a late controller; simulated time stood still meanwhile,
                    # so the schedule moves by the wait (the real-time factor drops, the physics is unchanged)
                    t0 += slip
                    deadline += slip
                    self.stats.lockstep_waits += 1
                    self.stats.lockstep_wait_s += slip
            w0 = time.monotonic()
            work.append(self.tick(publish_at=deadline))
            w1 = w0 + work[-1]
            if len(work) >= 250:
                lead = min(0.8 * period, float(np.percentile(work, 90)) + 0.0001)
                self.stats.tick_work_ms.append(round(float(np.percentile(work, 50)) * 1e3, 3))
                work.clear()
            if w1 > deadline + period:
                self.stats.overruns += 1
                if w1 > deadline + 0.05:  # far behind (a stall): resynchronise instead of racing to catch up
                    t0 = w1 - k * period
            if max_sim_s is not None and self.robot.time - self.stats.sim_start >= max_sim_s:
                break

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        if self._payload_server is not None:
            self._payload_server.stop()
        if self.payload is not None:
            self.payload.close()
        self.robot.close()

    def summary(self) -> dict:
        s = self.stats
        now = time.monotonic()
        return {"sim_time_s": round(self.robot.time, 3), "ticks": s.ticks, "overruns": s.overruns,
                "real_time_factor": round(s.real_time_factor(self.robot.time, now), 4),
                "lowcmd_received": s.lowcmd_received, "lowcmd_applied": s.lowcmd_applied,
                "crc_dropped": s.crc_dropped, "header_dropped": s.header_dropped,
                "lowcmd_ignored_sport": s.lowcmd_ignored_sport, "rpc_calls": dict(s.rpc_calls),
                "lockstep_waits": s.lockstep_waits, "lockstep_wait_s": round(s.lockstep_wait_s, 3),
                "max_lowstate_gap_ms": round(s.max_gap_ms, 2), "lowcmd_late_steps": s.cmd_late,
                "damping_after_lowstate_stopped_ms": (round(s.damping_after_stop_ms, 1)
                                                      if s.damping_after_stop_ms is not None else None), "lowstate_gaps_over_10ms": s.gaps_over_10ms,
                **_interval_percentiles(s.write_intervals_ms)}
