"""UnitreeGo2 against the bridge: release the sport service, stand up and trot with our MPC over DDS."""
import sys, time, json
import numpy as np
from talk2escape.config import RunConfig
from talk2escape.robot.unitree import UnitreeGo2
from talk2escape.control.locomotion import LocomotionController
from talk2escape.robot.unitree_dds import participant
from talk2escape.sim.bridge_msgs import TOPIC_SIM_TRUTH, SimTruth_
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
cfg = RunConfig()
robot = UnitreeGo2(cfg, "lo", int(sys.argv[1]))
truth = DataReader(participant(), Topic(participant(), TOPIC_SIM_TRUTH, SimTruth_))
def gt():
    s = truth.take(16)
    return s[-1] if s else None
robot.wait_for_state(5.0)
print("rate", robot.measure_state_rate(1.0))
robot.release_sport_service(); print("released")
ctrl = LocomotionController(cfg.locomotion, robot.dt)
robot.arm()
t0 = robot.time; g0 = None
phase = "stand"
while True:
    st = robot.read_state()
    if phase == "stand" and ctrl.mode in ("passive",):
        ctrl.stand_up()
    if phase == "stand" and ctrl.mode == "balance" and robot.time - t0 > 4.0:
        phase = "walk"; ctrl.set_command(0.3, 0, 0); t_walk = robot.time; time.sleep(0.0)
        g = None
        while g is None: g = gt()
        g0 = g
    cmd = ctrl.update(st)
    robot.write_command(cmd)
    robot.step()
    if phase == "walk" and robot.time - t_walk > 3.0:
        break
g = None
while g is None: g = gt()
print(json.dumps({"walked_m": float(g.position[0]-g0.position[0]), "z": float(g.position[2]), "mode": ctrl.mode, "overruns": robot.stats.overruns, "ticks": robot.stats.ticks, "bridge_crc_dropped": g.crc_dropped, "lowcmd_applied": g.lowcmd_applied, "rtf": g.real_time_factor}))
