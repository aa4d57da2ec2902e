"""The GTA-style agent: its map-and-graph prompt, the map's refusals, the stand-in's GTA mode, Chain-of-Thought.

Real rendered views of house seed 0 (posed with the ground truth here, in the test: the odometry frame is the
world frame), the real volumetric map and graph, the offline stand-in reading only the prompt."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from talk2escape.bench.map_fusion import place_robot
from talk2escape.config import RunConfig, WorldConfig
from talk2escape.navigation.gta import GtaMemory, build_gta_prompt
from talk2escape.navigation.mllm.ask import reask_prompt
from talk2escape.navigation.mllm.prompt import ImageBlock, TextBlock
from talk2escape.navigation.mllm.schema import AnswerError, NavAnswer, parse_nav_answer
from talk2escape.navigation.object_map import MappedObject
from talk2escape.navigation.offline_agent import OfflineMllm
from talk2escape.navigation.offline_gta import read_map
from talk2escape.navigation.prompts import ASSISTANCE_TITLE, HISTORY_TITLE, VIEWS_TITLE, build_nav_prompt
from talk2escape.perception.prompt_views import view_for_prompt
from talk2escape.robot.capture import capture_views
from talk2escape.sim.robot import SimGo2

SPAWN = (2.575, 4.875, 0.0)  # house 0's living room, facing the hallway door (east)
INSTRUCTION = "Walk out of the living room into the hallway. Go into the bedroom on the right and stop by the bed."


@pytest.fixture(scope="module")
def step():
    cfg = RunConfig(world=WorldConfig(name="house", seed=0))
    robot = SimGo2(cfg)
    try:
        place_robot(robot, *SPAWN)
        views = capture_views(robot, cfg.servo, lambda: robot.ground_truth().matrix())
        labels = robot.renderer.labels  # ground truth for the tests' checks: where each label's geoms are
        GROUND_TRUTH_OBJECTS.clear()
        GROUND_TRUTH_OBJECTS.update({name: [robot.data.geom_xpos[g][:2].copy() for g in range(robot.model.ngeom)
                                            if labels.geom_label_ids[g] == i] for i, name in enumerate(labels.names)})
    finally:
        robot.close()
    memory = GtaMemory()
    memory.observe(views, SPAWN[:2], SPAWN[2], step=0)
    return views, memory


GROUND_TRUTH_OBJECTS: dict[str, list[np.ndarray]] = {}  # label -> its geoms' centres (house 0, filled by `step`)


def _prompt(views, memory, assistance=None, reasoning="none"):
    pviews = [view_for_prompt(v) for v in views]
    marked = memory.marked_views(views, {h: labels for h, _, labels in pviews})
    return build_gta_prompt(INSTRUCTION, ["Walked toward the point u=0.50, v=0.62 in the front view (0), travelled 1.0 m."],
                            assistance, marked, memory.map_text(), memory.map_png(), step=1, reasoning=reasoning)


def test_the_map_offers_reachable_candidates_drawn_on_the_views(step):
    views, memory = step
    cands = memory.graph.candidates()
    assert cands, "a living room with an open doorway has frontiers"
    for c in cands:
        assert memory.map.reachable(SPAWN[:2], c.xy)
    assert memory.markers and {m.candidate for m in memory.markers} <= {c.id for c in cands}
    marked = memory.marked_views(views, {})
    plain = {h: png for h, png, _ in (view_for_prompt(v) for v in views)}
    drawn = [pv for pv in marked if any(m.heading == pv.heading for m in memory.markers)]
    assert drawn and all(pv.png != plain[pv.heading] for pv in drawn)  # the markers are in the image
    text = memory.map_text()
    assert "you are here" in text and "Candidate waypoints" in text
    assert all(f"C{c.id}:" in text for c in cands)


def test_the_map_places_the_objects_it_sees_where_they_are_and_lists_them(step):
    views, memory = step
    mapped = memory.objects.objects
    assert len({o.name for o in mapped}) >= 3, "a furnished living room has several objects in sight"
    for o in mapped:  # each placed within reach of a geom of that label (an object's median surface point)
        truth = GROUND_TRUTH_OBJECTS[o.name]
        assert min(float(np.linalg.norm(o.xy - t)) for t in truth) < 1.2, (o.name, o.xy)
    text = memory.map_text()
    assert "Objects on the map" in text
    reading_names = {o.name for o in read_map(_prompt(views, memory), text).objects}
    assert reading_names and reading_names <= {o.name for o in mapped}


def test_the_prompt_keeps_the_assistance_block_where_the_other_agents_have_it(step):
    views, memory = step
    hint = [("Which way is the bedroom?", "Turn right about 60 degrees, the goal is 6.5 m away.")]
    prompt = _prompt(views, memory, assistance=hint)
    titles = [b.text.split("\n", 1)[0] for b in prompt.blocks if isinstance(b, TextBlock)]
    order = [next(i for i, t in enumerate(titles) if t.startswith(name))
             for name in (HISTORY_TITLE, ASSISTANCE_TITLE, VIEWS_TITLE)]
    assert order == sorted(order)
    assert sum(isinstance(b, ImageBlock) for b in prompt.blocks) == 5  # four views and the map image
    assert "counterfactual" in prompt.system and "Think ahead" in "\n".join(titles)


def test_the_map_refuses_an_unknown_candidate_and_a_wall_and_counts_it(step):
    _, memory = step
    before = memory.rejected
    with pytest.raises(AnswerError, match="no candidate C999"):
        memory.resolve(NavAnswer(reasoning="x", candidate=999))
    wall = (5.15, 1.0)  # the living room's east wall, south of the doorway
    with pytest.raises(AnswerError, match="occupied|unknown"):
        memory.resolve(NavAnswer(reasoning="x", view=0, u=0.5, v=0.6), point_xy=np.array(wall))
    assert memory.rejected == before + 2
    here = np.array(SPAWN[:2]) + [0.1, 0.0]  # the walkable part of the point ends where the robot stands
    with pytest.raises(AnswerError, match="the point in view 0 is blocked on the map"):
        memory.resolve(NavAnswer(reasoning="x", view=0, u=0.5, v=0.6), point_xy=here)
    assert memory.rejected == before + 3
    c = memory.graph.candidates()[0]
    target = memory.resolve(NavAnswer(reasoning="x", candidate=c.id))
    assert np.allclose(target.path[0], SPAWN[:2]) and target.path_m <= 3.0 + 1e-6


def test_after_a_refusal_the_stand_in_takes_another_target(step):
    views, memory = step
    agent = OfflineMllm()
    prompt = _prompt(views, memory)
    first = parse_nav_answer(agent.complete(prompt))
    if first.candidate is None:  # its rules chose a door or landmark in a view: then refuse that point
        error = f"the point in view {first.view} is occupied on the map (a wall or furniture): choose another target"
    else:
        error = f"candidate C{first.candidate} is unreachable on the map (no free path to it): choose another target"
    second = parse_nav_answer(agent.complete(reask_prompt(prompt, json.dumps(first.model_dump()), error)))
    assert not second.stop
    if first.candidate is None:
        assert second.candidate is not None or second.view != first.view  # not the refused view again
    else:
        assert second.candidate != first.candidate


def test_with_no_new_ground_in_sight_the_stand_in_explores_by_the_maps_candidates(step):
    views, memory = step
    agent = OfflineMllm()
    prompt = _prompt(views, memory)
    first = json.loads(agent.complete(prompt))
    mem = agent.mem
    # every open floor in sight leads back to where it has been: a ring of visited places 2 m around it
    mem.visited = [(mem.x + 2.0 * math.cos(a), mem.y + 2.0 * math.sin(a))
                   for a in np.linspace(0.0, 2 * math.pi, 24, endpoint=False)] + [(mem.x, mem.y)]
    error = f"the point in view {first.get('view', 0)} is occupied on the map (a wall or furniture): choose another target"
    again = parse_nav_answer(agent.complete(reask_prompt(prompt, json.dumps(first), error)))
    assert again.candidate in {c.id for c in memory.graph.candidates()}
    assert again.counterfactual and f"C{again.candidate}" in again.counterfactual
    mem.visited = [(mem.x, mem.y)]  # nowhere visited around it: the open floor of a view instead
    fresh = parse_nav_answer(agent.complete(reask_prompt(prompt, json.dumps(first), error)))
    assert fresh.candidate is None and fresh.view is not None and fresh.view != first.get("view", 0)


def test_told_the_way_to_the_goal_object_is_blocked_the_stand_in_stops_and_otherwise_explores(step):
    views, memory = step
    agent = OfflineMllm()
    prompt = _prompt(views, memory)
    first = json.loads(agent.complete(prompt))
    error = "the point in view 0 is blocked on the map (something right in front of you): choose another target"
    agent.mem.goal_approaches = 0
    again = parse_nav_answer(agent.complete(reask_prompt(prompt, json.dumps(first), error)))
    assert not again.stop and (again.candidate is not None or again.view != 0)  # exploring instead
    agent.mem.goal_approaches = 1  # it was walking up to the goal object
    assert parse_nav_answer(agent.complete(reask_prompt(prompt, json.dumps(first), error))).stop


def test_with_the_route_done_the_stand_in_walks_back_to_the_goal_object_its_map_has_placed(step):
    views, memory = step
    memory = copy.deepcopy(memory)
    bed = np.array([SPAWN[0] + 3.0, SPAWN[1]])  # seen earlier, out of sight now (no bed in the living room)
    memory.objects.objects.append(MappedObject("bed", bed, 1, 0))
    prompt = _prompt(views, memory)
    assert "- bed at (5.6, 4.9): 3.0 m ahead" in memory.map_text()
    agent = OfflineMllm()
    agent.complete(prompt)
    agent.mem.phase = len(agent.mem.plan) - 1  # the route's sentences done: the bed is what is left
    answer = json.loads(agent.complete(prompt))
    assert answer["reasoning"].startswith("My map has the bed 3.0 m ahead") and not answer.get("stop")
    agent.mem.rejected.append(tuple(bed))  # a look-alike room I turned away from: not that bed
    assert not json.loads(agent.complete(prompt))["reasoning"].startswith("My map has the bed")


def test_chain_of_thought_prompts_and_answers_parse(step):
    views, memory = step
    pviews = [view_for_prompt(v) for v in views]
    for prompt in (build_nav_prompt("navgpt", INSTRUCTION, [], None, pviews, reasoning="cot"),
                   _prompt(views, memory, reasoning="cot")):
        assert "Think step by step" in prompt.system
        raw = OfflineMllm().complete(prompt)
        assert raw.lstrip().startswith("1. Done so far")  # thoughts first, in plain text
        answer = parse_nav_answer(raw)
        assert answer.stop or answer.candidate is not None or answer.view is not None
    plain = OfflineMllm().complete(build_nav_prompt("navgpt", INSTRUCTION, [], None, pviews))
    assert plain.lstrip().startswith("{")


def test_a_candidate_answer_parses_from_text_and_describes_itself():
    a = parse_nav_answer('Thoughts first.\n{"reasoning": "r", "counterfactual": ["C3: hallway"], "candidate": "C3"}')
    assert a.candidate == 3 and "C3" in a.counterfactual and a.summary() == "candidate C3"
    with pytest.raises(AnswerError, match="candidate"):
        parse_nav_answer('{"reasoning": "r", "candidate": -2}')
    assert math.isfinite(NavAnswer(reasoning="r", candidate=0).candidate)


def test_a_gta_episode_walks_by_its_map(tmp_path):
    from talk2escape.mission.episode import EpisodeRunner
    from talk2escape.navigation.episodes import find_episode, load_default_episodes

    cfg = RunConfig().with_overrides({"navigation.agent": "gta", "navigation.max_steps": 3, "dialogue.trigger": "none"})
    result = EpisodeRunner(cfg, find_episode(load_default_episodes(), 2), tmp_path).run()
    records = [json.loads(line) for line in (tmp_path / "transcript.jsonl").read_text().splitlines()]
    steps = [r for r in records if "waypoint" in r]
    assert steps and not result.metrics["fell"]
    first = steps[0]["prompt"]["blocks"]
    assert any(b.get("type") == "text" and b["text"].startswith("## Map") for b in first)
    walked = [r["waypoint"] for r in steps if r["waypoint"]]
    assert walked and all("map" in w and w["travelled_m"] >= 0.0 for w in walked)
    assert sum(w["travelled_m"] for w in walked) > 1.0  # it walked, on the map's paths


def test_with_the_hinted_way_shut_the_stand_in_takes_the_candidate_of_the_shortest_detour():
    """Walk to a candidate plus the straight line from it to the guide's goal, the least of it; a candidate where I
    have already stood counts a little more, so that a detour is not walked back and forth."""
    from talk2escape.navigation.offline_gta import Candidate, MapReading
    from talk2escape.navigation.offline_reading import Memory

    agent = OfflineMllm()
    ahead = Candidate(1, 2.0, "ahead", 0.0, 2.0, 0.5, 0)
    left = Candidate(2, 3.0, "left", 90.0, 3.5, 0.5, 90)
    agent._map = MapReading((ahead, left), (), False, frozenset(), False)
    mem = Memory()  # at the origin, facing +x; the goal 6 m to the left, behind a wall
    pick = agent._map_detour(mem, (0.0, 6.0), "The guide says the goal is left")
    assert pick["candidate"] == 2 and "C2" in pick["counterfactual"]  # 3.5 + 3.0 against 2.0 + 6.3
    mem.visited = [(0.0, 3.0), (0.0, 0.0)]  # I stood where C2 is, and came back
    agent._map = MapReading((ahead, Candidate(2, 3.0, "left", 90.0, 4.5, 0.5, 90)), (), False, frozenset(), False)
    assert agent._map_detour(mem, (0.0, 6.0), "x")["candidate"] == 1  # 4.5 + 3.0 + 1.5 against 8.3
    agent._map = MapReading((ahead, left), (), False, frozenset({1, 2}), False)
    assert agent._map_detour(mem, (0.0, 6.0), "x") is None  # both refused: the doors I remember decide


def test_a_candidate_the_robot_was_stopped_short_of_is_not_chosen_again():
    from talk2escape.navigation.offline_gta import Candidate, MapReading, failed_candidates, without_candidates

    history = ["Walked toward candidate C22, travelled 2.6 m, turned 165 degrees left. Stopped: obstacle ahead.",
               "Walked toward candidate C22, travelled 0.0 m, turned 15 degrees left. Stopped: obstacle ahead.",
               "Walked toward candidate C16, its marker at u=0.26, v=0.57 in the left view (90), travelled 0.2 m, "
               "turned 5 degrees left. Reached it.",
               "Walked toward candidate C5, travelled 0.3 m, turned 2 degrees left. Stopped: obstacle ahead."]
    assert failed_candidates(history) == {22, 5}  # C16 was reached, C22's first walk got somewhere
    reading = MapReading((Candidate(22, 4.1, "left", 80.0, 4.1, 0.3, None),), (), False, frozenset({7}), False)
    assert without_candidates(reading, failed_candidates(history)).refused_candidates == {7, 22, 5}


def test_a_goal_named_object_away_from_the_named_rooms_furniture_is_a_look_alike():
    """The stand-in keeps what the map's lists have shown it: a lamp far from the sofa the instruction names its
    room by is not the lamp the instruction ends at, and the lamp beside that sofa is where to go."""
    from talk2escape.navigation.offline_gta import (ListedObject, MapReading, remember_objects, room_elsewhere,
                                                    room_marks)
    from talk2escape.navigation.offline_reading import parse_plan

    plan = parse_plan("Walk out of the bedroom, passing the pink bed on your right. Turn left into the hallway and "
                      "walk down it. Go straight into the living room with the teal sofa. Stop in front of the "
                      "silver lamp.")
    marks = room_marks(plan, "living room")
    assert marks == ("sofa",)

    def listed(*objects):
        return MapReading((), (), False, frozenset(), False,
                          objects=tuple(ListedObject(n, (x, y), 1.0, "ahead", 0.0, 0) for n, x, y in objects))

    mapped = []
    remember_objects(mapped, listed(("lamp", -3.9, -0.1), ("tv", -4.6, -0.4), ("sofa", -9.5, 0.6)))
    remember_objects(mapped, listed(("sofa", -9.4, 0.5), ("lamp", -9.0, 2.0)))  # the same sofa, and a lamp by it
    assert sum(m[0] == "sofa" for m in mapped) == 1 and len(mapped) == 4
    # at the hallway lamp beside a tv, the named room's sofa 5.6 m away: a look-alike; the lamp by the sofa instead
    assert room_elsewhere(mapped, (-3.5, 0.4), "lamp", marks) == (-9.0, 2.0)
    assert room_elsewhere(mapped, (-9.0, 1.6), "lamp", marks) is None  # by the sofa: the room
    # every living-room mark counted (a tv stands in bedrooms too), the hallway lamp would pass
    assert room_elsewhere(mapped, (-3.5, 0.4), "lamp", ("sofa", "tv")) is None
    assert room_elsewhere([["lamp", 0.0, 0.0]], (0.0, 0.0), "lamp", marks) is None  # no mark seen: no judgement


def test_a_goal_across_the_hallway_is_sought_by_the_maps_frontiers_not_by_pacing_the_hallway():
    """Without a map the stand-in walks on down the hallway to find a door on the goal's side; with the goal
    right across from it that walk is a metre each way, back and forth. With a GTA map it leaves the way to the
    map's frontiers instead."""
    from talk2escape.navigation.offline_gta import MapReading
    from talk2escape.navigation.offline_reading import Memory, Seen

    floor = [Seen("floor", 0.5, 0.75, 0.0, 1.0, 40.0), Seen("wall", 0.5, 0.3, 0.0, 1.0, 30.0)]
    views = {h: list(floor) for h in (0, 90, 180, 270)}
    goal = (0.5, -4.0)  # half a metre along the hallway, four metres to its right
    mem = Memory(hall_axis=0.0)
    agent = OfflineMllm()
    gd, gb = agent._to_local(mem, goal)
    walk = agent._along_the_hallway(mem, views, [], gd, gb, "My map has the fridge")
    assert walk is not None and walk["view"] == 0  # on down the hallway
    agent._map = MapReading((), (), False, frozenset(), False)
    assert agent._along_the_hallway(mem, views, [], gd, gb, "My map has the fridge") is None
    gd, gb = agent._to_local(mem, (4.0, -4.0))  # farther down the hallway: walking on is still the way
    assert agent._along_the_hallway(mem, views, [], gd, gb, "x") is not None


