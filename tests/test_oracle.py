import math

import numpy as np
import pytest

from talk2escape.config import DialogueConfig
from talk2escape.dialogue.oracle import (
    VERY_CLOSE,
    first_leg,
    geodesic_oracle_hint,
    make_oracle,
    oracle_hint,
    path_length,
    relative_bearing_deg,
    wrap_deg,
)


def at(bearing_deg: float, dist: float, origin=(0.0, 0.0)):
    b = math.radians(bearing_deg)
    return (origin[0] + dist * math.cos(b), origin[1] + dist * math.sin(b))


def test_left_and_right():
    assert oracle_hint((0, 0), 0.0, (0, 3)) == (
        "The goal is on your left, turn left about 90°. Distance to goal: 3.0 m.")
    assert oracle_hint((0, 0), 0.0, (0, -3)) == (
        "The goal is on your right, turn right about 90°. Distance to goal: 3.0 m.")
    # heading matters: facing +y, a goal at +x is on the right
    assert oracle_hint((1, 1), math.pi / 2, (4, 1)) == (
        "The goal is on your right, turn right about 90°. Distance to goal: 3.0 m.")


def test_wrap_at_plus_minus_180():
    # heading 170 deg, goal bearing -170 deg: raw difference -340 -> +20 (left)
    assert oracle_hint((0, 0), math.radians(170), at(-170, 5.0)) == (
        "The goal is on your left, turn left about 20°. Distance to goal: 5.0 m.")
    # heading -170 deg, goal bearing 170 deg: raw +340 -> -20 (right)
    assert oracle_hint((0, 0), math.radians(-170), at(170, 5.0)) == (
        "The goal is on your right, turn right about 20°. Distance to goal: 5.0 m.")
    assert wrap_deg(-180.0) == 180.0 and wrap_deg(180.0) == 180.0
    assert wrap_deg(540.0) == 180.0 and wrap_deg(-190.0) == 170.0 and wrap_deg(190.0) == -170.0


def test_exactly_behind_is_left_180_and_exactly_ahead_is_right_0():
    assert relative_bearing_deg((0, 0), 0.0, (-2, 0)) == 180.0
    assert relative_bearing_deg((0, 0), 0.0, (-2, -0.0)) == 180.0  # atan2(-0, -2) = -pi -> +180
    assert oracle_hint((0, 0), 0.0, (-2, 0)) == (
        "The goal is on your left, turn left about 180°. Distance to goal: 2.0 m.")
    assert oracle_hint((0, 0), 0.0, (2, 0)) == (
        "The goal is on your right, turn right about 0°. Distance to goal: 2.0 m.")


def test_very_close_is_strict_and_xy_only():
    assert oracle_hint((0, 0), 0.0, (0.99, 0)) == VERY_CLOSE == "You are very close to the goal."
    assert oracle_hint((0, 0), 0.0, (1.0, 0)).startswith("The goal is on your")  # d == d_th is not < d_th
    assert oracle_hint((0, 0, 0.3), 1.0, (0.5, 0.5, 9.0)) == VERY_CLOSE  # z ignored
    assert oracle_hint((0, 0), 0.0, (1.5, 0), d_th=2.0) == VERY_CLOSE


def test_rounding_of_angle_and_distance():
    assert "about 34°" in oracle_hint((0, 0), 0.0, at(34.4, 3.0))
    assert "about 35°" in oracle_hint((0, 0), 0.0, at(34.6, 3.0))
    assert "about 35°" in oracle_hint((0, 0), 0.0, at(34.5, 3.0))  # half up
    assert "right about 35°" in oracle_hint((0, 0), 0.0, at(-34.5, 3.0))
    assert oracle_hint((0, 0), 0.0, at(10, 4.56)).endswith("Distance to goal: 4.6 m.")
    assert oracle_hint((0, 0), 0.0, at(10, 4.54)).endswith("Distance to goal: 4.5 m.")
    assert oracle_hint((0, 0), 0.0, at(10, 2.25)).endswith("Distance to goal: 2.3 m.")  # half up
    assert oracle_hint((0, 0), 0.0, at(10, 12.0)).endswith("Distance to goal: 12.0 m.")  # one decimal


def test_geodesic_hint_follows_the_path_around_a_corner():
    # robot at the origin facing +x; a wall forces the path up the y axis first, then along +x
    path = [(0, 0), (0, 2), (5, 2)]
    goal = (5, 2)
    straight = oracle_hint((0, 0), 0.0, goal)
    geo = geodesic_oracle_hint((0, 0), 0.0, path, goal, lookahead=1.0)
    assert straight == "The goal is on your left, turn left about 22°. Distance to goal: 5.4 m."
    # the first leg up the y axis (to the corner, within the leg's tolerance of it), then the way's length
    assert geo == ("The way to the goal is on your left: turn left about 87° and go about 2.1 m. "
                   "Distance to goal along the way: 7.0 m.")
    # 0.5 m short of the corner the leg is the lookahead's 1 m: 0.5 m up, 0.5 m along +x -> (0.5, 2), 45 deg to
    # the right of +y
    geo2 = geodesic_oracle_hint((0, 1.5), math.pi / 2, [(0, 1.5), (0, 2), (5, 2)], goal, lookahead=1.0)
    assert geo2 == ("The way to the goal is on your right: turn right about 45° and go about 1.0 m. "
                    "Distance to goal along the way: 5.5 m.")


def test_geodesic_hint_in_a_straight_line_is_the_euclidean_sentence():
    # a path that runs straight to the goal (grid points a few cm off the line): the leg reaches the goal
    path = [(0, 0), (2, 0.05), (4, -0.04), (6, 0)]
    assert first_leg(np.array(path), 1.0) == pytest.approx(path_length(np.array(path)))
    assert geodesic_oracle_hint((0, 0), 0.0, path, (6, 0)) == oracle_hint((0, 0), 0.0, (6, 0.0))
    # a bend farther on ends the leg there
    bent = [(0, 0), (3, 0), (3, 4)]
    assert first_leg(np.array(bent), 1.0) == pytest.approx(3.1, abs=0.11)


def test_geodesic_very_close_uses_path_length_and_degenerate_paths():
    # goal 0.8 m away through a wall, but 4.8 m around it: not "very close"
    goal = (0.8, 0)
    path = [(0, 0), (0, 2), (0.8, 2), (0.8, 0)]
    assert oracle_hint((0, 0), 0.0, goal) == VERY_CLOSE
    assert geodesic_oracle_hint((0, 0), 0.0, path, goal).endswith("Distance to goal along the way: 4.8 m.")
    # empty path = straight line, and path end points may be omitted
    assert geodesic_oracle_hint((0, 0), 0.0, [], (0, 3)) == oracle_hint((0, 0), 0.0, (0, 3))
    assert geodesic_oracle_hint((0, 0), 0.0, [(0, 2)], (5, 2)).endswith("7.0 m.")
    with pytest.raises(ValueError):
        geodesic_oracle_hint((0, 0), 0.0, path, goal, lookahead=0.0)


def test_make_oracle_follows_config():
    path = [(0, 0), (0, 2), (5, 2)]
    eu = make_oracle(DialogueConfig(oracle="euclidean"))
    geo = make_oracle(DialogueConfig(oracle="geodesic"))
    assert "22°" in eu((0, 0), 0.0, (5, 2), path)
    assert "87°" in geo((0, 0), 0.0, (5, 2), path)
    assert "22°" in geo((0, 0), 0.0, (5, 2))  # no path: straight line
    assert make_oracle(DialogueConfig(d_th=10.0))((0, 0), 0.0, (5, 2)) == VERY_CLOSE
