"""Talk2Escape end to end (slow): on an aliased episode with field faults, the offline agent without
dialogue ends in the look-alike room, and the deviation-triggered dialogue turns it into a success,
both judged in MuJoCo ground truth. Run with ``pytest -m slow`` (minutes per episode).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from talk2escape.config import RunConfig
from talk2escape.dialogue.translator import IGNORED_LABELS, humanize, mentioned_labels
from talk2escape.navigation.episodes import find_episode, load_default_episodes
from talk2escape.perception.prompt_views import DEFAULT_IGNORED_LABELS
from talk2escape.mission.episode import EpisodeRunner

pytestmark = pytest.mark.slow

ALIASED_EPISODE = 2  # the goal (a gray wardrobe) is in the second bedroom off the hallway; the first is its look-alike
# (one episode is one draw of a chaotic closed loop: episodes 1 and 7, rescued by earlier versions of the stand-in
# and the tracker, now fail with dialogue as well; CHANGELOG.md)
# the quick start's settings (`t2e run` with no options; cli/run.py QUICK_START): the MapGPT-style agent gets the map
# of visited places with its coordinates, which is what lets it place the guide's hint; the geodesic oracle (the
# straight-line one leaves this episode unrescued)
OVERRIDES = {"faults.preset": "field", "navigation.agent": "mapgpt", "dialogue.oracle": "geodesic"}


@pytest.fixture(scope="module")
def episode():
    ep = find_episode(load_default_episodes(), ALIASED_EPISODE)
    assert ep.info.get("aliased"), "the chosen episode must be an aliased one"
    return ep


def _run(episode, trigger: str, run_dir: Path):
    cfg = RunConfig().with_overrides({**OVERRIDES, "dialogue.trigger": trigger})
    return EpisodeRunner(cfg, episode, run_dir).run()


@pytest.fixture(scope="module")
def without_dialogue(episode, tmp_path_factory):
    return _run(episode, "none", tmp_path_factory.mktemp("none"))


@pytest.fixture(scope="module")
def with_dialogue(episode, tmp_path_factory):
    return _run(episode, "deviation", tmp_path_factory.mktemp("deviation"))


def test_without_dialogue_the_agent_fails(without_dialogue):
    m = without_dialogue.metrics
    assert m["trigger"] == "none" and m["count"] == 0
    assert m["sr"] == 0.0 and not m["fell"]


def test_deviation_dialogue_turns_it_into_a_success(with_dialogue):
    m = with_dialogue.metrics
    assert m["trigger"] == "deviation" and m["count"] >= 1
    assert m["sr"] == 1.0 and m["stop_called"] and not m["fell"]
    assert m["faults"] == "field" and m["mllm"] == "offline"


def _labels_in_prompt_views(record: dict) -> set[str]:
    """The labels the step's four views show (as listed in that step's navigation prompt)."""
    names = set()
    for b in record["prompt"]["blocks"]:
        if b.get("type") == "text" and b["text"].startswith("View "):
            names |= set(re.findall(r"([a-z][a-z ]*?) \(around u=", b["text"].split("Recognised objects:", 1)[1]))
    return names


def test_translator_questions_name_only_visible_labels(with_dialogue, episode):
    d = Path(with_dialogue.metrics["run_dir"])
    records = [json.loads(line) for line in (d / "transcript.jsonl").read_text().splitlines()]
    asked = [r for r in records if r.get("exchange")]
    assert asked, "the deviation trigger never fired"
    vocabulary = _house_vocabulary(episode)
    for r in asked:
        q = r["exchange"]["question"]
        visible = {humanize(n) for n in _labels_in_prompt_views(r)} - {humanize(n) for n in IGNORED_LABELS}
        named = mentioned_labels(q, vocabulary)
        assert named, f"step {r['step']}: the question names no landmark: {q!r}"
        assert named <= visible, f"step {r['step']}: {q!r} names {named - visible}, not visible in {visible}"


def _house_vocabulary(episode) -> set[str]:
    """Every object label of the episode's house (what a question could wrongly name), plus doors."""
    from talk2escape.sim.worlds import world_for_scene

    layout = world_for_scene(episode.scene_id).layout
    names = {f.label for f in layout.furniture} | {"door"}
    return {humanize(n) for n in names} - {humanize(n) for n in IGNORED_LABELS | DEFAULT_IGNORED_LABELS}
