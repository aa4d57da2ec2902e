"""Unitree Go2 facts (from MuJoCo Menagerie's ``unitree_go2``, BSD-3) and the motor-order mapping.

Unitree numbers motors FR, FL, RR, RL (hip, thigh, calf each). MuJoCo models list the leg bodies
FL, FR, RL, RR. This module is the only place that maps one order onto the other.
"""

from __future__ import annotations

import numpy as np

# ---- order ---------------------------------------------------------------------------------------
UNITREE_LEGS = ("FR", "FL", "RR", "RL")
MUJOCO_LEGS = ("FL", "FR", "RL", "RR")
JOINTS_PER_LEG = ("hip", "thigh", "calf")
MOTOR_NAMES = tuple(f"{leg}_{j}" for leg in UNITREE_LEGS for j in JOINTS_PER_LEG)
JOINT_NAMES = tuple(f"{name}_joint" for name in MOTOR_NAMES)  # Unitree order
FOOT_NAMES = UNITREE_LEGS  # foot geoms/sites are named after their leg

# MUJOCO_FROM_UNITREE[i] = Unitree index of the i-th MuJoCo (body-order) joint.
_LEG_PERM = [UNITREE_LEGS.index(leg) for leg in MUJOCO_LEGS]  # [1, 0, 3, 2]
MUJOCO_FROM_UNITREE = np.array([3 * l + j for l in _LEG_PERM for j in range(3)])
UNITREE_FROM_MUJOCO = np.argsort(MUJOCO_FROM_UNITREE)


def to_unitree(x_mujoco: np.ndarray) -> np.ndarray:
    """Reorder a (12,) or (4,) array from MuJoCo body order to Unitree motor order."""
    x = np.asarray(x_mujoco)
    perm = UNITREE_FROM_MUJOCO if x.shape[0] == 12 else np.argsort(_LEG_PERM)
    return x[perm]


def to_mujoco(x_unitree: np.ndarray) -> np.ndarray:
    """Reorder a (12,) or (4,) array from Unitree motor order to MuJoCo body order."""
    x = np.asarray(x_unitree)
    perm = MUJOCO_FROM_UNITREE if x.shape[0] == 12 else np.array(_LEG_PERM)
    return x[perm]


# ---- geometry ------------------------------------------------------------------------------------
HIP_OFFSETS = {  # hip (abduction) joint origin in the base frame, m
    "FR": (0.1934, -0.0465, 0.0),
    "FL": (0.1934, 0.0465, 0.0),
    "RR": (-0.1934, -0.0465, 0.0),
    "RL": (-0.1934, 0.0465, 0.0),
}
THIGH_OFFSET = 0.0955  # thigh joint outboard of the hip joint (sign: +y left legs, -y right legs)
THIGH_LENGTH = 0.213
CALF_LENGTH = 0.213
FOOT_RADIUS = 0.022
FOOT_OFFSET_X = -0.002  # foot sphere centre relative to the calf end, along calf x

# ---- inertia (Menagerie) -------------------------------------------------------------------------
BASE_MASS = 6.921
HIP_MASS = 0.678
THIGH_MASS = 1.152
CALF_MASS = 0.241352
ROBOT_MASS = BASE_MASS + 4 * (HIP_MASS + THIGH_MASS + CALF_MASS)  # 15.206 kg

BASE_INERTIAL = dict(pos=(0.021112, 0.0, -0.005366), quat=(-0.000543471, 0.713435, -0.00173769, 0.700719),
                     diag=(0.107027, 0.0980771, 0.0244531))
# Left-leg values; right legs mirror y (and the inertial frame orientation accordingly).
HIP_INERTIAL_FRONT_LEFT = dict(pos=(-0.0054, 0.00194, -0.000105), quat=(0.497014, 0.499245, 0.505462, 0.498237),
                               diag=(0.00088403, 0.000596003, 0.000479967))
THIGH_INERTIAL_LEFT = dict(pos=(-0.00374, -0.0223, -0.0327), quat=(0.829533, 0.0847635, -0.0200632, 0.551623),
                           diag=(0.00594973, 0.00584149, 0.000878787))
