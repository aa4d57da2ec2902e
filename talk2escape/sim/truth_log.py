"""Record the bridge's sim-only ground truth (``rt/t2e/sim/truth``) to a JSON-lines file: what a motion-capture
system would give a field trial. ``python -m talk2escape.sim.truth_log DOMAIN PATH [SECONDS]``; stops on SIGTERM."""

from __future__ import annotations

import json
import signal
import sys
import time


def record(domain: int, path: str, seconds: float = 3600.0, network: str = "lo") -> None:
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from talk2escape.robot.unitree_dds import init_dds, participant
    from talk2escape.sim.bridge_msgs import TOPIC_SIM_TRUTH, SimTruth_

    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    init_dds(domain, network)
    reader = DataReader(participant(), Topic(participant(), TOPIC_SIM_TRUTH, SimTruth_))
    t_end = time.monotonic() + seconds
    with open(path, "w") as f:
        while time.monotonic() < t_end and not stop:
            for s in reader.take(64):
                if isinstance(s, SimTruth_):
                    f.write(json.dumps({"t": s.sim_time, "pos": [float(v) for v in s.position],
                                        "rpy": [float(v) for v in s.rpy]}) + "\n")
            f.flush()
            time.sleep(0.02)


def read(path) -> list[dict]:
    from pathlib import Path

    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


if __name__ == "__main__":  # pragma: no cover - a process of its own
    record(int(sys.argv[1]), sys.argv[2], float(sys.argv[3]) if len(sys.argv) > 3 else 3600.0)
