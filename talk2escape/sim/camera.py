"""Offscreen RGB-D-segmentation rendering of the servo camera.

Two GPU passes per frame: a lit colour pass, then one flat ID-colour pass whose colour buffer gives
the segmentation and whose depth buffer gives metric depth (read together, which is why depth
costs no extra pass). Glass (geom group ``GLASS_GEOM_GROUP``, a reality's glass doors) is drawn in the colour
pass only: depth and segmentation look through it, as an active-stereo camera does. Odometry needs depth
alone: :meth:`RgbdRenderer.render_depth` draws one flat pass and reads back only its depth. Depth is planar
(along the optical axis) like a RealSense stream; returns outside [depth_min, depth_max] read 0, as the
D435 reports "no data".

Every pass draws into an offscreen buffer of exactly its own size. On llvmpipe a 320x240 viewport in
the scene's 640x480 4x-multisampled buffer cost 2.4x (colour) to 2.7x (depth) the time of the same
viewport filling a buffer of its own size, for bit-identical pixels, depth and labels (measured in a
house scene). The depth buffer has no multisampling: the depth read back is the same without it.
"""

from __future__ import annotations

import os

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # headless CPU machines render through Mesa's EGL

import mujoco  # noqa: E402

from talk2escape.config import CameraConfig  # noqa: E402
from talk2escape.sim.go2_model import ROBOT_GEOM_GROUP  # noqa: E402
from talk2escape.sim.semantics import LabelMap  # noqa: E402
from talk2escape.sim.worlds.reflective import GLASS_GEOM_GROUP  # noqa: E402

# MuJoCo camera frame (x right, y up, z backward) -> OpenCV optical frame (x right, y down, z forward)
_MJCAM_R_OPTICAL = np.diag([1.0, -1.0, -1.0])


def render_backend() -> str:
    return os.environ.get("MUJOCO_GL", "egl")


def _gl_context_class():
    """The GL context class for MUJOCO_GL, even if mujoco was imported before it was set."""
    backend = render_backend()
    if backend == "egl":
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
        from mujoco.osmesa import GLContext
    else:
        from mujoco.glfw import GLContext
    return GLContext


