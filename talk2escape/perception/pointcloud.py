"""Depth image -> 3D points, in the camera's optical frame and in the robot's base frame.

Plain numpy in, plain numpy out: this runs on the robot as well as in simulation, so it knows only
the camera model (:class:`~talk2escape.robot.interface.CameraIntrinsics`) and the payload geometry
(:func:`talk2escape.robot.go2.base_T_camera`), never the simulator.

Conventions
-----------
* Depth is planar (metres along the optical axis, as a RealSense reports it); 0 means no return.
* Optical frame (OpenCV): x right, y down, z forward. A pixel (u, v) with depth z back-projects to
  ``((u - cx) z / fx, (v - cy) z / fy, z)``: OpenCV's convention, pixel centres at integer
  coordinates. (The simulator's intrinsics put cx = W/2 while its pixel centres sit at u + 0.5, half
  a pixel off this convention: a constant ~0.17 deg rotation of the cloud, harmless for odometry.)
* Base frame: x forward, y left, z up, origin at the base body origin (about 0.28 m above the
  floor when standing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from talk2escape.robot import go2
from talk2escape.robot.interface import CameraIntrinsics

# The robot's own body, legs included, as seen by its camera: an axis-aligned box in the base frame
# (Go2 trunk 0.38 x 0.09 m plus the thigh offsets and swinging feet, with ~5 cm margin). The floor
# under the robot falls inside it too, which is fine: it is the part of the floor that the legs hide.
SELF_BOX_MIN = (-0.42, -0.26, -0.40)
SELF_BOX_MAX = (0.40, 0.26, 0.22)


@dataclass(frozen=True)
class CloudParams:
    """What :func:`depth_to_body_cloud` keeps (see ``OdometryConfig`` for the tuned values)."""

    min_range: float = 0.25  # m from the optical centre
    max_range: float = 6.0  # m; stereo depth error grows with z^2, far points are noise
    stride: int = 2  # use every stride-th pixel in u and v
    voxel_size: float = 0.0  # m; 0 = no voxel downsampling here
    self_box_min: tuple[float, float, float] = SELF_BOX_MIN
    self_box_max: tuple[float, float, float] = SELF_BOX_MAX
    min_height: float | None = None  # m in the base frame; drop points below (e.g. the floor), None = keep
    median: int = 0  # median filter kernel on the depth image before back-projection (0: off, 3 or 5)


def backproject(depth: np.ndarray, intrinsics: CameraIntrinsics, stride: int = 1, min_range: float = 0.0,
                max_range: float = np.inf) -> np.ndarray:
    """Valid pixels of a planar depth image as (N, 3) float64 points in the optical frame.

    Invalid pixels (0, negative, NaN or inf) are dropped, and so are points whose Euclidean distance
    from the optical centre is outside ``[min_range, max_range]``.
    """
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"depth: expected an (H, W) image, got shape {depth.shape}")
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    h, w = depth.shape
    if (w, h) != (intrinsics.width, intrinsics.height):
        raise ValueError(f"depth is {w}x{h} but the intrinsics are for {intrinsics.width}x{intrinsics.height}")
    z = depth[::stride, ::stride].astype(np.float64)
    v, u = np.mgrid[0:h:stride, 0:w:stride]
    ok = np.isfinite(z) & (z > 0.0)
    z, u, v = z[ok], u[ok], v[ok]
    x = (u - intrinsics.cx) * z / intrinsics.fx
    y = (v - intrinsics.cy) * z / intrinsics.fy
    pts = np.stack([x, y, z], axis=1)
    if min_range > 0.0 or np.isfinite(max_range):
        r = np.linalg.norm(pts, axis=1)
        pts = pts[(r >= min_range) & (r <= max_range)]
    return pts


def median_depth(depth: np.ndarray, ksize: int = 5) -> np.ndarray:
    """Median-filter a depth image: per-pixel range noise drops ~4x (5x5) while edges stay sharp.

    No-return pixels (0) take part in the median, so a pixel whose window is mostly holes becomes a
    hole itself instead of borrowing depth from far away.
    """
    import cv2

    if ksize not in (3, 5):
        raise ValueError(f"median kernel must be 3 or 5 for float depth, got {ksize}")
    return cv2.medianBlur(np.ascontiguousarray(depth, dtype=np.float32), ksize)


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4x4 rigid transform to (N, 3) points."""
    T = np.asarray(T, float)
    return points @ T[:3, :3].T + T[:3, 3]


def camera_to_body(points_cam: np.ndarray, servo_angle: float) -> np.ndarray:
    """Optical-frame points -> base frame, through the *measured* servo angle."""
    return transform_points(go2.base_T_camera(servo_angle), points_cam)


def crop_box_mask(points: np.ndarray, lo, hi) -> np.ndarray:
    """True for points inside the axis-aligned box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return np.all((points >= lo) & (points <= hi), axis=1)


def remove_self(points_body: np.ndarray, lo=SELF_BOX_MIN, hi=SELF_BOX_MAX) -> np.ndarray:
    """Drop the points that lie on the robot itself (inside the body crop box, base frame)."""
    return points_body[~crop_box_mask(points_body, lo, hi)]


def voxel_downsample(points: np.ndarray, voxel: float) -> np.ndarray:
    """One point per occupied voxel: the centroid of the points that fell into it.

    The three voxel indices are packed into one int64 (offset to the cloud's bounding box) so the
    grouping is a 1-D sort and a ``bincount`` (~2 ms for 18k points, 8x faster than a row-wise
    ``np.unique``); packing keeps the lexicographic voxel order, so the output is the same."""
    if voxel <= 0.0 or len(points) == 0:
        return points
    keys = np.floor(points / voxel).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    if float(span[0]) * float(span[1]) * float(span[2]) >= 2.0 ** 62:  # absurd extents: no packing
        _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    else:
        flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
        _, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    out = np.empty((len(counts), 3))
    for axis in range(3):
        out[:, axis] = np.bincount(inverse, weights=points[:, axis], minlength=len(counts))
    return out / counts[:, None]


def depth_to_body_cloud(depth: np.ndarray, intrinsics: CameraIntrinsics, servo_angle: float,
                        params: CloudParams = CloudParams()) -> np.ndarray:
    """The whole chain: valid pixels -> optical frame -> base frame, self and (optionally) floor removed,
    downsampled. Returns (N, 3) float64 base-frame points (N may be 0)."""
    if params.median:
        depth = median_depth(depth, params.median)
    pts = backproject(depth, intrinsics, params.stride, params.min_range, params.max_range)
    pts = camera_to_body(pts, servo_angle)
    pts = remove_self(pts, params.self_box_min, params.self_box_max)
    if params.min_height is not None:
        pts = pts[pts[:, 2] >= params.min_height]
    return voxel_downsample(pts, params.voxel_size)