def test_a_refused_point_beyond_a_door_is_walked_by_the_maps_opening_that_way():
    """The map refuses the point beyond the door I head for (a jamb right in front of me): the candidate opening
    in that door's direction takes its place; with none that way, nothing (the stand-in explores instead)."""
    from talk2escape.navigation.offline_gta import Candidate, MapReading
    from talk2escape.navigation.offline_reading import Memory

    agent = OfflineMllm()
    through = Candidate(4, 2.4, "left", 100.0, 2.9, 0.6, 90)
    behind = Candidate(7, 3.0, "behind", 175.0, 3.2, 0.8, 180)
    agent._map = MapReading((behind, through), (), False, frozenset(), True, "blocked", 90)
    mem = Memory(last_answer={"reasoning": "Heading through the door.", "view": 90, "u": 0.3, "v": 0.62, "_door": 90})
    pick = agent._door_by_map(mem)
    assert pick["candidate"] == 4 and pick["_door"] == 90
    agent._map = MapReading((behind,), (), False, frozenset(), True, "blocked", 90)
    assert agent._door_by_map(mem) is None
    mem = Memory(last_answer={"reasoning": "Walking into the open floor.", "view": 90, "u": 0.3, "v": 0.62})
    agent._map = MapReading((behind, through), (), False, frozenset(), True, "blocked", 90)
    assert agent._door_by_map(mem) is None  # not a door: explore as before


