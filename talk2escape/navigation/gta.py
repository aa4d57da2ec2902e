"""The GTA-style agent's spatial memory and prompt: a volumetric map, a topological graph on it, and views
with the graph's candidate waypoints drawn as numbered markers.

What the agent builds each step, from the four depth views and the *estimated* poses only:

1. ``observe``: the views fused into the TSDF map (:class:`~talk2escape.perception.volumetric_map.VolumetricMap`),
   the robot's place added to the graph (a revisit within 0.8 m raises the node's visit count, coming back
   after leaving is a loop), the graph's candidates refreshed from the map's reachable frontiers, and the
   recognised objects placed on the map (:class:`~talk2escape.navigation.object_map.ObjectMap`).
2. ``marked_views``: every candidate in sight drawn on the views as a numbered marker (visual prompting), the
   pixel where the candidate's floor point projects, hidden markers (behind a wall in the depth image) left out.
3. ``map_text`` / ``map_png``: the graph as text (visited places with visit counts, candidates with distance,
   walking distance and bearing, which view shows them; the objects seen, nearest first) and as a top-down image
   of the map with the graph.
4. ``resolve``: the answer's target (a candidate id, or a point picked in a view) checked against the map;
   a target the map says is occupied, unseen or unreachable is refused with the reason, which the loop
   quotes back to the model when it asks again (the physically validated action).

The prompt (:func:`build_gta_prompt`) puts the map block after the instruction and the Navigation
Assistance block between the history and the views, where the other agents have it, so the dialogue
plugs in unchanged; it asks for a counterfactual line per promising candidate before the choice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import cv2
import numpy as np

from talk2escape.navigation.geodesic import GeodesicMap, OccupancyGrid, inflate, path_length
from talk2escape.navigation.mllm.prompt import ImageBlock, Prompt, TextBlock
from talk2escape.navigation.mllm.schema import EXAMPLE_STOP, VIEW_NAMES, AnswerError, NavAnswer
from talk2escape.navigation.object_map import ObjectMap, ObjectMapConfig
from talk2escape.navigation.prompts import (
    ANSWER_TITLE, INSTRUCTION_TITLE, VIEWS_TITLE, Assistance, PromptView, format_assistance, format_history,
    format_labels, view_caption,
)
from talk2escape.navigation.topo_graph import TopoGraphConfig, TopologicalGraph
from talk2escape.navigation.waypoints import FreeSpace, WaypointParams, waypoint_from_answer
from talk2escape.perception.prompt_views import encode_png, grid_view_png
from talk2escape.perception.volumetric_map import VolumetricMap, VolumetricMapConfig

GTA_MAP_TITLE = "## Map"
CANDIDATES_TITLE = "Candidate waypoints"
COUNTERFACTUAL_TITLE = "## Think ahead"

EXAMPLE_CANDIDATE = ('{"reasoning": "The instruction says to leave the bedroom; C3 is the doorway ahead.", '
                     '"counterfactual": "C3: I will be in the hallway, the kitchen door on my left. C5: back '
                     'into the corner of the bedroom I came from.", "candidate": 3}')
EXAMPLE_POINT = ('{"reasoning": "The sofa the instruction names is in the front view; I walk to the floor in front '
                 'of it.", "counterfactual": "At the sofa I will be where the instruction ends.", "view": 0, '
                 '"u": 0.52, "v": 0.83}')

GTA_ANSWER_FORMAT = f"""Answer with ONE JSON object and nothing else, in one of these forms:
{EXAMPLE_CANDIDATE}
{EXAMPLE_POINT}
{EXAMPLE_STOP}
Fields:
- "reasoning": one or two sentences on what you see and why you choose this target.
- "counterfactual": for the two or three most promising candidates, what you expect to see and where you will
  be if you take each (one short sentence each).
- "candidate": the number of a candidate waypoint (the numbered markers on the views and the map) to walk to,
  or of a place you visited (P3 -> 3) to go back there; or instead "view", "u", "v": a floor point in one view
  (u, v in [0, 1] read off the grid), for a target that has no marker, such as the floor in front of a landmark.
