"""UnitreeGo2 against the bridge: release the sport service, stand up and trot with our MPC over DDS."""
import json
import sys
import time

import numpy as np

from talk2escape.config import RunConfig
from talk2escape.control.locomotion import LocomotionController
from talk2escape.robot.unitree import SafetyStop, UnitreeGo2

from talk2escape.robot.unitree_dds import make_realtime, raise_priority

cfg = RunConfig()
cfg.locomotion.swing_joint_damping = True  # as the deployment runs it: damping on the motor boards
raise_priority(cfg.deploy.nice)
robot = UnitreeGo2(cfg, "lo", int(sys.argv[1]), lowlevel=True)
robot.wait_for_state(5.0)
out = {"state_rate_hz": robot.measure_state_rate(1.0)}
robot.release_sport_service()
ctrl = LocomotionController(cfg.locomotion, robot.dt)
make_realtime(cfg.deploy.realtime_priority)  # as the deployment's controller process runs: SCHED_FIFO once set up
robot.arm()
t0 = robot.time
phase, t_walk = "stand", None
max_dq = np.zeros(12)  # what the watchdog judges (deploy.max_joint_velocity)
while True:
    states = robot.read_states()  # every state since the last tick: the controller counts time in ticks
    state = states[-1]
    if ctrl.mode == "passive":
        ctrl.stand_up()
    if phase == "stand" and ctrl.mode == "balance" and robot.time - t0 > 4.0:
        phase, t_walk = "walk", robot.time
        ctrl.set_command(0.3, 0.0, 0.0)
    for st in states:
        cmd = ctrl.update(st)
        max_dq = np.maximum(max_dq, np.abs(st.dq))
    robot.write_command(cmd)
    try:
        robot.step()
    except SafetyStop:
        out["phase"] = phase
        break
    if phase == "walk" and "t_walk_start" not in out and robot.time - t_walk > 1.0:
        out["t_walk_start"] = time.monotonic()  # measured after a second of getting into the trot
    if phase == "walk" and robot.time - t_walk > 4.0:
        out["t_walk_end"] = time.monotonic()
        break
    if robot.time - t0 > 30:
        break
out.update(controller_mode=ctrl.mode, tripped=robot.tripped, overruns=robot.stats.overruns, ticks=robot.stats.ticks,
           worst_lateness_ms=round(robot.stats.worst_lateness_ms, 2), max_joint_speed=[round(float(v), 1) for v in max_dq])
print(json.dumps(out), flush=True)
robot.close()
sys.exit(1 if robot.tripped else 0)
