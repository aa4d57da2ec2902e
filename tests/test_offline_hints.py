"""How the offline stand-in uses the guide's hints, from scripted prompts: the stand-in sees only
its prompt (instruction, history, Navigation Assistance, the views' recognised objects, the map for MapGPT)."""

from __future__ import annotations

import json
import math

import pytest

from talk2escape.navigation.assistance import DialogueHistory
from talk2escape.navigation.offline_agent import OfflineMllm, u_angle
from talk2escape.navigation.prompts import PromptView, build_nav_prompt, describe_action, format_topological_map
from talk2escape.navigation.mllm.schema import NavAnswer

PNG = b"\x89PNG\r\n\x1a\n"  # the stand-in reads the labels, not the pixels


def label(name, u, v, u_lo, u_hi, percent):
    return f"{name} (around u={u:.2f}, v={v:.2f}; u {u_lo:.2f}-{u_hi:.2f}; {percent:.0f}% of the view)"


def open_view(heading, *extra):
    """A view onto open floor (a long room or hallway), with whatever else is given."""
    return PromptView(heading, PNG, (label("wall", 0.5, 0.3, 0.0, 1.0, 35), label("floor", 0.5, 0.72, 0.0, 1.0, 40),
                                     *extra))


def wall_view(heading, *extra):
    """A wall close in front: floor only at the bottom of the image."""
    return PromptView(heading, PNG, (label("wall", 0.5, 0.4, 0.0, 1.0, 68), label("floor", 0.5, 0.9, 0.0, 1.0, 20),
                                     *extra))


def ask(agent, mllm, instruction, history, dialogue, views, step, map_text=None):
    block = dialogue.format_block(current_step=step) if dialogue.exchanges else None
    prompt = build_nav_prompt(agent, instruction, history, block, views, map_text=map_text, step=step)
    return json.loads(mllm.complete(prompt))


def direction_deg(answer) -> float:
    """The chosen point's direction (deg, left positive) relative to the robot's heading."""
    return math.degrees(math.radians(answer["view"]) + u_angle(answer["u"]))


def _wrap_deg(a):
    return (a + 180.0) % 360.0 - 180.0


HINT_THROUGH_WALL = "The goal is on your left, turn left about 60°. Distance to goal: 6.5 m."
INSTRUCTION = "Walk out of the room. Walk to the gray sofa and stop."


