"""The reality stand-in: files, random draws, and a simulated Go2 that behaves as the file says."""

import subprocess
import sys

import numpy as np
import pytest
import yaml

from talk2escape.config import RunConfig
from talk2escape.sim.reality import EXAMPLE_YAML, PLAUSIBLE, RealityError, apply_reality, load_reality, random_reality


def _t2e(*args):
    return subprocess.run([sys.executable, "-m", "talk2escape.cli.main", *args], capture_output=True, text=True)


def test_example_file_parses_and_names_every_robot_key(tmp_path):
    path = tmp_path / "reality.yaml"
    path.write_text(EXAMPLE_YAML)
    r = load_reality(path)
    assert not r.is_nominal()
    assert set(yaml.safe_load(EXAMPLE_YAML)) >= {"motor_strength", "command_latency_s", "payload_mass_kg"}


def test_unknown_key_and_out_of_range_value_name_the_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("motor_strenght: 0.9\n")
    with pytest.raises(RealityError, match="motor_strenght"):
        load_reality(bad)
    bad.write_text("command_latency_s: 3.0\n")
    with pytest.raises(RealityError, match="command_latency_s"):
        load_reality(bad)
    out = _t2e("sim", "reality", "--check", str(bad))
    assert out.returncode == 2 and "command_latency_s" in out.stderr and "Traceback" not in out.stderr


def test_empty_file_is_the_nominal_robot(tmp_path):
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    r = load_reality(empty)
    assert r.is_nominal()
    assert apply_reality(RunConfig(), r).robot == RunConfig().robot


@pytest.mark.parametrize("seed", [0, 1, 7, 123])
def test_random_realities_stay_inside_the_documented_ranges(seed):
    r = random_reality(seed)
    assert r == random_reality(seed)  # reproducible
    for key, (lo, hi) in PLAUSIBLE.items():
        value = getattr(r, key)
        if key == "imu_gyro_bias_rad_s":
            assert lo <= np.linalg.norm(value) <= hi
        else:
            assert np.all((lo <= np.asarray(value)) & (np.asarray(value) <= hi)), key
    assert abs(r.command_latency_s / 0.002 - round(r.command_latency_s / 0.002)) < 1e-6  # whole ticks


def test_weaker_motors_and_a_payload_make_the_stand_sag():
    """The same PD hold sags more on a weaker, heavier robot (the reality is in the model, not in the command)."""
    from talk2escape.robot import go2
    from talk2escape.robot.interface import LowCmd
    from talk2escape.sim.robot import SimGo2

    def stand_height(robot_overrides):
        cfg = RunConfig()
        cfg = cfg.model_copy(update={"world": cfg.world.model_copy(update={"name": "empty"}),
                                     "robot": cfg.robot.model_copy(update=robot_overrides)})
        robot = SimGo2(cfg)
        hold = LowCmd.hold(go2.STAND_Q.copy(), kp=20.0)
        for _ in range(1000):
            robot.write_command(hold)
            robot.step()
        return robot.ground_truth().pos[2]

    nominal = stand_height({})
    weak = stand_height({"motor_strength": 0.85, "payload_mass_kg": 2.0})
    assert weak < nominal - 0.003


def test_command_latency_delays_the_response_by_whole_ticks():
    from talk2escape.robot import go2
    from talk2escape.robot.interface import LowCmd
    from talk2escape.sim.robot import SimGo2

    def first_move(latency):
        cfg = RunConfig()
        cfg = cfg.model_copy(update={"world": cfg.world.model_copy(update={"name": "empty"}),
                                     "robot": cfg.robot.model_copy(update={"command_latency_s": latency})})
        robot = SimGo2(cfg)
        q0 = go2.STAND_Q.copy()
        for _ in range(200):
            robot.write_command(LowCmd.hold(q0))
            robot.step()
        tau = np.zeros(12)
        tau[0] = 5.0  # a hip torque step
        ref = robot.read_state().dq[0]
        for k in range(20):
            robot.write_command(LowCmd(q=q0, kp=np.full(12, 40.0), kd=np.full(12, 1.0), tau=tau))
            robot.step()
            if abs(robot.read_state().dq[0] - ref) > 0.05:
                return k
        return None

    assert first_move(0.008) - first_move(0.0) == 4
