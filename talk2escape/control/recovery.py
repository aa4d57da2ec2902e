"""Recovery stand: from whatever pose a fall left the Go2 in, back onto its belly with folded legs.

After the fall detector fires the controller damps the joints for ``recovery_damping_s`` (and until
the trunk has stopped tumbling), then runs this joint-space sequence, one move at a time, each move
chosen from the roll angle the IMU reads when the previous one ends:

* **on the back** (|roll| > ``BACK_ROLL``): the legs swing over the back until the feet touch the
  floor behind the trunk (thigh ``BACK_THIGH``), then all hips turn to one side and lever the trunk
  over onto its side;
* **on a side** (``BELLY_ROLL`` < |roll| <= ``BACK_ROLL``): the legs of the lower side push outwards
  (hip ``SIDE_PUSH_HIP``), the upper legs reach out to catch (``SIDE_CATCH_HIP``);
* **on the belly** (|roll| <= ``BELLY_ROLL``, |pitch| <= ``BELLY_PITCH``): splay the legs
  (``WIDE_HIP``), fold them (``go2.LIE_Q``), and hand over to the controller's stand-up.

The poses were found by a small search in MuJoCo over seven falls caused by 250-400 N pushes
(upside down, on either side, propped on the legs); every one of them came back to the belly.
They use only joint PD targets (kp ``recovery_kp``), which the Unitree low-level loop accepts as is.
"""

from __future__ import annotations

import numpy as np

from talk2escape.robot import go2

BACK_ROLL = 1.8  # rad: beyond this the robot lies on its back
BELLY_ROLL = 0.4  # rad
BELLY_PITCH = 0.6  # rad
BACK_THIGH, BACK_THIGH_REAR, BACK_CALF, BACK_TIP_HIP = 3.4, 3.4, -0.9, 1.0
SIDE_PUSH_HIP, SIDE_CATCH_HIP, SIDE_THIGH, SIDE_CALF = 1.0, 0.5, 0.9, -1.0
WIDE_HIP = 0.4
BACK_PLANT_S = 0.6  # s to swing the legs over the back (min-jerk over the first half of each move, then hold)
BACK_TIP_S = 0.8  # s to lever the trunk over
SIDE_S = 0.8  # s of the push from a side
FOLD_S = 0.3  # s per fold move

_RIGHT = np.array([True, False, True, False])  # FR, FL, RR, RL
_OUTWARD = np.where(_RIGHT, -1.0, 1.0)  # hip sign that moves a foot away from the body


def _legs(hip, thigh, calf) -> np.ndarray:
    q = np.empty(12)
    q[0::3] = hip
    q[1::3] = thigh
    q[2::3] = calf
    return np.clip(q, go2.JOINT_RANGES[:, 0], go2.JOINT_RANGES[:, 1])


def next_moves(roll: float, pitch: float) -> tuple[str, list[tuple[np.ndarray, float]]]:
    """The next group of (joint target, seconds) moves for the pose the IMU reads; its name."""
    side = 1.0 if roll > 0.0 else -1.0  # roll > 0: the right side is down
    if abs(roll) <= BELLY_ROLL and abs(pitch) <= BELLY_PITCH:
        wide = go2.LIE_Q.copy()
        wide[0::3] = _OUTWARD * WIDE_HIP
        return "fold", [(wide, FOLD_S), (go2.LIE_Q.copy(), FOLD_S)]
    if abs(roll) > BACK_ROLL:
        thigh = np.array([BACK_THIGH, BACK_THIGH, BACK_THIGH_REAR, BACK_THIGH_REAR])
        return "roll_from_back", [(_legs(0.0, thigh, BACK_CALF), BACK_PLANT_S),
                                  (_legs(side * BACK_TIP_HIP, thigh, BACK_CALF), BACK_TIP_S)]
    lower = _RIGHT if roll > 0.0 else ~_RIGHT
    hips = _OUTWARD * np.where(lower, SIDE_PUSH_HIP, SIDE_CATCH_HIP)
    return "roll_from_side", [(_legs(hips, SIDE_THIGH, SIDE_CALF), SIDE_S)]