@pytest.mark.parametrize("agent", ["navgpt", "mapgpt"])
@pytest.mark.parametrize("door_view, door", [
    (0, (0.15, 0.08, 0.22)),  # ahead-left, a little less than 2 m to the side of the straight line
    (90, (0.17, 0.10, 0.24)),  # further round to the left, farther from the line than the wall is
])
def test_a_straight_line_hint_through_a_wall_heads_for_the_door(agent, door_view, door):
    u, lo, hi = door
    door_label = label("door", u, 0.45, lo, hi, 3)
    views = [wall_view(0), wall_view(90), open_view(180), wall_view(270)]
    views[door_view // 90] = PromptView(door_view, PNG, tuple(views[door_view // 90].labels) + (door_label,))
    dialogue = DialogueHistory()
    dialogue.record(step=0, trigger="deviation", reason="moving away", question="Where now?", hint=HINT_THROUGH_WALL)
    map_text = format_topological_map([(0, 0.0, 0.0)], (), 0, None, 0.0) if agent == "mapgpt" else None
    answer = ask(agent, OfflineMllm(), INSTRUCTION, [], dialogue, views, 0, map_text)
    assert not answer.get("stop")
    # the next point is through the door frame, not the wall the straight line to the goal runs into
    assert answer["view"] == door_view and lo <= answer["u"] <= hi, answer
    wall_direction = 60.0
    assert abs(_wrap_deg(direction_deg(answer) - wall_direction)) > 20.0


def test_with_the_way_open_the_hint_is_followed_straight():
    views = [open_view(0), open_view(90), open_view(180), open_view(270)]
    dialogue = DialogueHistory()
    dialogue.record(step=0, trigger="deviation", reason="moving away", question="Where now?", hint=HINT_THROUGH_WALL)
    answer = ask("navgpt", OfflineMllm(), INSTRUCTION, [], dialogue, views, 0)
    assert abs(_wrap_deg(direction_deg(answer) - 60.0)) < 5.0


@pytest.mark.parametrize("agent", ["navgpt", "mapgpt"])
def test_very_close_twice_with_the_goal_object_ahead_stops(agent):
    instruction = "Walk down the hallway. Stop in front of the gray wardrobe."
    sofa_ahead = label("wardrobe", 0.55, 0.4, 0.45, 0.65, 3)  # small: not yet "right in front"
    views = [open_view(0, sofa_ahead), open_view(90), open_view(180), open_view(270)]
    mllm, dialogue, history = OfflineMllm(), DialogueHistory(), []
    answers = []
    for step in range(2):
        dialogue.record(step=step, trigger="deviation", reason="moving away", question="Am I there?",
                        hint="You are very close to the goal.")
        map_text = format_topological_map([(0, 0.0, 0.0)], (), 0, None, 0.0) if agent == "mapgpt" else None
        answers.append(ask(agent, mllm, instruction, history, dialogue, views, step, map_text))
        if answers[-1].get("stop"):
            break
        history.append(describe_action(NavAnswer(**answers[-1]), 0.3, "Reached it."))
    assert answers[-1].get("stop") is True
    # and behind me, heard twice: one step to face it, then stop (never a loop of approaches)
    behind = [open_view(0), open_view(90), open_view(180, sofa_ahead), open_view(270)]
    mllm, dialogue, history, answers = OfflineMllm(), DialogueHistory(), [], []
    for step in range(4):
        dialogue.record(step=step, trigger="deviation", reason="moving away", question="Am I there?",
                        hint="You are very close to the goal.")
        answers.append(ask(agent, mllm, instruction, history, dialogue, behind, step))
        if answers[-1].get("stop"):
            break
        history.append(describe_action(NavAnswer(**answers[-1]), 0.3, "Reached it."))
    assert len(answers) == 2 and answers[-1].get("stop") is True


@pytest.mark.parametrize("end_turn_deg", [0.0, 70.0, -50.0])
def test_navgpt_still_acts_on_a_hint_three_steps_later(end_turn_deg):
    """The hint puts the goal back-left, 8 m away; the robot then walks as the stand-in chooses, each step a
    little short of the point (as on a real floor). At steps k+1..k+3 the stand-in heads for the goal as its
    own dead reckoning from the history places it -- not the hint's stale 135 degrees again, and not the door
    on its right that the instruction's first sentence would take -- with nothing else in the views to go by.
    With ``end_turn_deg`` the robot ends each step facing that much off the way it walked (around a doorway,
    say); the history line then says how far the body turned, as the loop writes it from its odometry."""
    views = [open_view(h) for h in (0, 90, 180)] + [open_view(270, label("door", 0.5, 0.45, 0.4, 0.6, 4))]
    mllm, dialogue, history = OfflineMllm(), DialogueHistory(), []
    x, y, yaw = 0.0, 0.0, 0.0  # the test's own record of the robot, the stand-in never sees it
    goal = (8.0 * math.cos(math.radians(135)), 8.0 * math.sin(math.radians(135)))

    def walk(answer, travelled):
        nonlocal x, y, yaw
        bearing = yaw + math.radians(direction_deg(answer))
        end_yaw = bearing + math.radians(end_turn_deg)
        turned = _wrap_deg(math.degrees(end_yaw - yaw)) if end_turn_deg else None
        x, y, yaw = x + travelled * math.cos(bearing), y + travelled * math.sin(bearing), end_yaw
        history.append(describe_action(NavAnswer(**answer), travelled, "Reached it.", turned))

    walk(ask("navgpt", mllm, "Walk out of the room. Walk to the gray sofa and stop.", history, dialogue, views, 0), 1.0)
    k = 1
    hint_deg = _wrap_deg(math.degrees(math.atan2(goal[1] - y, goal[0] - x) - yaw))
    side = "left" if hint_deg > 0 else "right"
    dialogue.record(step=k, trigger="deviation", reason="moving away", question="Where now?",
                    hint=f"The goal is on your {side}, turn {side} about {abs(hint_deg):.0f}°. "
                         f"Distance to goal: {math.hypot(goal[0] - x, goal[1] - y):.1f} m.")
    errors = []
    for step in range(k, k + 4):
        answer = ask("navgpt", mllm, "Walk out of the room. Walk to the gray sofa and stop.", history, dialogue, views, step)
        assert not answer.get("stop")
        true_deg = math.degrees(math.atan2(goal[1] - y, goal[0] - x) - yaw)
        errors.append(abs(_wrap_deg(direction_deg(answer) - true_deg)))
        walk(answer, 1.6)
    assert max(errors) < 25.0, errors
    assert math.hypot(goal[0] - x, goal[1] - y) < 3.0  # it got there (within the success radius)


def walk_until_stop(mllm, instruction, views, travelled, outcome, steps=8):
    """The NavGPT-style stand-in asked step after step with the same views, each walk ``travelled`` metres
    long; its answers up to the first stop."""
    history, answers = [], []
    for step in range(steps):
        answers.append(ask("navgpt", mllm, instruction, history, DialogueHistory(), views, step))
        if answers[-1].get("stop"):
            break
        history.append(describe_action(NavAnswer(**answers[-1]), travelled, outcome))
    return answers


@pytest.mark.parametrize("agent", ["navgpt", "mapgpt"])
def test_the_goal_object_filling_a_side_view_is_reached(agent):
    """Right beside the goal object (too close to turn and walk up to it), the stand-in stops instead of
    asking, step after step, for a point a few centimetres away."""
    instruction = "Walk past the bed. Stop next to the plant in the terracotta pot."
    beside = label("plant", 0.5, 0.5, 0.2, 0.8, 35)
    views = [wall_view(0), open_view(90), open_view(180), PromptView(270, PNG, (beside,))]
    map_text = format_topological_map([(0, 0.0, 0.0)], (), 0, None, 0.0) if agent == "mapgpt" else None
    answer = ask(agent, OfflineMllm(), instruction, [], DialogueHistory(), views, 0, map_text)
    assert answer.get("stop") is True, answer


def test_walking_up_to_the_goal_object_without_getting_closer_ends_in_a_stop():
    """The goal object in sight at the side, walked toward step after step (the robot gets no closer):
    after ``approach_patience`` approaches the stand-in calls it here, never a loop to the step limit."""
    instruction = "Walk past the bed. Stop beside the white lamp."
    lamp = label("lamp", 0.3, 0.5, 0.25, 0.35, 7)
    views = [wall_view(0), open_view(90), open_view(180), open_view(270, lamp)]
    mllm = OfflineMllm()
    answers = walk_until_stop(mllm, instruction, views, 0.2, "Reached it.")
    assert answers[-1].get("stop") is True
    assert len(answers) == mllm.approach_patience + 1


def test_a_landmark_to_pass_still_ahead_means_the_goal_object_is_farther():
    """'Walk straight toward the black table, passing the red sofa on your left': a table right in front
    while the sofa is still small and ahead is the wrong table; the stand-in walks on, keeping the sofa on
    its left, and stops at a table once the sofa is beside it."""
    instruction = "Walk straight toward the black table, passing the red sofa on your left. Stop in front of the black table."
    near_table = label("table", 0.5, 0.55, 0.35, 0.65, 22)
    sofa_far = label("sofa", 0.3, 0.45, 0.25, 0.35, 3)
    views = [open_view(0, near_table, sofa_far), open_view(90), open_view(180), open_view(270)]
    mllm = OfflineMllm()
    answer = ask("navgpt", mllm, instruction, [], DialogueHistory(), views, 0)
    assert not answer.get("stop")
    assert answer["view"] == 0 and answer["u"] > 0.35, answer  # to the right of the sofa: it stays on my left
    history = [describe_action(NavAnswer(**answer), 2.0, "Reached it.")]
    sofa_beside = label("sofa", 0.4, 0.5, 0.1, 0.7, 30)
    views = [open_view(0, near_table), open_view(90, sofa_beside), open_view(180), open_view(270)]
    assert ask("navgpt", mllm, instruction, history, DialogueHistory(), views, 1).get("stop") is True


def test_a_thin_goal_object_walked_up_to_without_progress_ends_in_a_stop():
    """A lamp stays a few per cent of the view however close; walked toward, step after step, with the walk
    stopped short each time (the safety stop in front of it): after ``approach_patience`` approaches the
    stand-in stops there."""
    instruction = "Walk past the bed. Stop beside the white lamp."
    lamp = label("lamp", 0.5, 0.45, 0.48, 0.52, 2)
    views = [open_view(0, lamp), open_view(90), open_view(180), open_view(270)]
    mllm = OfflineMllm()
    answers = walk_until_stop(mllm, instruction, views, 0.3, "Stopped short: obstacle ahead.")
    assert answers[-1].get("stop") is True
    assert len(answers) == mllm.approach_patience + 1


OFFICE = ("Walk down the hallway. Turn right through the second door on your right into the office with the white "
          "desk. Stop by the plant in the white pot.")


@pytest.mark.parametrize("desk_in_sight", [False, True])
def test_a_room_of_another_kind_is_left_through_its_door(desk_in_sight):
    """Past the instruction's door, among a toilet and a bathtub and with no desk in sight, the stand-in knows
    this is a bathroom, not the office the instruction goes into, and heads back out through the door; a desk
    in sight (a mark of the named room) keeps it there."""
    mllm, history = OfflineMllm(), []
    hall = [open_view(h) for h in (0, 90, 180, 270)]
    first = ask("navgpt", mllm, OFFICE, history, DialogueHistory(), hall, 0)
    history.append(describe_action(NavAnswer(**first), 2.0, "Reached it."))
    desk = (label("desk", 0.5, 0.5, 0.45, 0.55, 2),) if desk_in_sight else ()
    bathroom = [wall_view(0, label("bathtub", 0.4, 0.6, 0.1, 0.7, 25)), wall_view(90, *desk),
                open_view(180, label("door", 0.5, 0.4, 0.35, 0.65, 12)), wall_view(270, label("toilet", 0.5, 0.55, 0.3, 0.7, 15))]
    answer = ask("navgpt", mllm, OFFICE, history, DialogueHistory(), bathroom, 1)
    if desk_in_sight:
        assert "bathroom" not in answer["reasoning"], answer
    else:
        assert answer["view"] == 180 and 0.35 <= answer["u"] <= 0.65, answer
        assert "bathroom" in answer["reasoning"], answer


def test_a_hint_to_a_room_beside_the_hallway_walks_on_down_the_hallway():
    """In a hallway, the goal 6 m away 30 degrees to the left lies in a room beside the hallway, 5 m farther
    along: the stand-in walks on down the hallway instead of straight at the wall, and does not take the door
    right beside it (5 m short of the goal)."""
    instruction = ("Walk down the hallway. Turn left through the door on your left into the bedroom with the orange "
                   "bed. Stop next to the wardrobe.")
    mllm, history, dialogue = OfflineMllm(), [], DialogueHistory()
    hall = [open_view(h) for h in (0, 90, 180, 270)]
    first = ask("navgpt", mllm, instruction, history, dialogue, hall, 0)
    assert first["view"] == 0, first
    history.append(describe_action(NavAnswer(**first), 2.0, "Reached it."))
    dialogue.record(step=1, trigger="deviation", reason="moving away", question="Where now?",
                    hint="The goal is on your left, turn left about 30°. Distance to goal: 6.0 m.")
    side_door = label("door", 0.5, 0.4, 0.2, 0.8, 20)  # right beside me on the left, about 0.8 m away
    views = [open_view(0), open_view(90, side_door), open_view(180), open_view(270)]
    answer = ask("navgpt", mllm, instruction, history, dialogue, views, 1)
    assert not answer.get("stop")
    assert abs(_wrap_deg(direction_deg(answer))) < 15.0, answer  # down the hallway, not at 30 degrees or the door


def _hint_to(x, y, yaw, point, dist=None):
    """The guide's line for a goal at ``point`` seen from (x, y, yaw); ``dist`` as said (a path's length)."""
    deg = _wrap_deg(math.degrees(math.atan2(point[1] - y, point[0] - x) - yaw))
    side = "left" if deg > 0 else "right"
    d = math.hypot(point[0] - x, point[1] - y) if dist is None else dist
    return f"The goal is on your {side}, turn {side} about {abs(deg):.0f}°. Distance to goal: {d:.1f} m."


@pytest.mark.parametrize("hints_agree", [True, False], ids=["straight_line_guide", "along_the_way_guide"])
def test_a_goal_object_right_in_front_after_hints_that_disagree_is_the_goal(hints_agree):
    """Two hints in a row. A straight-line guide's agree on one place: the goal object right in front, 3 m and
    more short of it, is a look-alike, and the stand-in walks on. Hints that put the goal metres apart come
    from a guide that measures along the way (around walls): its last distance only bounds how far the goal
    is, so the object in front, within that bound, is the goal, and the stand-in stops."""
    instruction = "Walk toward the TV and stop in front of it."
    views = [open_view(h) for h in (0, 90, 180, 270)]
    mllm, dialogue, history = OfflineMllm(), DialogueHistory(), []
    x, y, yaw = 0.0, 0.0, 0.0  # the test's own record of the robot; the stand-in never sees it

    def walk(answer, travelled):
        nonlocal x, y, yaw
        yaw = yaw + math.radians(direction_deg(answer))
        x, y = x + travelled * math.cos(yaw), y + travelled * math.sin(yaw)
        history.append(describe_action(NavAnswer(**answer), travelled, "Reached it."))

    first_goal = (0.0, 6.0)
    dialogue.record(step=0, trigger="deviation", reason="moving away", question="Where now?",
                    hint=_hint_to(x, y, yaw, first_goal))
    walk(ask("navgpt", mllm, instruction, history, dialogue, views, 0), 1.5)
    # straight-line: the same place again; along the way: the first stretch of a path that bends, 5.5 m long
    second = _hint_to(x, y, yaw, first_goal) if hints_agree else _hint_to(x, y, yaw, (x + 3.0, y), dist=5.5)
    dialogue.record(step=1, trigger="deviation", reason="moving away", question="Where now?", hint=second)
    walk(ask("navgpt", mllm, instruction, history, dialogue, views, 1), 1.5)
    tv_in_front = label("tv", 0.5, 0.45, 0.35, 0.65, 25)
    at_tv = [open_view(0, tv_in_front)] + [open_view(h) for h in (90, 180, 270)]
    answer = ask("navgpt", mllm, instruction, history, dialogue, at_tv, 2)
    if hints_agree:
        assert not answer.get("stop"), answer
    else:
        assert answer.get("stop") is True, answer


def test_after_very_close_the_room_is_not_left_for_its_look():
    """'Very close' says the goal is in this room. The stand-in turns to the bed it saw beside it; then, with a
    sofa and a TV in sight and the bed out of view, the room's look no longer sends it out through the door
    (the instruction ends in the bedroom)."""
    instruction = ("Walk out of the kitchen. Turn left through the first door on your left into the bedroom. "
                   "Stop by the teal bed.")
    door = label("door", 0.5, 0.45, 0.4, 0.6, 6)
    first = [open_view(0), open_view(90, label("bed", 0.5, 0.55, 0.3, 0.7, 12)), open_view(180, door), open_view(270)]
    dialogue = DialogueHistory()
    dialogue.record(step=0, trigger="deviation", reason="moving away", question="Am I there?",
                    hint="You are very close to the goal.")
    mllm = OfflineMllm()
    answer = ask("navgpt", mllm, instruction, [], dialogue, first, 0)
    assert not answer.get("stop") and answer["view"] == 90, answer  # one step to face the bed
    history = [describe_action(NavAnswer(**answer), 0.4, "Reached it.")]
    sitting_room = [open_view(0, label("sofa", 0.5, 0.6, 0.2, 0.8, 30)), open_view(90, label("tv", 0.5, 0.5, 0.4, 0.6, 8)),
                    open_view(180, door), open_view(270)]
    answer = ask("navgpt", mllm, instruction, history, dialogue, sitting_room, 1)
    assert "Leaving it through the door" not in answer.get("reasoning", ""), answer


def test_a_door_whose_walk_got_nowhere_is_not_picked_again_after_a_try_elsewhere():
    """Three doors in sight; walks toward the first two both get stopped within a few tens of centimetres (the
    robot stands in a doorway, the frame beside it). The stand-in must not go back to the first door at the
    third step -- only the last step's view was ruled out before, and the two doors alternated for the rest of
    the episode (val_unseen episode 4, with the tuned gait) -- but try the third."""
    views = [open_view(0, label("door", 0.5, 0.45, 0.42, 0.58, 5)),
             open_view(90, label("door", 0.5, 0.45, 0.42, 0.58, 4)),
             open_view(180),
             open_view(270, label("door", 0.5, 0.45, 0.42, 0.58, 3))]
    mllm, history, picked = OfflineMllm(), [], []
    for step, travelled in enumerate((0.1, 0.2, None)):
        answer = ask("navgpt", mllm, INSTRUCTION, history, DialogueHistory(), views, step)
        assert not answer.get("stop")
        picked.append(answer["view"])
        if travelled is not None:
            history.append(describe_action(NavAnswer(**answer), travelled, "Stopped short: obstacle ahead.", 0.0))
    assert picked[:2] == [0, 90], picked  # the biggest door ahead first, then the next one
    assert picked[2] == 270, picked  # not back to the door ahead that got nowhere


def test_turning_into_the_hallway_is_a_quarter_turn_from_the_way_through_the_door():
    """Out of a room heading south, the robot arrived facing west-south-west (its path bent along the hallway):
    "turn right into the hallway" means west, not a quarter turn from where it happens to face."""
    from talk2escape.navigation.offline_reading import Memory, Seen

    agent = OfflineMllm()
    mem = Memory(yaw=math.radians(-153.0), travel_dir=math.radians(-98.0))
    floor = [Seen("floor", 0.5, 0.75, 0.0, 1.0, 40.0), Seen("wall", 0.5, 0.3, 0.0, 1.0, 30.0)]
    views = {h: list(floor) for h in (0, 90, 180, 270)}
    answer = agent._turn_into_hall(mem, views, "right", "Turning into the hallway.")
    heading = math.degrees(mem.yaw) + direction_deg(answer)
    assert abs(_wrap_deg(heading - 172.0)) < 5.0, heading  # west, where a turn of view 270 would face north-west
    assert abs(_wrap_deg(math.degrees(mem.hall_axis) - 172.0)) < 1e-6
    mem = Memory(yaw=0.0)  # no walk yet to turn from: the view on that side
    assert agent._turn_into_hall(mem, views, "left", "x")["view"] == 90


def test_among_the_named_rooms_marks_while_going_into_it_the_route_is_done():
    """The door count went wrong, but a fridge fills the left view on the way into the kitchen: inside it."""
    from talk2escape.navigation.offline_reading import Memory, Seen, parse_plan

    agent = OfflineMllm()
    plan = parse_plan("Turn right and walk out of the office, passing the black desk on your left. Turn right "
                      "into the hallway and walk down it. Turn right through the second door on your right into "
                      "the kitchen. Stop beside the white fridge.")
    fridge = {0: [], 90: [Seen("fridge", 0.28, 0.45, 0.09, 0.48, 37.0)], 180: [], 270: []}
    assert not agent._in_target_room(Memory(plan=plan, phase=0), {**fridge, 0: [Seen("desk", 0.5, 0.6, 0.3, 0.7, 25.0)]})
    assert agent._in_target_room(Memory(plan=plan, phase=2), fridge)
    assert not agent._in_target_room(Memory(plan=plan, phase=2), {0: [], 90: [], 180: [], 270: []})


def test_out_of_a_wrong_room_the_way_on_is_the_way_walked_before_it():
    """Walking west down a hallway no sentence named, the robot turned north into a kitchen, not the living room
    the instruction goes into: once out again it goes on west, not back the way it came."""
    from talk2escape.navigation.offline_reading import Memory

    mem = Memory(visited=[(10.3, 5.5), (7.6, 4.7), (7.1, 6.4)])
    assert abs(_wrap_deg(math.degrees(OfflineMllm._way_before_the_room(mem)) + 163.5)) < 1.0
    assert OfflineMllm._way_before_the_room(Memory(visited=[(7.4, 4.6), (7.6, 4.7), (7.1, 6.4)])) is None


def test_out_of_a_room_of_another_kind_the_named_rooms_marks_end_the_route_on_any_later_sentence():
    """Out of the bedroom the robot walked straight across the hallway into the kitchen the instruction ends in: its
    fridge filling a view on the hallway's sentence means the route is done. Out of a bedroom toward another
    bedroom, a bed seen on the hallway's sentence may still be the first bedroom's."""
    from talk2escape.navigation.offline_reading import Memory, Seen, parse_plan

    agent = OfflineMllm()
    fridge = {0: [Seen("fridge", 0.5, 0.45, 0.3, 0.7, 30.0)], 90: [], 180: [], 270: []}
    plan = parse_plan("Turn left and walk out of the bedroom, passing the purple bed on your right. Turn right into "
                      "the hallway and walk down it. Turn left into the kitchen with the white fridge. Stop next to "
                      "the plant in the gray pot.")
    assert agent._in_target_room(Memory(plan=plan, phase=1), fridge)
    assert agent._in_target_room(Memory(plan=plan, phase=0), fridge)  # no bedroom around me: out of it already
    fridge_and_bed = {**fridge, 180: [Seen("bed", 0.5, 0.6, 0.2, 0.8, 25.0)]}
    assert not agent._in_target_room(Memory(plan=plan, phase=0), fridge_and_bed)  # still in the bedroom's door
    bed = {0: [Seen("bed", 0.5, 0.6, 0.2, 0.8, 30.0)], 90: [], 180: [], 270: []}
    plan = parse_plan("Walk out of the bedroom. Turn right into the hallway and walk down it. Turn left into the "
                      "bedroom with the yellow bed. Stop next to the gray wardrobe.")
    assert not agent._in_target_room(Memory(plan=plan, phase=1), bed)
    assert agent._in_target_room(Memory(plan=plan, phase=2), bed)


def test_a_goal_named_object_among_another_kinds_marks_is_a_look_alike():
    """The instruction ends at a sink in the kitchen; a sink in front of me beside a toilet and a bathtub is the
    bathroom's: leave, do not stop. Told by the guide that I am very close, I stop all the same."""
    from talk2escape.navigation.offline_reading import Memory, Seen, parse_plan

    plan = parse_plan("Walk out of the bedroom. Turn left into the hallway and walk down it. Turn right through the "
                      "first door on your right into the kitchen with the black fridge. Stop in front of the sink.")
    views = {0: [Seen("sink", 0.5, 0.55, 0.35, 0.65, 16.0), Seen("floor", 0.5, 0.8, 0.0, 1.0, 30.0)],
             90: [Seen("toilet", 0.5, 0.6, 0.3, 0.7, 22.0), Seen("door", 0.8, 0.4, 0.7, 0.9, 6.0)],
             180: [Seen("floor", 0.5, 0.8, 0.0, 1.0, 30.0)], 270: [Seen("bathtub", 0.4, 0.6, 0.1, 0.7, 18.0)]}
    agent = OfflineMllm()
    agent._last_move, agent._map = None, None
    mem = Memory(plan=plan, phase=3)
    answer = agent._decide(mem, views, None)
    assert not answer.get("stop") and "bathroom" in answer["reasoning"] and mem.wrong_room
    mem = Memory(plan=plan, phase=3, very_close=True)
    assert agent._decide(mem, views, None).get("stop")


def test_the_second_door_into_a_bedroom_is_not_the_first_bedroom_seen():
    """Houses repeat bedrooms: on the way to "the second door on your right into the bedroom", a bed in view does
    not end the route (a kitchen, which a house has one of, would)."""
    from talk2escape.navigation.offline_reading import Memory, Seen, parse_plan

    plan = parse_plan("Walk out of the living room, passing the light wood table on your right. Go straight into "
                      "the hallway and walk down it. Turn right through the second door on your right into the "
                      "bedroom with the orange bed. Stop in front of the gray wardrobe.")
    bed = {0: [Seen("bed", 0.5, 0.6, 0.2, 0.8, 30.0)], 90: [], 180: [], 270: []}
    assert not OfflineMllm()._in_target_room(Memory(plan=plan, phase=2), bed)


ROUTE_HINT = ("The way to the goal is on your left: turn left about 60° and go about 2.0 m. Distance to goal along "
              "the way: 9.0 m.")
STRAIGHT_HINT = "The goal is on your left, turn left about 60°. Distance to goal: 9.0 m."


@pytest.mark.parametrize("hint", [ROUTE_HINT, STRAIGHT_HINT])
def test_a_hint_that_tells_the_way_is_walked_to_its_end_then_the_instruction_goes_on(hint):
    """Told the way (the geodesic guide), the stand-in walks the stretch it was told and no farther toward a goal
    place of its own reckoning: the goal is 9 m along a way that bends. A straight-line hint puts the goal 9 m
    off, and the stand-in keeps heading there."""
    views = [open_view(h) for h in (0, 90, 180, 270)]
    mllm, dialogue, history = OfflineMllm(), DialogueHistory(), []
    dialogue.record(step=0, trigger="deviation", reason="moving away", question="Where now?", hint=hint)
    first = ask("navgpt", mllm, INSTRUCTION, history, dialogue, views, 0)
    assert abs(_wrap_deg(direction_deg(first) - 60.0)) < 5.0 and not first.get("stop")
    history.append(describe_action(NavAnswer(**first), 2.0, "Reached it."))
    # the goal-named object in sight at the stretch's end: 7 m of the way are left, so not the goal
    sofa = label("sofa", 0.5, 0.55, 0.4, 0.6, 8)
    second = ask("navgpt", mllm, INSTRUCTION, history, dialogue, [open_view(0, sofa)] + views[1:], 1)
    assert not second.get("stop")
    if hint is ROUTE_HINT:
        assert "Still" not in second["reasoning"], second
    else:
        assert second["reasoning"].startswith("Still heading for where the guide said the goal is"), second
