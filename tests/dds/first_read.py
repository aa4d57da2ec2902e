"""UnitreeGo2 after a pause without reading (as while the sport service is released): the first read_states()
starts at the robot's newest state, not at what queued seconds before."""
import json
import sys
import time

from talk2escape.config import RunConfig
from talk2escape.robot.unitree import UnitreeGo2

robot = UnitreeGo2(RunConfig(), "lo", int(sys.argv[1]), lowlevel=False)
robot.wait_for_state(5.0)
queued_tick = robot.latest.tick  # the states waiting in the queue from here on are stale
time.sleep(2.0)
first = robot.read_states()
robot.freshest_state_age()  # take what has arrived: the newest tick the robot has sent
print(json.dumps({"queued_tick": queued_tick, "first_ticks": [s.tick for s in first], "newest_tick": robot.latest.tick}))
robot.close()
