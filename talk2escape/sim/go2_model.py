"""The Go2 as an MjSpec: the built-in primitive model, or Menagerie's meshes through mujoco-menagerie.

Both variants expose the same names: joints ``FR_hip_joint`` ..., motors ``FR_hip`` ... (actuators
in Unitree order), foot geoms ``FR``/``FL``/``RR``/``RL``, touch sites ``FR_touch`` ..., an ``imu``
site with ``imu_quat``/``imu_gyro``/``imu_accel`` sensors, and a ``base`` body.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

from talk2escape.config import RobotConfig, per_motor
from talk2escape.robot import go2

ROBOT_GEOM_GROUP = 1  # every geom of the robot and payload lives in this group (label "robot")

_BLACK = [0.12, 0.12, 0.13, 1.0]
_GREY = [0.67, 0.69, 0.77, 1.0]
_METAL = [0.9, 0.95, 0.95, 1.0]


def _mirror(inertial: dict, mx: bool, my: bool) -> dict:
    """Mirror an inertial frame across x=0 and/or y=0 (the Go2 legs are mirror images)."""
    M = np.diag([-1.0 if mx else 1.0, -1.0 if my else 1.0, 1.0])
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.array(inertial["quat"], float))
    # M R M is a proper rotation that keeps the principal moments (M D M = D for diagonal D)
    R2 = M @ R.reshape(3, 3) @ M
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, R2.flatten())
    return dict(pos=tuple(M @ np.array(inertial["pos"])), quat=tuple(q), diag=inertial["diag"])


def with_point_mass(mass: float, inertial: dict, extra_kg: float, offset) -> tuple[float, dict]:
    """A body's mass and inertial frame after a point mass ``extra_kg`` is fixed at ``offset`` (body frame) from its
    centre of mass: the CoM moves to the weighted mean, the inertia about the new CoM is both parts' by the
    parallel-axis theorem, diagonalised again (principal moments and the rotation to them)."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.array(inertial["quat"], float))
    R = R.reshape(3, 3)
    inertia = R @ np.diag(np.array(inertial["diag"], float)) @ R.T
    c = np.array(inertial["pos"], float)
    p = c + np.array(offset, float)
    total = mass + extra_kg
    com = (mass * c + extra_kg * p) / total

    def steiner(d, m):
        return m * (float(d @ d) * np.eye(3) - np.outer(d, d))

    inertia = inertia + steiner(c - com, mass) + steiner(p - com, extra_kg)
    moments, axes = np.linalg.eigh(0.5 * (inertia + inertia.T))
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1.0  # a proper rotation
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, axes.flatten())
    return total, dict(pos=tuple(com), quat=tuple(q), diag=tuple(moments))


def _base_inertial(cfg: RobotConfig, mass: float, inertial: dict) -> tuple[float, dict]:
    """The trunk's inertial with the configured extra payload (``robot.payload_mass_kg``); nominal unchanged."""
    if cfg.payload_mass_kg <= 0.0:
        return mass, inertial
    return with_point_mass(mass, inertial, cfg.payload_mass_kg, cfg.payload_com_offset_m)


def _joint_damping(cfg: RobotConfig, joint_name: str) -> float:
    """``robot.joint_damping`` of one joint (one value for all, or 12 in Unitree motor order)."""
    if not isinstance(cfg.joint_damping, list):
        return cfg.joint_damping
    return float(cfg.joint_damping[go2.JOINT_NAMES.index(joint_name)])


def _set_inertial(body: mujoco.MjsBody, mass: float, inertial: dict) -> None:
    body.mass = mass
    body.ipos = list(inertial["pos"])
    body.iquat = list(inertial["quat"])
    body.inertia = list(inertial["diag"])
    body.explicitinertial = True


