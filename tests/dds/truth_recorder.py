"""Record the bridge's sim-only ground-truth topic to a JSON-lines file for a while."""
import json
import sys
import time

from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from talk2escape.robot.unitree_dds import init_dds, participant
from talk2escape.sim.bridge_msgs import TOPIC_SIM_TRUTH, SimTruth_

domain, path, seconds = int(sys.argv[1]), sys.argv[2], float(sys.argv[3])
init_dds(domain, "lo")
reader = DataReader(participant(), Topic(participant(), TOPIC_SIM_TRUTH, SimTruth_))
t_end = time.monotonic() + seconds
with open(path, "w") as f:
    while time.monotonic() < t_end:
        for s in reader.take(64):
            if isinstance(s, SimTruth_):
                f.write(json.dumps({"wall": s.wall_time, "t": s.sim_time, "pos": list(s.position), "rpy": list(s.rpy),
                                    "vel": list(s.lin_vel_world), "crc_dropped": s.crc_dropped,
                                    "lowcmd_applied": s.lowcmd_applied, "rtf": s.real_time_factor,
                                    "sport_active": s.sport_active}) + "\n")
        f.flush()
        time.sleep(0.02)
