import re
from dataclasses import dataclass, field

import numpy as np
import pytest

from talk2escape.config import DialogueConfig
from talk2escape.dialogue.translator import (
    check_question,
    make_translator,
    mentioned_labels,
    mllm_question,
    offline_question,
    translator_prompt,
    view_landmarks,
    visible_labels,
)

LABELS = ("background", "floor", "wall", "sofa", "door", "plant", "table", "coffee_table", "tv", "robot",
          "armchair")
ID = {n: i for i, n in enumerate(LABELS)}
H, W = 40, 50  # 2000 px; 0.5 % = 10 px


@dataclass
class Frame:
    labels: tuple


@dataclass
class FakeView:
    heading_deg: int
    segmentation: np.ndarray
    frame: Frame = field(default_factory=lambda: Frame(LABELS))
    depth: np.ndarray | None = None
    rgb: np.ndarray | None = None


def view(heading, patches, fill="floor", depth=None):
    """patches: {label: pixel count}, painted as consecutive runs over a ``fill`` background."""
    seg = np.full(H * W, ID[fill], dtype=np.int32)
    i = 0
    for name, n in patches.items():
        seg[i : i + n] = ID[name]
        i += n
    return FakeView(heading, seg.reshape(H, W), depth=depth, rgb=np.zeros((H, W, 3), np.uint8))


def scene():
    return [
        view(0, {"sofa": 600, "wall": 900, "table": 50}),
        view(90, {"door": 300, "wall": 1200}),
        view(180, {"plant": 200, "robot": 800}),
        view(270, {"wall": 1900, "tv": 5}),  # tv below 0.5 %
    ]


def names_in(text):
    return mentioned_labels(text, set(LABELS) - {"background"})


def test_landmarks_ignore_structure_and_small_blobs():
    v = view(0, {"sofa": 600, "wall": 900, "table": 50, "tv": 9})
    assert view_landmarks(v) == [("sofa", 600), ("table", 50)]  # tv 9 px < 10 px, wall ignored
    assert view_landmarks(view(0, {"robot": 1000})) == []
    assert view_landmarks(v, min_fraction=0.0)[-1] == ("tv", 9)


def test_offline_question_matches_the_template():
    q = offline_question(scene(), "repeat")
    assert q == ("I seem to be going in circles. I am facing a sofa, with a door on my left and a plant "
                 "behind me; which direction should I take?")
    q = offline_question(scene(), "deviation")
    assert q.startswith("I think I am moving away from where I should go. I am facing a sofa")
    q = offline_question(scene(), "periodic")
    assert q.startswith("I am facing a sofa")  # neutral: no failure claimed
    assert "circles" not in offline_question(scene(), "human")


def test_offline_question_names_only_visible_labels():
    views = scene()
    allowed = visible_labels(views, 0.005)
    assert allowed == {"sofa", "table", "door", "plant"}
    for kind in ("repeat", "deviation", "periodic", "human"):
        q = offline_question(views, kind)
        assert names_in(q) <= allowed, q
        assert "tv" not in names_in(q) and "wall" not in q and "robot" not in q


def test_offline_question_with_random_scenes_never_names_invisible_labels():
    rng = np.random.default_rng(0)
    landmark_ids = [ID[n] for n in ("sofa", "door", "plant", "table", "coffee_table", "tv", "armchair")]
    for _ in range(50):
        views = []
        for h in (0, 90, 180, 270):
            seg = np.full((H, W), ID["wall"], np.int32)
            for lid in rng.choice(landmark_ids, size=rng.integers(0, 3), replace=False):
                n = int(rng.integers(1, 300))
                r0 = int(rng.integers(0, H - 5))
                seg.flat[r0 * W : r0 * W + n] = lid
            views.append(FakeView(h, seg))
        q = offline_question(views, "repeat")
        assert names_in(q) <= visible_labels(views, 0.005), q


def test_offline_question_edge_cases():
    empty = [view(h, {}) for h in (0, 90, 180, 270)]
    assert offline_question(empty, "repeat") == (
        "I seem to be going in circles. I see no clear landmarks around me; which direction should I take?")
    no_front = [view(0, {}), view(270, {"armchair": 100})]
    assert offline_question(no_front, "periodic") == "I see an armchair on my right; which direction should I take?"
    # a blocked front (depth mostly < 0.8 m in the centre) reads as being stuck
    blocked = [view(0, {"coffee_table": 1500}, depth=np.full((H, W), 0.4, np.float32))]
    assert offline_question(blocked, "deviation").endswith("I am stuck facing a coffee table; which direction should I take?")
    # headings are read modulo 360 and to the nearest quarter turn
    assert "a door on my right" in offline_question([view(-90, {"door": 100})], "periodic")


def test_check_question_rejects_invisible_labels():
    views = scene()
    assert check_question("I see a sofa ahead and a door on my left; which way?", views) is None
    err = check_question("Should I walk to the armchair behind the sofa?", views)
    assert err is not None and "armchair" in err
    # 'coffee table' is not visible even though 'table' is: the longer label is matched first
    assert "coffee_table" in check_question("Is the coffee table the way?", views)
    # plural forms of a visible label are fine
    assert check_question("Which of the doors should I take?", views) is None
    assert check_question("", views) == "empty question"
    assert check_question("I am facing a sofa.", views) == "not a question"


def test_check_question_allows_any_visible_pixel():
    views = scene()
    assert check_question("Should I go past the tv on my right?", views) is None


def test_mllm_question_uses_answer_or_falls_back():
    views = scene()
    seen = {}

    def good(prompt, images):
        seen["prompt"], seen["images"] = prompt, images
        return '"I keep looping near the sofa; should I take the door on my left?"\nextra line'

    r = mllm_question(views, "repeat", "visited within 0.5 m of here 3 times", good)
    assert r.source == "mllm" and r.rejected is None
    assert r.question == "I keep looping near the sofa; should I take the door on my left?"
    assert len(seen["images"]) == 4
    assert "looping" in seen["prompt"] and "visited within 0.5 m" in seen["prompt"]
    assert "front: sofa, table" in seen["prompt"] and "tv" not in seen["prompt"]

    r = mllm_question(views, "repeat", "", lambda p, i: "Should I go to the kitchen armchair?")
    assert r.source == "template" and "armchair" in r.rejected
    assert r.question == offline_question(views, "repeat")

    def boom(p, i):
        raise TimeoutError("slow")

    r = mllm_question(views, "deviation", "", boom)
    assert r.source == "template" and "TimeoutError" in r.rejected


def test_translator_prompt_names_failure_modes():
    p = translator_prompt(scene(), "deviation", "mean goal distance rose from 4.1 to 4.6 m")
    assert "ambiguous intersection" in p and "dead end" in p and "4.1 to 4.6" in p
    assert re.search(r"only .*visible", p) or "only these" in p


def test_make_translator():
    t = make_translator(DialogueConfig(translator="offline"))
    assert t.ask(scene(), "repeat").question.startswith("I seem to be going in circles")
    with pytest.raises(ValueError):
        make_translator(DialogueConfig(translator="mllm"))
    t = make_translator(DialogueConfig(translator="mllm"), complete=lambda p, i: "Left or right at the door?")
    assert t.ask(scene(), "repeat").source == "mllm"