def _leg(base: mujoco.MjsBody, leg: str, cfg: RobotConfig) -> None:
    front = leg.startswith("F")
    left = leg.endswith("L")
    side = 1.0 if left else -1.0
    jkw = dict(armature=cfg.joint_armature, frictionloss=cfg.joint_frictionloss)

    hip = base.add_body(name=f"{leg}_hip", pos=list(go2.HIP_OFFSETS[leg]))
    _set_inertial(hip, go2.HIP_MASS, _mirror(go2.HIP_INERTIAL_FRONT_LEFT, mx=not front, my=not left))
    hip.add_joint(name=f"{leg}_hip_joint", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[1, 0, 0],
                  range=list(go2.ABDUCTION_RANGE), damping=_joint_damping(cfg, f"{leg}_hip_joint"), **jkw)
    hip.add_geom(name=f"{leg}_hip_col", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.046, 0.02, 0],
                 pos=[0, side * 0.08, 0], quat=[0.707107, 0.707107, 0, 0], rgba=_METAL,
                 group=ROBOT_GEOM_GROUP, condim=1)

    thigh = hip.add_body(name=f"{leg}_thigh", pos=[0, side * go2.THIGH_OFFSET, 0])
    _set_inertial(thigh, go2.THIGH_MASS, _mirror(go2.THIGH_INERTIAL_LEFT, mx=False, my=not left))
    thigh.add_joint(name=f"{leg}_thigh_joint", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0],
                    range=list(go2.FRONT_THIGH_RANGE if front else go2.REAR_THIGH_RANGE),
                    damping=_joint_damping(cfg, f"{leg}_thigh_joint"), **jkw)
    thigh.add_geom(name=f"{leg}_thigh_col", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1065, 0.01225, 0.017],
                   pos=[0, 0, -0.1065], quat=[0.707107, 0, 0.707107, 0], rgba=_GREY,
                   group=ROBOT_GEOM_GROUP, condim=1)

    calf = thigh.add_body(name=f"{leg}_calf", pos=[0, 0, -go2.THIGH_LENGTH])
    _set_inertial(calf, go2.CALF_MASS, _mirror(go2.CALF_INERTIAL_LEFT, mx=False, my=not left))
    calf.add_joint(name=f"{leg}_calf_joint", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0],
                   range=list(go2.KNEE_RANGE), damping=_joint_damping(cfg, f"{leg}_calf_joint"), **jkw)
    calf.add_geom(name=f"{leg}_calf_col", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.012, 0.06, 0],
                  pos=[0.008, 0, -0.06], quat=[0.994493, 0, -0.104807, 0], rgba=_BLACK,
                  group=ROBOT_GEOM_GROUP, condim=1)
    calf.add_geom(name=f"{leg}_shin_col", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.011, 0.0325, 0],
                  pos=[0.02, 0, -0.148], quat=[0.999688, 0, 0.0249974, 0], rgba=_BLACK,
                  group=ROBOT_GEOM_GROUP, condim=1)
    _add_foot(calf, leg, cfg)


def _add_foot(calf: mujoco.MjsBody, leg: str, cfg: RobotConfig, add_geom: bool = True) -> None:
    foot_pos = [go2.FOOT_OFFSET_X, 0, -go2.CALF_LENGTH]
    if add_geom:
        calf.add_geom(name=leg, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[go2.FOOT_RADIUS, 0, 0], pos=foot_pos,
                      rgba=_BLACK, group=ROBOT_GEOM_GROUP, condim=3, priority=1,
                      friction=[cfg.foot_friction, 0.02, 0.01],
                      # soft rubber foot (Menagerie's values): impedance ramps up over 3 cm
                      solimp=[0.015, 1.0, 0.031, 0.5, 2.0])
    # touch sensing volume slightly larger than the foot
    calf.add_site(name=f"{leg}_touch", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[go2.FOOT_RADIUS + 0.006, 0, 0],
                  pos=foot_pos, group=4)
    calf.add_site(name=f"{leg}_foot", pos=foot_pos, group=4)


def build_builtin(cfg: RobotConfig, spec: mujoco.MjSpec | None = None, parent=None) -> mujoco.MjSpec:
    """Add the built-in Go2 to ``spec`` under ``parent`` (a body or frame; a new spec if None)."""
    if spec is None:
        spec = mujoco.MjSpec()
        spec.modelname = "go2"
    spec.compiler.degree = False  # every angle in this package is in radians
    parent = parent if parent is not None else spec.worldbody
    base = parent.add_body(name="base", pos=[0, 0, go2.STAND_BASE_HEIGHT])
    _set_inertial(base, *_base_inertial(cfg, go2.BASE_MASS, go2.BASE_INERTIAL))
    base.add_freejoint(name="root")
    base.add_geom(name="base_col", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1881, 0.04675, 0.057], rgba=_BLACK,
                  group=ROBOT_GEOM_GROUP, condim=1)
    base.add_geom(name="head_col", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.05, 0.045, 0],
                  pos=[0.285, 0, 0.01], rgba=_GREY, group=ROBOT_GEOM_GROUP, condim=1)
    base.add_geom(name="chin_col", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.047, 0, 0], pos=[0.293, 0, -0.06],
                  rgba=_GREY, group=ROBOT_GEOM_GROUP, condim=1)
    base.add_site(name="imu", pos=[-0.02557, 0, 0.04232])
    for leg in go2.MUJOCO_LEGS:
        _leg(base, leg, cfg)
    _add_motors_and_sensors(spec, cfg)
    return spec