- "stop": true only when you have arrived where the instruction ends.
A target the map shows as a wall, unexplored or unreachable is refused and you are asked again."""

GTA_SYSTEM_RULES = f"""You are the navigation brain of a Unitree Go2 quadruped robot indoors. You follow a natural-language
instruction step by step. At each step a camera on the robot's back turns to four headings and you get four
images: view 0 front (the robot's heading), view 90 left, view 180 back, view 270 right. Each image has a
coordinate grid (u from 0.0 at the left edge to 1.0 at the right, v from 0.0 at the top to 1.0 at the bottom)
and the names of the objects a recognition system sees in it.
You also keep a map built from your depth camera: the places you have visited (with how often), candidate
waypoints at the edges of what you have seen, which the map says you can walk to, and where the objects you have
seen are (also those out of sight now). Candidates are drawn on the
views as numbered circles and on the top-down map image (north up: +y of the map is up, the robot is red,
visited places green or orange when visited more than once, candidates blue).
Rules:
- Follow the instruction in order; use the history and the map to know which parts are already done.
- A place you have visited several times means you are going round in circles: choose somewhere new.
- If Navigation Assistance is given, trust the most recent hint over your own guesses.
- Stop only when you are at the place where the instruction ends.
{GTA_ANSWER_FORMAT}"""


@dataclass(frozen=True)
class GtaConfig:
    """The GTA-style agent's map, graph and markers."""

    volume: VolumetricMapConfig = field(default_factory=VolumetricMapConfig)
    graph: TopoGraphConfig = field(default_factory=TopoGraphConfig)
    objects: ObjectMapConfig = field(default_factory=ObjectMapConfig)
    marker_radius_px: int = 13  # on the camera image, before the grid is drawn
    hidden_margin_m: float = 0.4  # a marker this much behind the depth image's surface is hidden by it
    map_pixels_per_m: float = 28.0
    max_step_m: float = 3.0  # of walking path per step (the loop's navigation.max_step_m)
    # a point whose walkable part ends closer than this is blocked right in front: a step spent standing still
    min_walk_m: float = 0.3
    # m more than the map's robot radius that the walked path keeps from walls where there is room: the shortest
    # path hugs a doorway's jamb at the radius, which a long body turning through the door (and a pose estimate
    # some centimetres off) catches, and the robot stands stuck against the jamb
    path_clearance_m: float = 0.1


@dataclass(frozen=True)
class Marker:
    candidate: int
    heading: int
    u: float
    v: float
    distance_m: float


@dataclass(frozen=True)
class Target:
    """Where the answer sends the robot: the odometry-frame goal and the path to it over the map."""

    xy: np.ndarray
    path: np.ndarray  # (N, 2) from the robot, corner points
    candidate: int | None
    path_m: float


class GtaMemory:
    """The GTA-style agent's map and graph for one episode (set up once, updated every step)."""

    def __init__(self, cfg: GtaConfig = GtaConfig()):
        self.cfg = cfg
        self.map = VolumetricMap(cfg.volume)
        self.graph = TopologicalGraph(cfg.graph)
        self.objects = ObjectMap(cfg.objects)
        self.markers: list[Marker] = []
        self.rejected = 0  # answers refused by the map (counted over the episode)
        self._heading = 0.0
        self._robot_xy = np.zeros(2)
        self._geodesic: GeodesicMap | None = None
        self._roomy: GeodesicMap | bool | None = None  # the same map with path_clearance_m more room (built when asked)

    # ---- 1. observe ----------------------------------------------------------------------------
    def observe(self, views, robot_xy: Sequence[float], heading_rad: float, step: int) -> None:
        self.map.integrate(views)
        self._robot_xy = np.asarray(robot_xy, float)[:2].copy()
        self._heading = float(heading_rad)
        self.graph.step = step
        self.graph.add_visit(self._robot_xy)
        self.graph.update_candidates(self.map.frontiers(), self.map)
        trav = self.map.traversable()
        self._geodesic = GeodesicMap(OccupancyGrid(~trav, self.map.origin, self.map.cell_size)) if trav.any() else None
        self._roomy = None
        self.markers = self._project_markers(views)
        self.objects.observe(views, step)

    def _project_markers(self, views) -> list[Marker]:
        out = []
        for c in self.graph.candidates():
            best = None
            for view in views:
                p = np.linalg.inv(view.pose_odom) @ np.array([c.xy[0], c.xy[1], self.cfg.volume.floor_z, 1.0])
                if p[2] < 0.3:
                    continue
                K = view.frame.intrinsics
                px, py = K.fx * p[0] / p[2] + K.cx, K.fy * p[1] / p[2] + K.cy
                h, w = view.depth.shape
                if not (0 <= px < w and 0 <= py < h):
                    continue
                d = float(view.depth[int(py), int(px)])
                if 0.0 < d < p[2] - self.cfg.hidden_margin_m:
                    continue  # a surface in front of it: hidden in this view
                centred = abs(px / w - 0.5)
                if best is None or centred < best[0]:
                    best = (centred, Marker(c.id, int(view.heading_deg), float(px / w), float(py / h),
                                            float(np.linalg.norm(c.xy - self._robot_xy))))
            if best is not None:
                out.append(best[1])
        return out

    # ---- 2. the views with markers ----------------------------------------------------------------
    def marked_views(self, views, labels: dict[int, Sequence[str]], scale: int | None = None) -> list[PromptView]:
        out = []
        r = self.cfg.marker_radius_px
        for view in views:
            rgb = np.ascontiguousarray(view.rgb[..., :3]).copy()
            h, w = rgb.shape[:2]
            mine = [m for m in self.markers if m.heading == int(view.heading_deg)]
            for m in mine:
                c = (int(m.u * w), int(m.v * h))
                cv2.circle(rgb, c, r, (30, 110, 230), -1, cv2.LINE_AA)
                cv2.circle(rgb, c, r, (255, 255, 255), 2, cv2.LINE_AA)
                text = str(m.candidate)
                (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
                cv2.putText(rgb, text, (c[0] - tw // 2, c[1] + th // 2), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                            (255, 255, 255), 1, cv2.LINE_AA)
            texts = list(labels.get(int(view.heading_deg), ()))
            texts += [f"candidate C{m.candidate} ({m.u:.2f}, {m.v:.2f}) at {m.distance_m:.1f} m" for m in mine]
            out.append(PromptView(int(view.heading_deg), grid_view_png(rgb, scale=scale), tuple(texts)))
        return out

    # ---- 3. the map as text and image ------------------------------------------------------------
    def map_text(self) -> str:
        data = self.graph.as_prompt_data(self.map, self._heading)
        nodes = data["nodes"]
        by_id = {n["id"]: n for n in nodes}
        lines = [GTA_MAP_TITLE, "Your map (x, y in metres in a fixed frame; x forward at the start, y to its left).",
                 "Places visited:"]
        for n in (n for n in nodes if n["kind"] == "visited"):
            extra = [f"visited {n['visits']} times"] if n["visits"] > 1 else []
            if n["current"]:
                extra.append("you are here")
            lines.append(f"- P{n['id']}: ({n['xy'][0]:.1f}, {n['xy'][1]:.1f})" + (f" ({', '.join(extra)})" if extra else ""))
        if data["loop"]:
            lines.append("Loop: you have come back to a place you had left.")
        lines.append(f"Your current heading: {math.degrees(self._heading):.0f} degrees (0 = +x, 90 = +y).")
        cands = [n for n in nodes if n["kind"] == "candidate"]
        seen = {m.candidate: m for m in self.markers}
        if not cands:
            lines.append(f"{CANDIDATES_TITLE}: none (everything reachable has been seen).")
        else:
            lines.append(f"{CANDIDATES_TITLE} (unexplored openings you can reach):")
            for n in sorted(cands, key=lambda n: n.get("distance_m", 0.0)):
                side = _side(n.get("relative_bearing_deg", 0.0))
                path = n.get("path_m")
                where = seen.get(n["id"])
                shown = f", marked in view {where.heading} ({VIEW_NAMES[where.heading]})" if where else ""
                walk = f", {path:.1f} m walking" if path is not None else ""
                lines.append(f"- C{n['id']}: {n['distance_m']:.1f} m {side} "
                             f"(bearing {n.get('relative_bearing_deg', 0.0):+.0f} degrees){walk}, "
                             f"opening {n.get('frontier_cells', 0) * self.map.cell_size ** 2:.1f} m2{shown}")
        if data["edges"]:
            lines.append("Connections: " + ", ".join(
                f"{_nid(by_id, a)}-{_nid(by_id, b)}" for a, b in data["edges"] if a in by_id and b in by_id))
        lines += self.objects.prompt_lines(self._robot_xy, self._heading, _side)
        return "\n".join(lines)

    def map_png(self) -> bytes:
        image = self.map.top_down_image(pixels_per_m=self.cfg.map_pixels_per_m)
        self.graph.draw(image, self.map)
        return encode_png(image.rgb)

    # ---- 4. the validated target -------------------------------------------------------------------
    def resolve(self, answer: NavAnswer, point_xy: np.ndarray | None = None) -> Target:
        """The answer's target: its candidate, or ``point_xy`` (the floor point its view/u/v picked, in the
        odometry frame). Raises :class:`AnswerError` (quoted to the model) when the map refuses it."""
        start = self._robot_xy
        if answer.candidate is not None:
            node = self.graph.nodes.get(int(answer.candidate))
            if node is None:
                known = ", ".join(f"C{c.id}" for c in self.graph.candidates()) or "none"
                self.rejected += 1
                raise AnswerError(f"field \"candidate\" = {answer.candidate}: there is no candidate "
                                  f"C{answer.candidate} (candidates now: {known})")
            # a visited place is a target too: going back the way it came
            goal, label = node.xy.copy(), (f"candidate C{node.id}" if node.kind == "candidate" else f"place P{node.id}")
        else:
            goal, label = np.asarray(point_xy, float)[:2], f"the point in view {answer.view}"
        check = self.map.check_waypoint(start, goal)
        if not check.ok:
            self.rejected += 1
            raise AnswerError(f"{label} is {check.reason} on the map ({_why(check.reason)}): choose another target")
        path = self._path(start, goal)
        walk = path_length(path)
        if answer.candidate is None and walk < self.cfg.min_walk_m:
            self.rejected += 1
            raise AnswerError(f"{label} is blocked on the map ({_why('blocked')}): choose another target, or stop "
                              "if you are where the instruction ends")
        return Target(goal, path, answer.candidate, walk)

    def check_answer(self, views, answer: NavAnswer, params: WaypointParams) -> Target:
        """:meth:`resolve` for an answer as it comes: a point in a view first becomes its floor waypoint."""
        point = None
        if answer.candidate is None:
            point = waypoint_from_answer(views, answer.view, answer.u, answer.v, self._robot_xy, params,
                                         FreeSpace(views, self._robot_xy, params)).xy
        return self.resolve(answer, point)

    def _path(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
        path = self._geodesic.path(start, goal) if self._geodesic is not None else np.zeros((0, 2))
        roomy = self._roomy_path(start, goal, path)
        path = roomy if roomy is not None else path
        if len(path) < 2:
            path = np.stack([start, goal])
        path[0], path[-1] = start, goal
        return _truncate(path, self.cfg.max_step_m)

    def _roomy_path(self, start: np.ndarray, goal: np.ndarray, tight: np.ndarray) -> np.ndarray | None:
        """The shortest path that keeps ``path_clearance_m`` more from walls (through a doorway's middle), where
        the map has that room near both ends and it is not much longer than ``tight``; else None."""
        clearance = self.cfg.path_clearance_m
        if self._geodesic is None or clearance <= 0 or len(tight) < 2:
            return None
        if self._roomy is None:
            roomy = inflate(self._geodesic.grid, clearance)
            self._roomy = GeodesicMap(roomy) if roomy.free.any() else False
        if self._roomy is False:
            return None
        path = self._roomy.path(start, goal)  # its ends: start and goal snapped to the roomy map
        near = clearance + 2 * self._roomy.grid.resolution
        if (len(path) < 2 or np.linalg.norm(path[0] - start) > near or np.linalg.norm(path[-1] - goal) > near
                or path_length(path) > 1.2 * path_length(tight) + 0.3):
            return None
        return path

    def record(self) -> dict:
        """What the step's map and graph looked like, for the transcript."""
        return {"candidates": len(self.graph.candidates()), "visited": len(self.graph.visited()),
                "loop": self.graph.loop_detected, "markers": len(self.markers), "rejected": self.rejected,
                "map_revision": self.map.revision}


def _side(rel_deg: float) -> str:
    a = abs(rel_deg)
    if a <= 30:
        return "ahead"
    if a >= 150:
        return "behind"
    return ("ahead-left" if a < 70 else "left" if a < 110 else "behind-left") if rel_deg > 0 else \
        ("ahead-right" if a < 70 else "right" if a < 110 else "behind-right")


def _nid(by_id: dict, i: int) -> str:
    return ("P" if by_id[i]["kind"] == "visited" else "C") + str(i)


def _why(reason: str) -> str:
    return {"occupied": "a wall or furniture", "unknown": "not seen yet", "unreachable": "no free path to it",
            "blocked": "something right in front of you: the walk would end where it starts"}.get(
        reason, reason)


def _truncate(path: np.ndarray, max_m: float) -> np.ndarray:
    """The first ``max_m`` metres of a polyline."""
    out = [path[0]]
    left = max_m
    for a, b in zip(path[:-1], path[1:]):
        seg = float(np.linalg.norm(b - a))
        if seg >= left:
            out.append(a + (b - a) * (left / max(seg, 1e-9)))
            return np.array(out)
        out.append(b)
        left -= seg
    return np.array(out)


def build_gta_prompt(instruction: str, history: Sequence[str], assistance: Assistance, views: Sequence[PromptView],
                     map_text: str, map_png: bytes | None, step: int | None = None,
                     reasoning: str = "none") -> Prompt:
    """The GTA-style prompt: instruction, map (text and image), history, [assistance], marked views, the
    counterfactual request and the answer form."""
    from talk2escape.navigation.prompts import COT_REQUEST, COT_RULE

    if not instruction or not instruction.strip():
        raise ValueError("the instruction is empty")
    pviews = sorted(views, key=lambda v: v.heading)
    blocks: list[TextBlock | ImageBlock] = [TextBlock(f"{INSTRUCTION_TITLE}\n{instruction.strip()}"),
                                           TextBlock(map_text)]
    if map_png is not None:
        blocks.append(ImageBlock(map_png, caption="[image: top-down map with the graph]"))
    blocks.append(TextBlock(format_history(history)))
    block = format_assistance(assistance)
    if block:
        blocks.append(TextBlock(block))
    intro = VIEWS_TITLE if step is None else f"{VIEWS_TITLE} (step {step})"
    blocks.append(TextBlock(f"{intro}\nThe four views around you now, each followed by its image; numbered circles "
                            "are candidate waypoints."))
    for v in pviews:
        blocks.append(TextBlock(f"{view_caption(v.heading)} {format_labels(v.labels)}"))
        blocks.append(ImageBlock(v.png, caption=f"[image: view {v.heading}, {VIEW_NAMES[v.heading]}]"))
    blocks.append(TextBlock(f"{COUNTERFACTUAL_TITLE}\nBefore choosing, imagine taking each of the most promising "
                            "candidates: what will you see there, and where will you be with respect to the "
                            "instruction? Write it in \"counterfactual\"."))
    tail = f"{ANSWER_TITLE}\nChoose a candidate, a point in a view, or stop."
    tail += f" {COT_REQUEST}" if reasoning == "cot" else " Answer with one JSON object only, as described in the rules."
    blocks.append(TextBlock(tail))
    system = GTA_SYSTEM_RULES + (f"\n{COT_RULE}" if reasoning == "cot" else "")
    return Prompt(system=system, blocks=tuple(blocks))