CALF_INERTIAL_LEFT = dict(pos=(0.00629595, -0.000622121, -0.141417), quat=(0.710672, 0.00154099, -0.00450087, 0.703508),
                          diag=(0.0014901, 0.00146356, 5.31397e-05))


def _mirrored(pos, mirror_x: bool, mirror_y: bool) -> list[float]:
    return [-pos[0] if mirror_x else pos[0], -pos[1] if mirror_y else pos[1], pos[2]]


# per leg, Unitree order: hip joint origin, side (+1 left), and the link CoMs in their joint frames,
# mirrored as the right / rear legs mirror the left / front ones (the closed-form and the JAX kinematics)
LEG_HIP_ORIGINS = np.array([HIP_OFFSETS[leg] for leg in UNITREE_LEGS], float)  # (4, 3)
LEG_SIDES = np.array([1.0 if leg.endswith("L") else -1.0 for leg in UNITREE_LEGS])
LEG_COM_HIP = np.array([_mirrored(HIP_INERTIAL_FRONT_LEFT["pos"], not leg.startswith("F"), not leg.endswith("L"))
                        for leg in UNITREE_LEGS])
LEG_COM_THIGH = np.array([_mirrored(THIGH_INERTIAL_LEFT["pos"], False, not leg.endswith("L")) for leg in UNITREE_LEGS])
LEG_COM_CALF = np.array([_mirrored(CALF_INERTIAL_LEFT["pos"], False, not leg.endswith("L")) for leg in UNITREE_LEGS])

# ---- limits (Unitree order) ----------------------------------------------------------------------
ABDUCTION_RANGE = (-1.0472, 1.0472)
FRONT_THIGH_RANGE = (-1.5708, 3.4907)
REAR_THIGH_RANGE = (-0.5236, 4.5379)
KNEE_RANGE = (-2.7227, -0.83776)
HIP_TORQUE = 23.7
THIGH_TORQUE = 23.7
KNEE_TORQUE = 45.43


def _joint_range(leg: str, joint: str) -> tuple[float, float]:
    if joint == "hip":
        return ABDUCTION_RANGE
    if joint == "thigh":
        return FRONT_THIGH_RANGE if leg.startswith("F") else REAR_THIGH_RANGE
    return KNEE_RANGE


JOINT_RANGES = np.array([_joint_range(leg, j) for leg in UNITREE_LEGS for j in JOINTS_PER_LEG])
TORQUE_LIMITS = np.array([HIP_TORQUE, THIGH_TORQUE, KNEE_TORQUE] * 4)

# ---- postures (Unitree order) --------------------------------------------------------------------
STAND_Q = np.array([0.0, 0.9, -1.8] * 4)
STAND_BASE_HEIGHT = 0.27
LIE_Q = np.array([0.0, 1.25, -2.70] * 4)  # folded legs, belly on the floor
LIE_BASE_HEIGHT = 0.085

# ---- camera payload (on the back; shared by the sim model and the hardware kinematics) ----------
SERVO_MOUNT_POS = np.array([-0.02, 0.0, 0.075])  # servo axis foot point in the base frame
SERVO_AXIS_HEIGHT = 0.035  # servo body height: horn plane above the mount point
CAMERA_ON_HORN = np.array([0.025, 0.0, 0.03])  # camera optical centre in the horn (yaw) frame


def base_T_camera(servo_angle: float) -> np.ndarray:
    """base <- camera optical frame (OpenCV: x right, y down, z forward) at a servo angle.

    At angle 0 the camera looks along base +x; positive angles turn it counter-clockwise.
    """
    c, s = np.cos(servo_angle), np.sin(servo_angle)
    yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    # optical axes expressed in the horn frame: z_opt = +x, x_opt = -y, y_opt = -z
    horn_R_opt = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    T = np.eye(4)
    T[:3, :3] = yaw @ horn_R_opt
    T[:3, 3] = SERVO_MOUNT_POS + np.array([0.0, 0.0, SERVO_AXIS_HEIGHT]) + yaw @ CAMERA_ON_HORN
    return T
