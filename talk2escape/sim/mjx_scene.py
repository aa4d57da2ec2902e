"""The Go2 scene for MuJoCo MJX (the batched GPU simulator), from the same MjSpec code as the CPU model.

:func:`build_mjx_spec` calls :func:`talk2escape.sim.scene.build_spec` (the CPU scene: built-in Go2,
servo-camera payload with its mass, an :class:`~talk2escape.sim.worlds.EmptyWorld` floor) and then
changes only what MJX needs:

* collisions: only the four foot spheres collide, with the floor only (4 contacts). MJX has no cylinder-box (nor
  cylinder-plane with our settings) collision, and on flat ground nothing but the feet touches the
  floor while the robot walks; a fall is detected from the base pose, not from body contacts.
* sensors are removed: the batched controller reads the state from ``qpos``/``qvel`` (ground truth,
  as :class:`~talk2escape.control.estimation.GroundTruthEstimator` does on the CPU) and the foot
  contacts from the solver's contact forces (:func:`foot_normal_forces`).
* solver settings from :class:`~talk2escape.config.MjxConfig` (Newton, iterations, line search, cone).

Nothing here is a second hand-written model: masses, inertias, joints, motors and the foot contact
parameters are the CPU model's.
"""

from __future__ import annotations

import contextlib
import sys

import mujoco
import numpy as np

from talk2escape.config import MjxConfig, RunConfig
from talk2escape.robot import go2
from talk2escape.sim.scene import build_spec
from talk2escape.sim.worlds import EmptyWorld


def import_mjx():
    """``mujoco.mjx``, imported with its import-time notices sent to stderr.

    MJX prints "Failed to import warp" on stdout where the optional Warp backend is absent, which would
    corrupt the JSON that ``t2e bench mjx --json`` prints there.
    """
    with contextlib.redirect_stdout(sys.stderr):
        from mujoco import mjx
    return mjx

FLOOR_GEOM = "floor"


def build_mjx_spec(cfg: RunConfig, mjx_cfg: MjxConfig | None = None, friction: float | None = None) -> mujoco.MjSpec:
    """The CPU scene's MjSpec on an empty floor, reduced to what MJX simulates (see module doc)."""
    mjx_cfg = mjx_cfg or cfg.mjx
    cfg = cfg.model_copy(deep=True)
    cfg.robot.start = "standing"
    if cfg.robot.model != "builtin":
        raise ValueError("mjx: robot.model must be 'builtin' (Menagerie's meshes have no MJX collision pairs here)")
    if friction is not None:
        cfg.robot.foot_friction = float(friction)
    world = EmptyWorld(floor_friction=float(friction)) if friction is not None else EmptyWorld()
    spec, _, _ = build_spec(cfg, world=world)
    feet = set(go2.UNITREE_LEGS)
    for g in spec.geoms:
        if g.name in feet:  # contype 2 & conaffinity 1: a foot touches the floor, never another foot
            g.contype, g.conaffinity = 2, 1
        elif g.name != FLOOR_GEOM:
            g.contype, g.conaffinity = 0, 0
    for s in list(spec.sensors):
        spec.delete(s)
    opt = spec.option
    opt.solver = {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG}[mjx_cfg.solver]
    opt.iterations = int(mjx_cfg.iterations)
    opt.ls_iterations = int(mjx_cfg.ls_iterations)
    opt.cone = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}[mjx_cfg.cone]
    return spec


def build_mjx_model(cfg: RunConfig, mjx_cfg: MjxConfig | None = None, friction: float | None = None) -> mujoco.MjModel:
    """The compiled MjModel of :func:`build_mjx_spec` (``mjx.put_model`` takes it to the device)."""
    return build_mjx_spec(cfg, mjx_cfg, friction).compile()


class Go2Layout:
    """Index maps of the MJX Go2 model (Unitree order), computed once on the host."""

    def __init__(self, model: mujoco.MjModel):
        jids = [model.joint(n).id for n in go2.JOINT_NAMES]
        self.qadr = np.array([model.jnt_qposadr[j] for j in jids])
        self.vadr = np.array([model.jnt_dofadr[j] for j in jids])
        self.act = np.array([model.actuator(n).id for n in go2.MOTOR_NAMES])
        self.foot_geoms = np.array([model.geom(leg).id for leg in go2.UNITREE_LEGS])
        self.floor_geom = model.geom(FLOOR_GEOM).id
        self.nu = model.nu
        key = model.key("stand").id
        self.qpos_stand = model.key_qpos[key].copy()
        self.ctrl_stand = np.zeros(model.nu)  # motors off, the servo held at angle 0


def foot_normal_forces(layout: Go2Layout, mjx_data, cone: str = "pyramidal"):
    """(4,) normal force of each foot on the floor (Unitree order) from the solver's constraint forces.

    The feet-only model has exactly one contact per foot (sphere-plane), in geom order. With a
    pyramidal cone a condim-3 contact has 4 constraint rows whose forces sum to the normal force;
    with an elliptic cone the first row is the normal force. A foot in the air has zero force.
    """
    import jax.numpy as jnp

    con = mjx_data._impl.contact if hasattr(mjx_data, "_impl") and hasattr(mjx_data._impl, "contact") \
        else mjx_data.contact
    efc_force = mjx_data._impl.efc_force if hasattr(mjx_data, "_impl") and hasattr(mjx_data._impl, "efc_force") \
        else mjx_data.efc_force
    adr = con.efc_address  # (ncon,)
    if cone == "pyramidal":
        f = sum(efc_force[jnp.maximum(adr, 0) + k] for k in range(4))
    else:
        f = efc_force[jnp.maximum(adr, 0)]
    f = jnp.where(adr >= 0, f, 0.0)
    g = con.geom  # (ncon, 2)
    per_foot = []
    for gid in layout.foot_geoms.tolist():
        mine = ((g[:, 0] == gid) & (g[:, 1] == layout.floor_geom)) | ((g[:, 1] == gid) & (g[:, 0] == layout.floor_geom))
        per_foot.append(jnp.sum(jnp.where(mine, f, 0.0)))
    return jnp.stack(per_foot)