def test_the_walked_path_goes_through_a_doorways_middle_not_past_its_jamb():
    from talk2escape.navigation.geodesic import GeodesicMap, OccupancyGrid, inflate

    res = 0.05
    occupied = np.zeros((80, 80), bool)  # 4 m x 4 m, a wall along y = 2 m with a 0.95 m door at x in [2.0, 2.95]
    occupied[40:42, :] = True
    occupied[40:42, 40:59] = False
    grid = inflate(OccupancyGrid(occupied, (0.0, 0.0), res), 0.25)  # the map's robot radius
    memory = GtaMemory()
    memory._geodesic = GeodesicMap(grid)
    start, goal = np.array([1.3, 1.4]), np.array([3.2, 2.8])  # from the left below to the right above the door
    tight = memory._geodesic.path(start, goal)
    walked = memory._path(start, goal)

    walls = OccupancyGrid(occupied, (0.0, 0.0), res).cell_to_world(np.argwhere(occupied))

    def clearance(path):  # the least distance from the polyline to a wall cell's centre
        pts = np.concatenate([np.linspace(a, b, 200) for a, b in zip(path[:-1], path[1:])])
        return float(np.min(np.linalg.norm(pts[:, None, :] - walls[None, :, :], axis=2)))

    assert clearance(tight) < 0.3  # the shortest path passes the jambs at the robot radius
    assert clearance(walked) > 0.33  # the walked one keeps the extra room
    assert np.allclose(walked[0], start) and np.allclose(walked[-1], goal)
    assert len(GtaMemory()._path(start, goal)) == 2  # no map: straight
