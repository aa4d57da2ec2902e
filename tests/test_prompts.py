"""Answer schema edge cases, prompt assembly for both agents, gridded views and contact sheets."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from talk2escape.navigation.mllm import ImageBlock, TextBlock
from talk2escape.navigation.mllm.schema import (
    ANSWER_FORMAT,
    EXAMPLE_MOVE,
    EXAMPLE_STOP,
    AnswerError,
    NavAnswer,
    extract_json_object,
    parse_nav_answer,
)
from talk2escape.navigation.prompts import (
    ASSISTANCE_TITLE,
    HISTORY_TITLE,
    MAP_TITLE,
    SYSTEM_RULES,
    build_mapgpt_prompt,
    build_navgpt_prompt,
    describe_action,
    format_topological_map,
)
from talk2escape.perception.prompt_views import (
    contact_sheet,
    contact_sheet_png,
    decode_png,
    draw_grid,
    encode_png,
    grid_position,
    grid_view_png,
    view_for_prompt,
    visible_labels,
)

ROOT = Path(__file__).resolve().parents[1]


# ---- schema ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, expected", [
    ('{"reasoning": "r", "view": 270, "u": 0, "v": 1}', (270, 0.0, 1.0)),
    ('```json\n{"reasoning": "r", "view": 180, "u": 0.25, "v": 0.5}\n```', (180, 0.25, 0.5)),
    ('I will go right.\n{"reasoning": "r", "view": "270", "u": "0.3", "v": 0.6}\nThat is my answer.', (270, 0.3, 0.6)),
    ('{"reasoning": "r", "view": "left", "u": 0.1, "v": 0.9,}', (90, 0.1, 0.9)),  # name + trailing comma
    ('{"reasoning": "r", "view": 90.0, "u": 0.5, "v": 0.5, "confidence": 0.9}', (90, 0.5, 0.5)),  # extras ignored
    ('Thinking {about it}... {"reasoning": "r", "view": 0, "u": 0.5, "v": 0.5}', (0, 0.5, 0.5)),
])
def test_parser_accepts_fences_prose_and_lenient_values(text, expected):
    a = parse_nav_answer(text)
    assert not a.stop and (a.view, a.u, a.v) == expected


def test_stop_answers():
    assert parse_nav_answer('{"reasoning": "here", "stop": true}').stop
    assert parse_nav_answer('{"reasoning": "here", "stop": "true", "view": 0}').stop
    a = parse_nav_answer('{"reasoning": "go", "stop": false, "view": 0, "u": 0.5, "v": 0.5}')
    assert not a.stop and a.view == 0


@pytest.mark.parametrize("text, fragments", [
    ("", ["empty"]),
    ("I would turn left.", ["no JSON object"]),
    ('{"reasoning": "r", "view": 90, "u": 0.5', ["not valid JSON"]),
    ("[1, 2]", ["list"]),
    ('{"reasoning": "r", "view": 45, "u": 0.5, "v": 0.5}', ['field "view" = 45', "0, 90, 180, 270"]),
    ('{"reasoning": "r", "view": 90, "u": 160, "v": 0.5}', ['field "u" = 160', "outside [0, 1]", "not pixels"]),
    ('{"reasoning": "r", "view": 90, "u": 0.5, "v": -0.01}', ['field "v" = -0.01', "outside [0, 1]"]),
    ('{"reasoning": "r", "view": 90, "u": "abc", "v": 0.5}', ['field "u" = "abc"']),
    ('{"reasoning": "r", "view": true, "u": 0.5, "v": 0.5}', ['field "view" = true']),
    ('{"reasoning": "r", "view": 90}', ["missing u, v"]),
    ('{"reasoning": "r"}', ["missing view, u, v", '"stop": true']),
    ('{"view": 90, "u": 0.5, "v": 0.5}', ['field "reasoning" is missing']),
    ('{"reasoning": 3, "stop": true}', ['field "reasoning" = 3']),
    ('{"reasoning": "r", "stop": "maybe"}', ['field "stop" = "maybe"']),
    ('{"reasoning": "r", "view": 0, "u": NaN, "v": 0.5}', ['field "u"', "outside [0, 1]"]),
])
def test_parser_errors_name_the_field_and_value(text, fragments):
    with pytest.raises(AnswerError) as info:
        parse_nav_answer(text)
    for f in fragments:
        assert f in str(info.value), (f, str(info.value))


def test_answer_format_examples_parse_and_are_in_the_system_prompt():
    assert parse_nav_answer(EXAMPLE_MOVE).view == 90
    assert parse_nav_answer(EXAMPLE_STOP).stop
    assert ANSWER_FORMAT in SYSTEM_RULES
    # every field the format names is a field of the schema, and vice versa
    from talk2escape.navigation.gta import GTA_ANSWER_FORMAT, GTA_SYSTEM_RULES

    def named(text):
        return {w.rstrip(':').strip('"') for w in text.split() if w.startswith('"') and w.endswith('":')}

    # every field a format names is a field of the schema; the GTA-style format names them all
    assert named(ANSWER_FORMAT) == set(NavAnswer.model_fields) - {"candidate", "counterfactual"}
    assert named(GTA_ANSWER_FORMAT) == set(NavAnswer.model_fields) and GTA_ANSWER_FORMAT in GTA_SYSTEM_RULES
    assert extract_json_object('x ```\n{"a": {"b": 1}}\n``` y') == {"a": {"b": 1}}


# ---- prompts ----------------------------------------------------------------------------------------
def _views(labels=True):
    rng = np.random.default_rng(1)
    out = []
    for h in (270, 0, 180, 90):  # deliberately unordered
        png = encode_png(rng.integers(0, 255, (24, 32, 3), dtype=np.uint8))
        out.append((h, png, [f"door (u 0.{h // 90})"] if labels else []))
    return out


def _titles(prompt):
    return [b.text.split("\n", 1)[0] if isinstance(b, TextBlock) else "<image>" for b in prompt.blocks]


def test_navgpt_prompt_order_with_assistance_between_history_and_views():
    views = _views()
    p = build_navgpt_prompt("Go to the kitchen.", ["Walked 2.0 m.", "Turned right."],
                            [("Where now?", "The goal is on your left, turn left about 45°. Distance to goal: 3.1 m.")],
                            views)
    titles = _titles(p)
    hist, assist = titles.index(HISTORY_TITLE), titles.index(ASSISTANCE_TITLE)
    first_image = titles.index("<image>")
    views_title = next(i for i, t in enumerate(titles) if t.startswith("## Current views"))
    assert titles[0] == "## Instruction" and hist < assist < views_title < first_image
    assert assist == hist + 1 and views_title == assist + 1
    assert MAP_TITLE not in titles
    # views in heading order, each text (with its labels) right before its image
    images = [b for b in p.blocks if isinstance(b, ImageBlock)]
    assert [im.caption.split(",")[0] for im in images] == [f"[image: view {h}" for h in (0, 90, 180, 270)]
    by_heading = {h: png for h, png, _ in views}
    assert [im.png for im in images] == [by_heading[h] for h in (0, 90, 180, 270)]
    for i, b in enumerate(p.blocks):
        if isinstance(b, ImageBlock):
            before = p.blocks[i - 1]
            assert isinstance(before, TextBlock) and before.text.startswith("View ") and "door (u 0." in before.text
    text = p.render_text()
    assert "1. Walked 2.0 m." in text and "2. Turned right." in text and "turn left about 45°" in text
    assert p.system == SYSTEM_RULES


def test_no_assistance_block_without_exchanges_and_first_step_history():
    p = build_navgpt_prompt("Go to the kitchen.", [], [], _views(labels=False))
    titles = _titles(p)
    assert ASSISTANCE_TITLE not in titles
    assert "first step" in p.render_text() and "Recognised objects: none." in p.render_text()
    p2 = build_navgpt_prompt("Go to the kitchen.", [], "", _views())
    assert ASSISTANCE_TITLE not in _titles(p2)


def test_preformatted_assistance_block_is_used_verbatim():
    block = "## Navigation Assistance\n- Step 3 (deviation):\n  You asked: \"?\"\n  Guide: \"turn left\""
    p = build_navgpt_prompt("Go.", ["a"], block, _views())
    assert any(isinstance(b, TextBlock) and b.text == block for b in p.blocks)
    p = build_navgpt_prompt("Go.", ["a"], "Guide: turn left", _views())
    assert any(isinstance(b, TextBlock) and b.text.startswith(ASSISTANCE_TITLE + "\nGuide: turn left") for b in p.blocks)


def test_mapgpt_prompt_adds_the_map_before_the_history():
    map_text = format_topological_map([(0, 0.0, 0.0), (1, 2.04, -0.5), (2, 2.1, 1.96)], [(0, 1), (1, 2)],
                                      current=2, visits={1: 3}, heading_deg=90)
    assert "P1: (2.0, -0.5) (visited 3 times)" in map_text and "P2: (2.1, 2.0) (you are here)" in map_text
    assert "P0-P1, P1-P2" in map_text
    p = build_mapgpt_prompt("Go.", ["a"], [("q", "h")], _views(), map_text)
    titles = _titles(p)
    assert titles.index(MAP_TITLE) < titles.index(HISTORY_TITLE) < titles.index(ASSISTANCE_TITLE)
    assert build_mapgpt_prompt("Go.", [], None, _views(), None).render_text().count("No places visited yet") == 1


def test_prompt_builder_rejects_bad_views():
    v = _views()
    with pytest.raises(ValueError, match="distinct headings"):
        build_navgpt_prompt("Go.", [], None, [v[0], v[0]])
    with pytest.raises(ValueError, match="distinct headings"):
        build_navgpt_prompt("Go.", [], None, [(45, v[0][1], [])])
    with pytest.raises(ValueError, match="PNG"):
        build_navgpt_prompt("Go.", [], None, [(0, b"not a png", [])])
    with pytest.raises(ValueError, match="instruction"):
        build_navgpt_prompt("  ", [], None, v)


def test_describe_action():
    a = parse_nav_answer('{"reasoning": "r", "view": 90, "u": 0.25, "v": 0.75}')
    assert describe_action(a, 1.23, "Reached it.") == (
        "Walked toward the point u=0.25, v=0.75 in the left view (90), travelled 1.2 m. Reached it.")
    assert describe_action(a, 1.23, "Reached it.", -121.6) == (
        "Walked toward the point u=0.25, v=0.75 in the left view (90), travelled 1.2 m, turned 122 degrees right. "
        "Reached it.")
    assert describe_action(parse_nav_answer('{"reasoning": "r", "stop": true}')) == "Decided to stop."


# ---- gridded views --------------------------------------------------------------------------------------
def test_grid_lines_sit_at_normalised_positions():
    img = np.full((240, 320, 3), 100, np.uint8)
    g = draw_grid(img, scale=1)
    assert g.shape == img.shape and g.dtype == np.uint8
    assert np.all(img == 100)  # the input is not drawn on
    h, w = img.shape[:2]
    row = h // 2 + 7  # a row away from horizontal lines and labels
    col = w // 2 + 9
    changed_cols = np.nonzero(np.any(g[row] != 100, axis=1))[0]
    changed_rows = np.nonzero(np.any(g[:, col] != 100, axis=1))[0]
    for t in np.linspace(0, 1, 11):
        assert grid_position(t, w) in changed_cols and grid_position(t, h) in changed_rows
    # between lines the image is untouched
    assert np.all(g[row, grid_position(0.35, w)] == 100)
    assert np.all(g[grid_position(0.65, h), col] == 100)


def test_grid_upscales_small_views_for_legible_labels_and_png_roundtrips():
    img = np.zeros((240, 320, 3), np.uint8)
    png = grid_view_png(img)
    out = decode_png(png)
    assert out.shape == (480, 640, 3)
    assert png.startswith(b"\x89PNG") and grid_view_png(img) == png  # deterministic bytes
    # tick labels: white text pixels in the top strip (u labels) and the left strip (v labels)
    assert (out[:14, :, :] > 200).all(axis=2).sum() > 200
    assert (out[:, :30, :] > 200).all(axis=2).sum() > 200
    assert decode_png(grid_view_png(np.zeros((480, 640, 3), np.uint8))).shape == (480, 640, 3)


def test_contact_sheet_layout_and_missing_view():
    views = {h: np.full((60, 80, 3), 50 + h // 2, np.uint8) for h in (0, 90, 180)}
    sheet = contact_sheet(views, title="step 4")
    assert sheet.shape[1] == 2 * 80 + 4 and sheet.shape[0] == 26 + 2 * (60 + 22) + 4
    top = 26 + 22
    assert np.all(sheet[top + 30, 40] == 50)  # front, top-left
    assert np.all(sheet[top + 30, 84 + 40] == 95)  # left, top-right
    assert np.all(sheet[top + 60 + 4 + 22 + 30, 40] == 140)  # back, bottom-left
    assert np.all(sheet[top + 60 + 4 + 22 + 5, 84 + 5] == 110)  # right missing: grey placeholder
    assert decode_png(contact_sheet_png(views)).shape[1] == 164
    with pytest.raises(ValueError):
        contact_sheet({45: views[0]})


def test_visible_labels_from_segmentation():
    seg = np.zeros((100, 200), np.int32)
    seg[:, 150:] = 2  # door on the right quarter
    seg[40:60, 10:30] = 3  # small sofa on the left
    seg[0, 0] = 4  # one pixel: below the threshold
    seg[90:, :] = 5  # robot: ignored
    labels = ("background", "wall", "door", "sofa", "plant", "robot")
    vis = visible_labels(seg, labels, min_fraction=0.01)
    names = [v.name for v in vis]
    assert names == ["door", "sofa"]
    door = vis[0]
    assert door.u == pytest.approx((150 + 199) / 2 / 199, abs=1e-3) and door.u_range[0] > 0.74
    assert vis[1].v == pytest.approx(49.5 / 99, abs=1e-3)
    assert "door (around u=0.88" in str(door)


def test_view_for_prompt_from_a_robot_view():
    from talk2escape.robot.interface import CameraFrame, CameraIntrinsics, View

    seg = np.zeros((48, 64), np.int32)
    seg[10:40, 40:60] = 1
    frame = CameraFrame(rgb=np.zeros((48, 64, 3), np.uint8), depth=np.ones((48, 64), np.float32), segmentation=seg,
                        labels=("background", "fridge"), intrinsics=CameraIntrinsics(64, 48, 40, 40, 32, 24),
                        servo_angle=1.57, time=0.0, pose_world=None)
    heading, png, labels = view_for_prompt(View(90, frame, np.eye(4), np.eye(4)))
    assert heading == 90 and decode_png(png).shape == (96, 128, 3)
    assert len(labels) == 1 and labels[0].startswith("fridge (around u=0.79")
    p = build_navgpt_prompt("Find the fridge.", [], None, [(heading, png, labels)])
    assert "fridge (around u=0.79" in p.render_text()


def test_navigation_and_perception_never_import_the_simulator():
    files = [*(ROOT / "talk2escape/navigation/mllm").glob("*.py"), ROOT / "talk2escape/navigation/prompts.py",
             ROOT / "talk2escape/perception/prompt_views.py"]
    assert len(files) >= 10
    for f in files:
        tree = ast.parse(f.read_text())
        for node in ast.walk(tree):
            mods = []
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                mods = [node.module or ""]
            for m in mods:
                assert not m.startswith(("talk2escape.sim", "mujoco")), f"{f.name} imports {m}"