def _add_motors_and_sensors(spec: mujoco.MjSpec, cfg: RobotConfig) -> None:
    # motor strength is the actuator's gear: ctrl (and actuator_force, the reported tau_est) stays the torque the
    # motor board commands and clips to its limit, the joint gets strength times that (qfrc_actuator)
    strength = per_motor(cfg.motor_strength)
    for name, lim, k in zip(go2.MOTOR_NAMES, go2.TORQUE_LIMITS, strength):
        a = spec.add_actuator(name=name, target=f"{name}_joint", trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.set_to_motor()
        a.ctrlrange = [-lim, lim]
        a.ctrllimited = True
        if k != 1.0:
            a.gear = [k, 0.0, 0.0, 0.0, 0.0, 0.0]
    obj_site = mujoco.mjtObj.mjOBJ_SITE
    spec.add_sensor(name="imu_quat", type=mujoco.mjtSensor.mjSENS_FRAMEQUAT, objtype=obj_site, objname="imu")
    spec.add_sensor(name="imu_gyro", type=mujoco.mjtSensor.mjSENS_GYRO, objtype=obj_site, objname="imu")
    spec.add_sensor(name="imu_accel", type=mujoco.mjtSensor.mjSENS_ACCELEROMETER, objtype=obj_site, objname="imu")
    for leg in go2.UNITREE_LEGS:
        spec.add_sensor(name=f"{leg}_touch", type=mujoco.mjtSensor.mjSENS_TOUCH, objtype=obj_site,
                        objname=f"{leg}_touch")


def build_menagerie(cfg: RobotConfig) -> mujoco.MjSpec:
    """Menagerie's Go2 (meshes), retuned for torque control and given our sensors and names."""
    path = _menagerie_go2_xml()
    spec = mujoco.MjSpec.from_file(str(path))
    for j in spec.joints:
        if j.type == mujoco.mjtJoint.mjJNT_HINGE:
            # MuJoCo 4: linear term of the damping polynomial
            damping = _joint_damping(cfg, j.name) if j.name in go2.JOINT_NAMES else per_motor(cfg.joint_damping)[0]
            j.damping = [damping, 0.0, 0.0]
            j.armature = cfg.joint_armature
            j.frictionloss = cfg.joint_frictionloss
    base = spec.body("base")
    base.pos = [0, 0, go2.STAND_BASE_HEIGHT]
    if cfg.payload_mass_kg > 0.0:
        if not np.isnan(base.fullinertia[0]):
            raise ValueError("robot.payload_mass_kg: Menagerie's base has a full inertia matrix; not supported")
        mass, inertial = _base_inertial(cfg, base.mass, dict(pos=tuple(base.ipos), quat=tuple(base.iquat),
                                                             diag=tuple(base.inertia)))
        _set_inertial(base, mass, inertial)
    for g in spec.geoms:
        g.group = ROBOT_GEOM_GROUP if g.contype or g.conaffinity else g.group
    if base.first_joint() is not None and not base.first_joint().name:
        base.first_joint().name = "root"
    for leg in go2.MUJOCO_LEGS:
        _add_foot(spec.body(f"{leg}_calf"), leg, cfg, add_geom=False)
    # Menagerie already has its motors (Unitree order, same names); replace them so limits are ours.
    for a in list(spec.actuators):
        spec.delete(a)
    for k in list(spec.keys):
        spec.delete(k)
    _add_motors_and_sensors(spec, cfg)
    return spec


def _menagerie_go2_xml() -> Path:
    """Path of Menagerie's go2.xml: MENAGERIE_ROOT first (offline copy), else the package cache."""
    root = os.environ.get("MENAGERIE_ROOT")
    if root and (Path(root) / "unitree_go2" / "go2.xml").exists():
        return Path(root) / "unitree_go2" / "go2.xml"
    try:
        import mujoco_menagerie  # type: ignore

        return Path(mujoco_menagerie.get("unitree_go2").xml("go2"))
    except Exception as exc:  # no network, package missing, corrupt cache ...
        raise FileNotFoundError(
            "robot.model=menagerie: could not load unitree_go2 through mujoco-menagerie "
            f"({type(exc).__name__}: {exc}). Set MENAGERIE_ROOT to a local mujoco_menagerie checkout."
        ) from None


def add_go2(cfg: RobotConfig, spec: mujoco.MjSpec, frame: mujoco.MjsFrame) -> None:
    """Put the configured Go2 into ``spec`` at ``frame`` (built in place, or attached from Menagerie)."""
    if cfg.model == "builtin":
        build_builtin(cfg, spec, frame)
        return
    import warnings

    robot = build_menagerie(cfg)
    with warnings.catch_warnings():
        # No name prefix on purpose: joint/motor names stay Unitree's.
        warnings.filterwarnings("ignore", message="Attaching a spec with an empty prefix")
        frame.attach_body(robot.body("base"), "", "")


TEST_STAND = "test_stand"  # the mocap body a hung trunk is welded to (sim.hang)


def add_test_stand(spec: mujoco.MjSpec, pos, quat) -> None:
    """Hold the trunk as a test stand does: a fixed (mocap) anchor at ``pos``/``quat`` and a weld that keeps the
    ``base`` body at the anchor's pose, so the legs swing freely with the feet in the air."""
    spec.worldbody.add_body(name=TEST_STAND, pos=list(pos), quat=list(quat), mocap=True)
    # anchor (data[0:3]) 0, relpose (data[3:10]): base relative to the anchor, the identity; torquescale 1
    spec.add_equality(name="test_stand_weld", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                      name1=TEST_STAND, name2="base", data=[0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0])
