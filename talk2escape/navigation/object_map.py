"""Where the recognised objects are: the GTA-style map's semantic layer.

Each step, every object the recognition system names in a view (the labels the prompt lists) is placed on the
map: its pixels' depths, back-projected through the view's *estimated* pose, give a point whose median on the
floor plane is the object's place. A sighting within ``merge_m`` of an earlier one of the same name is the same
object (its place is the running mean). The prompt lists them with distance and bearing from the robot, so an
object seen while the instruction was elsewhere can be walked back to once the instruction gets there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from talk2escape.perception.prompt_views import DEFAULT_IGNORED_LABELS, visible_labels

OBJECTS_TITLE = "Objects on the map"
STRUCTURE_LABELS = frozenset({"wall", "floor", "ceiling", "door", "window"})  # the map itself shows these


@dataclass(frozen=True)
class ObjectMapConfig:
    merge_m: float = 1.0  # a sighting this close to a known object of the same name is that object
    min_fraction: float = 0.005  # of the view's pixels, as the prompt's object lists
    max_points: int = 400  # pixels back-projected per object and view
    max_range_m: float = 6.0  # farther sightings are too uncertain to place
    max_listed: int = 12  # the nearest this many are in the prompt


@dataclass
class MappedObject:
    name: str
    xy: np.ndarray  # odometry frame, the running mean of its sightings
    sightings: int
    last_step: int


class ObjectMap:
    """Objects placed on the map from the views (set up once per episode, updated every step)."""

    def __init__(self, cfg: ObjectMapConfig = ObjectMapConfig()):
        self.cfg = cfg
        self.objects: list[MappedObject] = []

    def observe(self, views, step: int) -> None:
        ignore = set(DEFAULT_IGNORED_LABELS) | STRUCTURE_LABELS
        for view in views:
            for seen in visible_labels(view.segmentation, view.frame.labels, min_fraction=self.cfg.min_fraction,
                                       ignore=ignore):
                xy = self._place(view, seen.name)
                if xy is not None:
                    self._add(seen.name, xy, step)

    def _place(self, view, name: str) -> np.ndarray | None:
        """The median floor-plane point of the object's pixels with a depth return, or None."""
        ids = [i for i, n in enumerate(view.frame.labels) if n == name]
        mask = np.isin(view.segmentation, ids) & (view.depth > 0.0) & (view.depth < self.cfg.max_range_m)
        rows, cols = np.nonzero(mask)
        if rows.size == 0:
            return None
        if rows.size > self.cfg.max_points:  # evenly spread over the object's pixels, the same every run
            pick = np.linspace(0, rows.size - 1, self.cfg.max_points).astype(int)
            rows, cols = rows[pick], cols[pick]
        K = view.frame.intrinsics
        z = view.depth[rows, cols].astype(float)
        pts = np.stack([(cols - K.cx) * z / K.fx, (rows - K.cy) * z / K.fy, z, np.ones_like(z)])
        world = view.pose_odom @ pts
        return np.median(world[:2], axis=1)

    def _add(self, name: str, xy: np.ndarray, step: int) -> None:
        same = [o for o in self.objects if o.name == name and np.linalg.norm(o.xy - xy) < self.cfg.merge_m]
        if same:
            o = min(same, key=lambda o: float(np.linalg.norm(o.xy - xy)))
            o.xy = (o.xy * o.sightings + xy) / (o.sightings + 1)
            o.sightings += 1
            o.last_step = step
        else:
            self.objects.append(MappedObject(name, np.asarray(xy, float), 1, step))

    def prompt_lines(self, robot_xy: Sequence[float], heading_rad: float, side_of) -> list[str]:
        """The nearest objects as prompt lines (``side_of``: a bearing in degrees -> "ahead-left" and so on)."""
        if not self.objects:
            return []
        here = np.asarray(robot_xy, float)[:2]
        near = sorted(self.objects, key=lambda o: float(np.linalg.norm(o.xy - here)))[:self.cfg.max_listed]
        lines = [f"{OBJECTS_TITLE} (where the recognition system saw them):"]
        for o in near:
            d = o.xy - here
            bearing = math.degrees(math.remainder(math.atan2(d[1], d[0]) - heading_rad, math.tau))
            lines.append(f"- {o.name} at ({o.xy[0]:.1f}, {o.xy[1]:.1f}): {np.linalg.norm(d):.1f} m {side_of(bearing)} "
                         f"(bearing {bearing:+.0f} degrees), last seen at step {o.last_step}")
        return lines
