"""The map frame the loop works in, and moves recorded in one run placed in another's.

The map frame is the frame of the monitor, the goal and the maps: the simulator wiring puts it at the world (the
ground-truth start), the field at where the robot stood when the loop began. A recorded move (a walking step's
waypoint and path in its run's odometry frame) is carried into another run's odometry frame by the two runs'
first step starts: how a validation re-runs a robot run on the robot's own waypoints.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Callable, Protocol, Sequence

import numpy as np

from talk2escape.navigation.stack import RobotStack
from talk2escape.perception.depth_odometry import planar, pose2d_to_matrix

PoseFn = Callable[[], np.ndarray]


class PoseSource(Protocol):
    """The pose estimate in the map frame (the frame of the monitor, the goal and the maps)."""

    def pose(self) -> np.ndarray: ...  # (x, y, yaw) of the base now

    def to_map(self, odom_xy: Sequence[float]) -> np.ndarray: ...  # a point of the odometry frame, in the map frame


class AlignedEstimate:
    """The fused estimate (``stack.odom_T_base``), expressed in a map frame fixed at the first call.

    The odometry frame is wherever the estimator put its origin; the map frame is chosen by
    ``start_pose``: the pose the robot has in the map frame at the first call. The simulator wiring
    gives the ground-truth start (map = world); the field gives nothing (map = where the robot
    stood when the loop started, x forward, y left: the frame of ``--goal X,Y``).
    """

    def __init__(self, stack: RobotStack, start_pose: PoseFn | None = None):
        self.stack = stack
        self.start_pose = start_pose
        self.map_T_odom: np.ndarray | None = None

    def pose(self) -> np.ndarray:
        if self.map_T_odom is None:
            start = self.start_pose() if self.start_pose is not None else np.zeros(3)
            self.map_T_odom = pose2d_to_matrix(start) @ np.linalg.inv(pose2d_to_matrix(planar(self.stack.odom_T_base)))
        return planar(self.map_T_odom @ self.stack.odom_T_base)

    def to_map(self, odom_xy: Sequence[float]) -> np.ndarray:
        if self.map_T_odom is None:
            self.pose()
        return (self.map_T_odom @ np.array([odom_xy[0], odom_xy[1], 0.0, 1.0]))[:2]


def recorded_moves(run_dir: Path) -> list[dict]:
    """The walking steps of a run folder's ``transcript.jsonl``, in order: where each started (odometry x, y, yaw),
    its waypoint and its path (odometry frame)."""
    path = run_dir / "transcript.jsonl"
    if not path.exists():
        raise ValueError(f"navigation.replay_moves_from: {path} does not exist (a run folder holds transcript.jsonl)")
    moves = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        wp = (json.loads(line).get("waypoint") or {})
        if not wp:
            continue
        if "from_odom" not in wp:
            raise ValueError(f"navigation.replay_moves_from: {path}:{n}: the step does not record where it started "
                             "(from_odom): a run recorded before steps did cannot be repeated move by move")
        moves.append({"from": wp["from_odom"], "goal": wp["odom_xy"], "path": wp.get("path_odom")})
    return moves


def repeat_move(move: dict, recorded_origin: Sequence[float], origin: Sequence[float]
                ) -> tuple[np.ndarray, np.ndarray | None]:
    """A recorded move (``recorded_moves``) in this run's odometry frame: its goal and path carried by the rigid
    transform that takes the recorded run's first step start (``recorded_origin``: x, y, yaw) to this run's
    (``origin``). Both runs start at the episode's start, so the transform maps one odometry frame onto the other
    and the robot walks to the same waypoints of its estimated map; what differs is how it gets there and how far
    its estimate drifts from the truth."""
    x0, y0, th0 = recorded_origin
    x1, y1, th1 = origin
    d = th1 - th0
    c, s = math.cos(d), math.sin(d)
    R = np.array([[c, -s], [s, c]])

    def place(p):
        return np.asarray([x1, y1]) + (np.asarray(p, float) - [x0, y0]) @ R.T

    return place(move["goal"]), (None if move.get("path") is None else place(move["path"]))
