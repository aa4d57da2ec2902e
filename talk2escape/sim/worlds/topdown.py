"""Top-down episode maps (OpenCV): rooms, walls, doors, labelled landmarks, start, goal, reference path."""

from __future__ import annotations

import math
from typing import Sequence

import cv2
import numpy as np

from talk2escape.navigation.episodes import Episode, habitat_to_ours
from talk2escape.sim.worlds.layout import PALETTE, Layout, door_jamb_rects

_SKIP_LABELS = {"rug", "chair", "monitor", "mirror", "stove"}  # drawn, not labelled


def _bgr(colour: str, lighten: float = 0.0) -> tuple[int, int, int]:
    r, g, b, _ = PALETTE[colour]
    r, g, b = (c + (1 - c) * lighten for c in (r, g, b))
    return int(b * 255), int(g * 255), int(r * 255)


def draw_map(layout: Layout, episode: Episode | None = None, locations: np.ndarray | None = None,
             scale: float = 60.0, trajectory: Sequence[Sequence[float]] | None = None) -> np.ndarray:
    """A BGR image of the house; with an episode, its start (green, with heading), goal (red, with the
    success radius), reference path (blue) and, for aliased episodes, the distractor (orange)."""
    pad = 40
    w = int(layout.width * scale) + 2 * pad
    h = int(layout.depth * scale) + 2 * pad + 30
    img = np.full((h, w, 3), 255, dtype=np.uint8)

    def px(x: float, y: float) -> tuple[int, int]:
        return int(round(pad + x * scale)), int(round(h - 30 - pad - y * scale))

    def rect(r, colour, thickness=-1):
        x0, x1, y0, y1 = r
        cv2.rectangle(img, px(x0, y1), px(x1, y0), colour, thickness)

    for room in layout.rooms:
        rect((room.x0, room.x1, room.y0, room.y1), _bgr(room.floor_colour, 0.6))
    for room in layout.rooms:
        cx, cy = room.centre
        label = room.id.replace("_", " ")
        (tw, _), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)
        org = px(cx, room.y1 - 0.35)
        cv2.putText(img, label, (org[0] - tw // 2, org[1]), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (90, 90, 90), 1,
                    cv2.LINE_AA)
    for f in layout.furniture:
        if f.label == "rug":
            rect(f.footprint_world, _bgr(f.colour, 0.4))
    for f in layout.furniture:
        if f.label == "rug":
            continue
        if f.label in ("plant", "lamp") and abs(f.hx - f.hy) < 1e-9:
            cv2.circle(img, px(f.x, f.y), max(2, int(f.hx * scale)), _bgr(f.colour), -1)
            cv2.circle(img, px(f.x, f.y), max(2, int(f.hx * scale)), (40, 40, 40), 1)
        else:
            rect(f.footprint_world, _bgr(f.colour))
            rect(f.footprint_world, (40, 40, 40), 1)
    for wall in layout.walls:
        rect(wall.box, (30, 30, 30))
    for d in layout.doors:
        for r in door_jamb_rects(d):
            rect(r, _bgr(d.colour))
            rect(r, (30, 30, 30), 1)
    for f in layout.furniture:
        if f.label in _SKIP_LABELS:
            continue
        p = px(f.x, f.y)
        cv2.putText(img, f.label, (p[0] - 14, p[1] + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (255, 255, 255), 3,
                    cv2.LINE_AA)
        cv2.putText(img, f.label, (p[0] - 14, p[1] + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 1,
                    cv2.LINE_AA)

    if episode is not None:
        if locations is not None and len(locations):
            pts = np.array([px(*p[:2]) for p in locations], dtype=np.int32)
            cv2.polylines(img, [pts], False, (235, 180, 120), 2, cv2.LINE_AA)
        ref = episode.reference_path_ours
        if len(ref):
            pts = np.array([px(*p[:2]) for p in ref], dtype=np.int32)
            cv2.polylines(img, [pts], False, (200, 90, 20), 2, cv2.LINE_AA)
            for p in pts:
                cv2.circle(img, tuple(int(c) for c in p), 4, (200, 90, 20), -1)
        if trajectory is not None and len(trajectory):
            pts = np.array([px(*p[:2]) for p in trajectory], dtype=np.int32)
            cv2.polylines(img, [pts], False, (160, 40, 160), 2, cv2.LINE_AA)
        g = episode.goal_ours
        cv2.circle(img, px(g[0], g[1]), int(episode.success_radius * scale), (60, 60, 220), 1, cv2.LINE_AA)
        cv2.circle(img, px(g[0], g[1]), 8, (40, 40, 220), -1)
        if episode.info.get("aliased") and episode.info.get("distractor_position"):
            dp = habitat_to_ours(episode.info["distractor_position"])
            c = px(dp[0], dp[1])
            cv2.drawMarker(img, c, (0, 140, 255), cv2.MARKER_TILTED_CROSS, 18, 3)
        s = episode.start_ours
        yaw = episode.start_yaw
        cv2.circle(img, px(s[0], s[1]), 8, (40, 170, 40), -1)
        tip = px(s[0] + 0.6 * math.cos(yaw), s[1] + 0.6 * math.sin(yaw))
        cv2.arrowedLine(img, px(s[0], s[1]), tip, (20, 120, 20), 2, cv2.LINE_AA, tipLength=0.35)
        title = f"episode {episode.episode_id}  {episode.scene_id}  d={episode.geodesic_distance or 0:.1f} m"
        if episode.info.get("kind"):
            title += f"  [{episode.info['kind']}]"
        cv2.putText(img, title, (pad, h - 14), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    else:
        cv2.putText(img, layout.name, (pad, h - 14), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return img
