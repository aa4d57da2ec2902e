"""Press keys of the simulated Go2's wireless controller (the bridge's sim-only remote topic) for a second."""
import sys
import time

from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic

from talk2escape.robot.unitree_dds import init_dds, participant
from talk2escape.robot.unitree_wire import remote_with_keys
from talk2escape.sim.bridge_msgs import TOPIC_SIM_REMOTE, SimRemote_

init_dds(int(sys.argv[1]), "lo")
w = DataWriter(participant(), Topic(participant(), TOPIC_SIM_REMOTE, SimRemote_))
time.sleep(0.5)  # discovery
keys = [int(v) for v in remote_with_keys(*sys.argv[2:])]
t0 = time.monotonic()
while time.monotonic() - t0 < 1.0:
    w.write(SimRemote_(wireless_remote=keys))
    time.sleep(0.02)
