"""`dialogue.translator: mllm` in a run: the loop asks its own MLLM client (cache, replay, re-asks, latency),
and the offline stand-in answers the translator prompt with the template question."""

from __future__ import annotations

import json

import numpy as np
import pytest

from talk2escape.config import RunConfig
from talk2escape.dialogue.translator import (TRANSLATOR_SYSTEM, OfflineStandIn, offline_question, template_from_situation,
                                             translator_situation)
from talk2escape.navigation.mllm.prompt import Prompt, TextBlock
from talk2escape.navigation.offline_agent import OfflineMllm
from tests.test_loop import RobotOnly, ScriptedHints, _loop, _sim_robot
from tests.test_translator import LABELS, view


def _random_scene(rng):
    objects = [n for n in LABELS if n not in ("background", "floor", "wall", "robot")]
    views = []
    for heading in (0, 90, 180, 270):
        patches = {str(n): int(rng.integers(0, 400)) for n in rng.choice(objects, 3, replace=False)}
        views.append(view(heading, patches, depth=np.full((40, 50), rng.uniform(0.3, 3.0))))
    return views


@pytest.mark.parametrize("kind", ["repeat", "deviation", "periodic", "human"])
def test_the_stand_in_plays_the_template_translator_from_the_prompt_alone(kind):
    rng = np.random.default_rng(7)
    for _ in range(30):
        views = _random_scene(rng)
        situation = translator_situation(views, kind, "some reason")
        answer = OfflineStandIn(OfflineMllm()).complete(Prompt(system=TRANSLATOR_SYSTEM, blocks=(TextBlock(situation),)))
        assert answer == template_from_situation(situation) == offline_question(views, kind)


class BadFirstTranslator:
    """The offline stand-in, except that its first translator answer is no question at all."""

    name, model = "offline", "offline-bad-first-translator"

    def __init__(self):
        self.inner = OfflineStandIn(OfflineMllm())
        self.translator_prompts: list[Prompt] = []
        self.last_latency_s = 0.0

    def complete(self, prompt):
        if prompt.system == TRANSLATOR_SYSTEM:
            self.translator_prompts.append(prompt)
            if len(self.translator_prompts) == 1:
                return "I will take the door on the left."
        return self.inner.complete(prompt)


def _one_step_run(tmp_path, name, overrides, client=None):
    cfg = RunConfig().with_overrides({"navigation.max_steps": 1, "dialogue.trigger": "repeat",
                                      "dialogue.repeat_count": 1, "dialogue.translator": "mllm", **overrides})
    sim, ep = _sim_robot(cfg)
    hints = ScriptedHints("The goal is on your left, turn left about 40°. Distance to goal: 3.2 m.")
    run_dir = tmp_path / name
    loop, recorder = _loop(cfg, RobotOnly(sim), ep.text, run_dir, hints, goal_distance=None)
    if client is not None:
        from talk2escape.navigation.mllm.factory import make_client

        loop.client = make_client(cfg.mllm, run_dir, offline=client)
    out = loop.run()
    metrics = loop.summary(out)
    recorder.finish(metrics, out.estimate, out.waypoints, out.trigger_points)
    sim.close()
    return out, metrics, run_dir, hints


def test_mllm_translator_runs_through_the_client_and_replays(tmp_path):
    out, metrics, run_dir, hints = _one_step_run(tmp_path, "live", {})
    ex = out.steps[0].exchange
    assert ex["translator"] == "mllm" and metrics["translator_calls"] == 1 and metrics["mllm_calls"] == 1
    assert hints.asked[0][1] == ex["question"] and ex["question"].endswith("which direction should I take?")
    assert ex["question"].startswith("I seem to be going in circles.")
    # replayed from the run folder alone: the same question, no model
    replay, _, _, _ = _one_step_run(tmp_path, "replay", {"mllm.backend": "replay", "mllm.replay_from": str(run_dir)})
    assert replay.steps[0].exchange["question"] == ex["question"]
    assert replay.steps[0].exchange["translator"] == "mllm"


def test_a_rejected_translator_answer_is_re_asked_quoting_why(tmp_path):
    client = BadFirstTranslator()
    out, metrics, run_dir, _ = _one_step_run(tmp_path, "reask", {}, client=client)
    ex = out.steps[0].exchange
    assert len(client.translator_prompts) == 2 and metrics["translator_calls"] == 2
    reask = client.translator_prompts[1].blocks[-1].text
    assert "not a question" in reask and "question only" in reask
    assert client.translator_prompts[1].blocks[-2].text.endswith("I will take the door on the left.")
    assert ex["translator"] == "mllm" and ex["question"].endswith("which direction should I take?")


def test_t2e_run_refuses_a_translator_it_does_not_know_without_a_traceback():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "talk2escape.cli.main", "run", "--set", "dialogue.translator=gpt"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode != 0 and "Traceback" not in out.stderr + out.stdout
    assert "dialogue.translator" in out.stderr + out.stdout
