import pytest

from talk2escape.navigation.assistance import DialogueHistory, Hint, format_navigation_assistance, parse_hint
from talk2escape.dialogue.oracle import oracle_hint


def test_empty_history_gives_no_block():
    assert format_navigation_assistance(DialogueHistory()) == ""


def test_block_lists_exchanges_with_the_latest_marked():
    h = DialogueHistory()
    h.record(4, "deviation", "mean goal distance rose from 4.1 to 4.6 m", "Which way?",
             "The goal is on your left, turn left about 35°. Distance to goal: 4.6 m.")
    h.record(9, "human", "the human supervisor asked to intervene", "Where now?", None, source="human",
             latency_s=12.5)
    h.record(11, "repeat", "visited within 0.5 m of here 3 times", "Am I looping?", "go right", source="human")
    block = h.format_block(current_step=13)
    lines = block.splitlines()
    assert lines[0] == "## Navigation Assistance"
    assert "Step 4 (deviation: mean goal distance rose from 4.1 to 4.6 m):" in block
    assert 'Guide: "The goal is on your left, turn left about 35°. Distance to goal: 4.6 m."' in block
    assert "Human guide: (no answer)" in block
    assert "Step 11 (repeat: visited within 0.5 m of here 3 times) [most recent]:" in block
    assert block.index("Step 4") < block.index("Step 9") < block.index("Step 11")
    assert "2 step(s) ago" in block
    short = h.format_block(max_exchanges=1)
    assert "Step 4" not in short and "2 earlier exchange(s) omitted" in short
    assert h.to_dicts()[1]["latency_s"] == 12.5 and len(h) == 3 and h.last.step == 11


@pytest.mark.parametrize(
    "text, expected",
    [
        ("The goal is on your left, turn left about 35°. Distance to goal: 4.6 m.",
         Hint(direction="left", angle_deg=35.0, distance_m=4.6)),
        ("The goal is on your right, turn right about 180°. Distance to goal: 12.0 m.",
         Hint(direction="right", angle_deg=180.0, distance_m=12.0)),
        ("You are very close to the goal.", Hint(very_close=True)),
        ("turn left", Hint(direction="left")),
        ("go right about 90 degrees", Hint(direction="right", angle_deg=90.0)),
        ("it's behind you", Hint(direction="back", angle_deg=180.0)),
        ("Turn around, then walk 3 metres", Hint(direction="back", angle_deg=180.0, distance_m=3.0)),
        ("don't go left, go right", Hint(direction="right")),
        ("straight ahead", Hint(direction="ahead", angle_deg=0.0)),
        ("at your 9 o'clock", Hint(direction="left", angle_deg=90.0)),
        ("ninety degrees right", Hint(direction="right", angle_deg=90.0)),
        ("behind you on the left", Hint(direction="left", angle_deg=135.0)),
        ("almost there!", Hint(very_close=True)),
        # the geodesic guide tells the way: the stretch to walk, then the goal's distance along the way
        ("The way to the goal is on your left: turn left about 87° and go about 2.1 m. Distance to goal along "
         "the way: 7.0 m.", Hint(direction="left", angle_deg=87.0, distance_m=2.1, along_m=7.0)),
        ("it's 9 m along the way, on your right", Hint(direction="right", along_m=9.0)),
    ],
)
def test_parse_hint(text, expected):
    assert parse_hint(text) == expected


@pytest.mark.parametrize("text", [None, "", "   ", "hmm, not sure", "I don't know", "turn 45 degrees"])
def test_parse_hint_returns_none_when_nothing_usable(text):
    assert parse_hint(text) is None


def test_parse_hint_round_trips_the_oracle():
    for goal in [(3, 4), (-2, 1), (0.5, -6), (-4, -0.1)]:
        hint = parse_hint(oracle_hint((0, 0), 0.3, goal))
        assert hint.direction in ("left", "right") and hint.distance_m is not None
    assert parse_hint("turn left").turn_deg == 90.0
    assert parse_hint("go right about 30 degrees").turn_deg == -30.0
    assert parse_hint("it's behind you").turn_deg == 180.0
    assert parse_hint("You are very close to the goal.").turn_deg is None