class RgbdRenderer:
    def __init__(self, model: mujoco.MjModel, camera: str, cfg: CameraConfig):
        self.model = model
        self.cfg = cfg
        self.cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self.cam_id < 0:
            raise ValueError(f"camera {camera!r} not in model")
        w, h = cfg.width, cfg.height
        self._gl = _gl_context_class()(w, h)
        self._gl.make_current()
        self._ctx = self._offscreen_context(w, h, model.vis.quality.offsamples)  # colour and labels
        # per depth size: its own offscreen context and the array its depth is read into
        self._depth_targets: dict[tuple[int, int], tuple[mujoco.MjrContext, np.ndarray]] = {}
        self._scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom + 100))
        self._opt = mujoco.MjvOption()
        self._opt.geomgroup[:] = 1  # every group visible, robot included (it is in the real image too)
        self._opt.sitegroup[:] = 0
        # the flat pass (depth, labels) leaves the glass out; only a scene with glass needs its own update
        self._has_glass = bool(np.any(model.geom_group == GLASS_GEOM_GROUP))
        self._opt_flat = mujoco.MjvOption()
        self._opt_flat.geomgroup[:] = 1
        self._opt_flat.geomgroup[GLASS_GEOM_GROUP] = 0
        self._opt_flat.sitegroup[:] = 0
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = self.cam_id
        self._rect = mujoco.MjrRect(0, 0, w, h)
        self._rgb = np.empty((h, w, 3), np.uint8)
        self._ids = np.empty((h, w, 3), np.uint8)
        self._zbuf = np.empty((h, w), np.float32)
        robot_geoms = {g for g in range(model.ngeom) if model.geom_group[g] == ROBOT_GEOM_GROUP}
        self.labels = LabelMap.from_model(model, robot_geoms)

    def _offscreen_context(self, width: int, height: int, samples: int) -> mujoco.MjrContext:
        """An MjrContext whose offscreen buffer is ``width`` x ``height`` with ``samples`` (MjrContext
        takes both from the model's visual options, which are restored afterwards)."""
        vis = self.model.vis
        saved = vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples
        vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples = width, height, samples
        try:
            return mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_150)
        finally:
            vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples = saved

    def render(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (rgb uint8 HxWx3, depth float32 HxW metres, label ids int32 HxW)."""
        self._gl.make_current()
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        mujoco.mjv_updateScene(self.model, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.cfg.shadows
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = False
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = False
        mujoco.mjr_render(self._rect, self._scene, self._ctx)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._ctx)

        if self._has_glass:
            mujoco.mjv_updateScene(self.model, data, self._opt_flat, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL,
                                   self._scene)
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        mujoco.mjr_render(self._rect, self._scene, self._ctx)
        mujoco.mjr_readPixels(self._ids, self._zbuf, self._rect, self._ctx)

        rgb = np.flipud(self._rgb).copy()  # GL rows start at the bottom
        depth = self._linear_depth(np.flipud(self._zbuf))
        seg = self._segment(np.flipud(self._ids))
        return rgb, depth, seg

    def render_depth(self, data: mujoco.MjData, width: int, height: int) -> np.ndarray:
        """Depth only (float32 HxW metres) at ``width`` x ``height``: one flat pass, no colour read-back.

        The camera's intrinsic frustum does not depend on the viewport, so a viewport of the same
        aspect ratio gives the same image at a lower resolution (intrinsics scale with the size)."""
        self._gl.make_current()
        target = self._depth_targets.get((width, height))
        if target is None:
            target = self._depth_targets[(width, height)] = (self._offscreen_context(width, height, 0),
                                                             np.empty((height, width), np.float32))
        ctx, zbuf = target
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, ctx)
        mujoco.mjv_updateScene(self.model, data, self._opt_flat, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL,
                               self._scene)
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True  # flat colours: the cheapest fragment work
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        rect = mujoco.MjrRect(0, 0, width, height)
        mujoco.mjr_render(rect, self._scene, ctx)
        mujoco.mjr_readPixels(None, zbuf, rect, ctx)
        return self._linear_depth(np.flipud(zbuf))

    def _linear_depth(self, zbuf: np.ndarray) -> np.ndarray:
        extent = self.model.stat.extent
        n = float(self.model.vis.map.znear * extent)
        f = float(self.model.vis.map.zfar * extent)
        # Standard OpenGL perspective depth buffer: window z in [0, 1] -> NDC -> eye-space distance.
        z_ndc = 2.0 * zbuf.astype(np.float64) - 1.0
        z = (2.0 * f * n) / ((f + n) - z_ndc * (f - n))
        z = z.astype(np.float32)
        z[(z < self.cfg.depth_min) | (z > self.cfg.depth_max)] = 0.0
        return z

    def _segment(self, ids: np.ndarray) -> np.ndarray:
        seg_id = ids[..., 0].astype(np.int32) | (ids[..., 1].astype(np.int32) << 8) | (ids[..., 2].astype(np.int32) << 16)
        n = self._scene.ngeom
        lut = np.zeros(n + 2, dtype=np.int32)  # seg id 0 = background -> label 0
        for g in self._scene.geoms[:n]:
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.objid >= 0:
                lut[g.segid + 1] = self.labels.geom_label_ids[g.objid]
        seg_id = np.clip(seg_id, 0, n + 1)
        return lut[seg_id]

    def camera_pose_world(self, data: mujoco.MjData) -> np.ndarray:
        """world <- optical frame (OpenCV convention), ground truth."""
        T = np.eye(4)
        T[:3, :3] = data.cam_xmat[self.cam_id].reshape(3, 3) @ _MJCAM_R_OPTICAL
        T[:3, 3] = data.cam_xpos[self.cam_id]
        return T

    def close(self) -> None:
        for ctx, _ in self._depth_targets.values():
            ctx.free()
        self._depth_targets.clear()
        if self._ctx is not None:
            self._ctx.free()
            self._ctx = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None
