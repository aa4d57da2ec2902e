"""MLLM layer through a real loopback HTTP server speaking the OpenAI API (and Gemini's).

Every request goes through the real ``openai`` (or ``google-genai``) client over TCP to
``tests/openai_server.py``; nothing about the network is mocked.
"""

from __future__ import annotations

import base64
import json
import socket
import sqlite3

import numpy as np
import pytest
from openai_server import Reply, ScriptedServer

from talk2escape.config import ConfigError, MllmConfig, RunConfig
from talk2escape.navigation.mllm import (
    RUN_CACHE_FILE,
    AnswerCache,
    CachingClient,
    ImageBlock,
    LatencyModel,
    MllmConfigError,
    Prompt,
    ReplayClient,
    ReplayMissError,
    TextBlock,
    ask_validated,
    cache_key,
    make_backend,
    make_client,
    parse_nav_answer,
    prompt_digest,
    redact,
    redact_obj,
)
from talk2escape.navigation.mllm.openai_client import NO_KEY, OpenAIChatClient, is_local_url
from talk2escape.navigation.prompts import build_navgpt_prompt
from talk2escape.perception.prompt_views import grid_view_png

GOOD = {"reasoning": "The door on my left matches the instruction.", "view": 90, "u": 0.42, "v": 0.81}
GOOD2 = {"reasoning": "Keep going through the corridor.", "view": 0, "u": 0.5, "v": 0.7}
CLIENT_TIMEOUT = 0.4


def _png(seed: int) -> bytes:
    rng = np.random.default_rng(seed)
    return grid_view_png(rng.integers(0, 255, (60, 80, 3), dtype=np.uint8))


@pytest.fixture(scope="module")
def pngs() -> dict[int, bytes]:
    return {h: _png(i) for i, h in enumerate((0, 90, 180, 270))}


@pytest.fixture
def nav_prompt(pngs) -> Prompt:
    views = [(h, pngs[h], [f"label{h}"]) for h in (0, 90, 180, 270)]
    return build_navgpt_prompt("Walk past the sofa and stop at the kitchen door.", ["Walked 1.2 m forward."],
                               [("I see a sofa ahead; which way?", "The goal is on your left, turn left about 80°.")],
                               views)


@pytest.fixture
def server():
    with ScriptedServer() as srv:
        yield srv


def _client(srv: ScriptedServer, **kw) -> OpenAIChatClient:
    kw.setdefault("api_key_env", None)
    kw.setdefault("timeout_s", CLIENT_TIMEOUT)
    return OpenAIChatClient("scripted-vlm", base_url=srv.url, **kw)


# ---- the scripted sequence through the real openai client ------------------------------------------
def test_malformed_and_out_of_range_answers_are_reasked_quoting_the_error(server, nav_prompt):
    server.push(Reply.text("Sure! I would go left."),
                Reply.json({"reasoning": "pixel", "view": 90, "u": 212, "v": 0.5}),
                Reply.text("```json\n" + json.dumps(GOOD) + "\n```\nHope that helps."))
    result = ask_validated(_client(server), nav_prompt, parse_nav_answer, max_reasks=2)
    assert result.ok and not result.fallback
    assert result.answer.view == 90 and result.answer.u == pytest.approx(0.42)
    assert result.attempts == 3 and len(result.errors) == 2
    reqs = server.chat_requests
    assert len(reqs) == 3
    assert not any("previous answer was invalid" in t for t in reqs[0].texts())
    second, third = reqs[1].full_text(), reqs[2].full_text()
    assert "Your previous answer was invalid: no JSON object found" in second
    assert "Sure! I would go left." in second and "answer again with JSON only" in second
    assert 'field "u" = 212 is outside [0, 1]' in third
    assert "no JSON object" not in third  # only the latest error is quoted
    # re-asks keep the whole original prompt, images included
    assert reqs[2].images() == reqs[0].images()


def test_timeout_and_http_500_are_resent_unchanged_then_succeed(server, nav_prompt):
    server.push(Reply.timeout(delay_s=CLIENT_TIMEOUT * 4), Reply.error(500, "overloaded"), Reply.json(GOOD))
    result = ask_validated(_client(server), nav_prompt, parse_nav_answer, max_reasks=2)
    assert result.ok and result.attempts == 3
    assert "timed out" in result.errors[0].lower() or "timeout" in result.errors[0].lower()
    assert "500" in result.errors[1]
    reqs = server.chat_requests
    assert len(reqs) == 3
    # the model never saw the failed requests: identical bodies, no error quoted
    assert reqs[0].body == reqs[1].body == reqs[2].body
    assert result.latency_s >= CLIENT_TIMEOUT * 0.9  # the timeout was paid
    assert [a.kind for a in result.history] == ["request_failed", "request_failed", "ok"]


def test_after_the_reasks_the_result_is_a_fallback_not_an_exception(server, nav_prompt):
    server.push(Reply.text("{not json"), Reply.error(500), Reply.timeout(delay_s=CLIENT_TIMEOUT * 4),
                Reply.json(GOOD))  # the good one is never reached
    result = ask_validated(_client(server), nav_prompt, parse_nav_answer, max_reasks=2)
    assert result.answer is None and result.fallback and not result.ok
    assert result.attempts == 3 and len(result.errors) == 3
    assert len(server.chat_requests) == 3 and server.remaining == 1


def test_connection_refused_and_non_json_bodies_count_as_failures(nav_prompt):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    client = OpenAIChatClient("m", base_url=f"http://127.0.0.1:{port}/v1", api_key_env=None, timeout_s=1.0)
    result = ask_validated(client, nav_prompt, parse_nav_answer, max_reasks=1)
    assert result.fallback and result.attempts == 2
    assert all("request failed" in e and "Connection" in e for e in result.errors)
    with ScriptedServer([Reply.raw("<html>bad gateway</html>", 502), Reply.json(GOOD)]) as srv:
        result = ask_validated(_client(srv), nav_prompt, parse_nav_answer, max_reasks=1)
        assert result.ok and result.attempts == 2 and "502" in result.errors[0]


def test_server_receives_images_as_data_urls_and_the_configured_request(server, nav_prompt, pngs):
    server.push(Reply.json(GOOD))
    client = _client(server, temperature=0.3, max_tokens=321)
    client.complete(nav_prompt)
    req = server.chat_requests[0]
    assert req.path == "/v1/chat/completions"
    assert req.body["model"] == "scripted-vlm"
    assert req.body["temperature"] == pytest.approx(0.3) and req.body["max_tokens"] == 321
    urls = req.image_urls()
    assert len(urls) == 4 and all(u.startswith("data:image/png;base64,") for u in urls)
    assert req.images() == [pngs[h] for h in (0, 90, 180, 270)]
    assert req.system() == nav_prompt.system
    # each image is preceded by its caption
    parts = req.user_parts()
    for i, p in enumerate(parts):
        if p["type"] == "image_url":
            assert parts[i - 1]["type"] == "text" and parts[i - 1]["text"].startswith("[image: view")


def test_assistance_block_reaches_the_server_between_history_and_views(server, nav_prompt):
    server.push(Reply.json(GOOD))
    _client(server).complete(nav_prompt)
    parts = server.chat_requests[0].user_parts()
    kinds = [("image" if p["type"] == "image_url" else p["text"].split("\n", 1)[0]) for p in parts]
    hist = kinds.index("## History")
    assist = kinds.index("## Navigation Assistance")
    first_image = kinds.index("image")
    views = next(i for i, k in enumerate(kinds) if k.startswith("## Current views"))
    assert hist < assist < views < first_image
    assert "turn left about 80°" in parts[assist]["text"]


# ---- keys ---------------------------------------------------------------------------------------------
def test_key_is_read_from_the_named_variable_and_never_borrowed(monkeypatch, server, nav_prompt):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-real-openai-secret-0000")
    monkeypatch.setenv("T2E_LOCAL_KEY", "local-secret-key-1234")
    server.push(Reply.json(GOOD), Reply.json(GOOD))
    _client(server, api_key_env="T2E_LOCAL_KEY").complete(nav_prompt)
    _client(server, api_key_env="T2E_UNSET_VARIABLE").complete(nav_prompt)  # a local server needs none
    auth = [r.headers.get("authorization") for r in server.chat_requests]
    assert auth == ["Bearer local-secret-key-1234", f"Bearer {NO_KEY}"]
    assert not any("sk-real-openai-secret" in json.dumps(r.body) for r in server.chat_requests)


def test_remote_server_without_key_is_a_clear_configuration_error(monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    with pytest.raises(MllmConfigError, match="OPENAI_API_KEY"):
        OpenAIChatClient("gpt-4o-mini", base_url="https://api.openai.com/v1", api_key_env="OPENAI_API_KEY")
    # api_key_env "" means: a server without authentication, never send a key
    cfg = MllmConfig(backend="openai", base_url="https://vlm.example.org/v1", api_key_env="")
    assert make_backend(cfg).base_url == "https://vlm.example.org/v1"
    assert is_local_url("http://localhost:11434/v1") and is_local_url("http://192.168.1.7:8000/v1")
    assert not is_local_url("https://generativelanguage.googleapis.com/v1beta/openai/")


def test_redaction_of_key_values(monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-proj-abcdefghijklmnop")
    monkeypatch.setenv("MY_VLLM_KEY", "vllm-secret-value-42")
    monkeypatch.setenv("GOOGLE_API_KEY", "short")  # too short to redact safely
    text = "auth: Bearer sk-proj-abcdefghijklmnop, other vllm-secret-value-42, short"
    assert redact(text) == "auth: Bearer [REDACTED:OPENAI_API_KEY], other vllm-secret-value-42, short"
    assert "vllm-secret-value-42" not in redact(text, extra=["MY_VLLM_KEY"])
    obj = redact_obj({"k": ["x sk-proj-abcdefghijklmnop"], "sk-proj-abcdefghijklmnop": 1})
    assert "sk-proj-abcdefghijklmnop" not in json.dumps(obj)


def test_failed_request_text_is_redacted_before_it_is_journalled(monkeypatch, tmp_path, nav_prompt):
    monkeypatch.setenv("GEMINI_API_KEY", "AIzaSy-very-secret-gemini")

    class Leaky:
        name, model = "openai", "leaky"

        def complete(self, prompt):
            raise RuntimeError("upstream said: invalid key AIzaSy-very-secret-gemini")

    cache = AnswerCache(tmp_path / "c.sqlite")
    result = ask_validated(CachingClient(Leaky(), cache), nav_prompt, parse_nav_answer, max_reasks=0)
    assert result.fallback and "[REDACTED:GEMINI_API_KEY]" in result.errors[0]
    cache.close()
    dump = "\n".join(sqlite3.connect(tmp_path / "c.sqlite").iterdump())
    assert "very-secret" not in dump and "REDACTED" in dump


def test_config_refuses_keys_and_never_contains_one(monkeypatch, tmp_path):
    with pytest.raises(ConfigError, match="api_key_env"):
        RunConfig.from_dict({"mllm": {"api_key_env": "AIzaSyB1234567890"}})
    with pytest.raises(ConfigError):
        RunConfig.from_dict({"mllm": {"api_key": "sk-xyz"}})  # no such field: keys never live in config
    monkeypatch.setenv("OPENAI_API_KEY", "sk-should-not-appear-anywhere")
    cfg = RunConfig().with_overrides({"mllm.backend": "openai", "mllm.api_key_env": "OPENAI_API_KEY"})
    cfg.save(tmp_path)
    assert "sk-should-not-appear" not in (tmp_path / "config.yaml").read_text()


# ---- cache and replay ---------------------------------------------------------------------------------
def test_cache_key_covers_backend_model_temperature_text_and_image_bytes(pngs):
    p = Prompt("sys", (TextBlock("a"), ImageBlock(pngs[0], "v0")))
    base = cache_key("openai", "m", 0.0, p)
    assert base == cache_key("openai", "m", 0.0, Prompt("sys", (TextBlock("a"), ImageBlock(pngs[0], "v0"))))
    variants = [
        cache_key("gemini", "m", 0.0, p), cache_key("openai", "m2", 0.0, p), cache_key("openai", "m", 0.5, p),
        cache_key("openai", "m", 0.0, Prompt("sys", (TextBlock("b"), ImageBlock(pngs[0], "v0")))),
        cache_key("openai", "m", 0.0, Prompt("sys", (TextBlock("a"), ImageBlock(pngs[90], "v0")))),
        cache_key("openai", "m", 0.0, Prompt("sys", (ImageBlock(pngs[0], "v0"), TextBlock("a")))),
        cache_key("openai", "m", 0.0, Prompt("sys2", (TextBlock("a"), ImageBlock(pngs[0], "v0")))),
        cache_key("openai", "m", 0.0, Prompt("sys", (TextBlock("a"), ImageBlock(pngs[0], "v1")))),
    ]
    assert len(set(variants + [base])) == len(variants) + 1
    # length-prefixed: moving text between blocks changes the key
    assert prompt_digest(Prompt("s", (TextBlock("ab"), TextBlock("c")))) != prompt_digest(
        Prompt("s", (TextBlock("a"), TextBlock("bc"))))


def test_caching_client_hits_without_calling_the_server(server, nav_prompt, pngs, tmp_path):
    server.push(Reply.json(GOOD, delay_s=0.05), Reply.json(GOOD2))
    cache = AnswerCache(tmp_path / "cache.sqlite")
    client = CachingClient(_client(server), cache)
    first = client.complete(nav_prompt)
    assert client.last_source == "api" and client.last_latency_s >= 0.05
    recorded_latency = client.last_latency_s
    assert client.complete(nav_prompt) == first and client.last_source == "cache"
    assert client.last_latency_s == pytest.approx(recorded_latency)  # hits report the original latency
    assert len(server.chat_requests) == 1
    other = nav_prompt.extended(ImageBlock(pngs[180], "another image"))
    assert json.loads(client.complete(other)) == GOOD2 and len(server.chat_requests) == 2
    assert client.api_calls == 2 and client.cache_hits == 1 and len(cache) == 2
    hit = cache.get(client.key(nav_prompt), count_hit=False)
    assert hit.model == "scripted-vlm" and hit.backend == "openai" and hit.hits == 1 and hit.created_at > 0
    # a fresh client over the same file starts warm
    warm = CachingClient(_client(server), AnswerCache(tmp_path / "cache.sqlite"))
    assert warm.complete(nav_prompt) == first and len(server.chat_requests) == 2


def test_failed_calls_are_journalled_but_never_cached(server, nav_prompt, tmp_path):
    server.push(Reply.error(500), Reply.json(GOOD))
    cache = AnswerCache(tmp_path / "cache.sqlite")
    result = ask_validated(CachingClient(_client(server), cache), nav_prompt, parse_nav_answer)
    assert result.ok and len(server.chat_requests) == 2  # the error was not served from the cache
    calls = cache.calls()
    assert [c.outcome for c in calls] == ["error", "answer"] and "500" in calls[0].error
    assert len(cache) == 1


def test_replay_reproduces_a_recorded_run_with_zero_server_calls(server, nav_prompt, pngs, tmp_path):
    run = tmp_path / "run1"
    cfg = MllmConfig(backend="openai", model="scripted-vlm", base_url=server.url, timeout_s=CLIENT_TIMEOUT)
    second_prompt = build_navgpt_prompt("Walk past the sofa.", ["Walked 1.2 m forward.", "Turned left."], None,
                                        [(h, pngs[h], []) for h in (0, 90, 180, 270)])
    server.push(Reply.text("hmm"), Reply.json(GOOD),  # step 1: malformed, re-asked
                Reply.timeout(delay_s=CLIENT_TIMEOUT * 4), Reply.json({"reasoning": "done", "stop": True}))
    live = make_client(cfg, run)
    latency = LatencyModel("uniform", uniform_s=(2.0, 8.0), seed=7)
    rec = [ask_validated(live, p, parse_nav_answer, latency=latency) for p in (nav_prompt, second_prompt)]
    live.close()
    assert (run / RUN_CACHE_FILE).is_file()
    n_requests = len(server.chat_requests)
    assert n_requests == 4

    replay = make_client(MllmConfig(backend="replay", replay_from=str(run)), tmp_path / "run2")
    latency = LatencyModel("uniform", uniform_s=(2.0, 8.0), seed=7)
    rep = [ask_validated(replay, p, parse_nav_answer, latency=latency) for p in (nav_prompt, second_prompt)]
    assert len(server.chat_requests) == n_requests  # zero calls
    assert replay.api_calls == 0 and replay.served == 4 and replay.unreplayed == 0
    for a, b in zip(rec, rep):
        assert a.answer == b.answer and a.attempts == b.attempts and a.errors == b.errors
        assert a.latency_s == pytest.approx(b.latency_s) and a.charged_s == pytest.approx(b.charged_s)
    assert rep[1].answer.stop and "timed out" in rep[1].errors[0].lower()
    # the replay run folder is itself replayable
    again = ReplayClient.from_path(tmp_path / "run2")
    assert again.recorded_calls == 4 and again.model == "scripted-vlm"


def test_replay_in_sequence_serves_the_recorded_decisions_whatever_the_views(server, nav_prompt, pngs, tmp_path):
    run = tmp_path / "run1"
    cfg = MllmConfig(backend="openai", model="scripted-vlm", base_url=server.url, timeout_s=CLIENT_TIMEOUT)
    first = {"reasoning": "door on the left", "view": 90, "u": 0.4, "v": 0.7}
    server.push(Reply.json(first), Reply.json({"reasoning": "done", "stop": True}))
    live = make_client(cfg, run)
    second = build_navgpt_prompt("Walk past the sofa and stop at the kitchen door.", ["Walked 1.2 m forward.",
                                 "Turned left."], None, [(h, pngs[h], []) for h in (0, 90, 180, 270)])
    rec = [ask_validated(live, p, parse_nav_answer) for p in (nav_prompt, second)]
    live.close()
    # a re-simulation's camera sees other images: the prompts differ from the recorded ones
    other = build_navgpt_prompt("Walk past the sofa and stop at the kitchen door.", ["Walked 1.1 m forward."], None,
                                [(h, pngs[(h + 90) % 360], []) for h in (0, 90, 180, 270)])
    by_prompt = make_client(MllmConfig(backend="replay", replay_from=str(run)))
    with pytest.raises(ReplayMissError, match="diverged"):
        ask_validated(by_prompt, other, parse_nav_answer)
    in_order = make_client(MllmConfig(backend="replay", replay_from=str(run), replay_order="sequence"))
    rep = [ask_validated(in_order, other, parse_nav_answer) for _ in range(2)]
    assert [a.answer for a in rep] == [a.answer for a in rec]
    assert rep[0].answer.view == 90 and rep[1].answer.stop and in_order.unreplayed == 0
    with pytest.raises(ReplayMissError, match="asks more than the recording answered"):
        in_order.complete(other)


def test_replay_miss_is_a_clear_error(tmp_path, nav_prompt):
    cache = AnswerCache(tmp_path / RUN_CACHE_FILE)
    cache.close()
    replay = ReplayClient.from_path(tmp_path)
    with pytest.raises(ReplayMissError, match="diverged"):
        ask_validated(replay, nav_prompt, parse_nav_answer)
    with pytest.raises(Exception, match="no recorded MLLM cache"):
        ReplayClient.from_path(tmp_path / "missing-run")
    with pytest.raises(MllmConfigError, match="replay_from"):
        make_client(MllmConfig(backend="replay"))


def test_latency_model_modes():
    assert LatencyModel("measured").charge(1.25) == 1.25
    assert LatencyModel("fixed", fixed_s=4.0).charge(0.01) == 4.0
    a, b = LatencyModel("uniform", uniform_s=(2, 8), seed=3), LatencyModel("uniform", uniform_s=(2, 8), seed=3)
    xs = [a.charge(0.0) for _ in range(50)]
    assert xs == [b.charge(0.0) for _ in range(50)] and all(2 <= x <= 8 for x in xs) and len(set(xs)) > 40
    cfg = RunConfig().mllm.latency
    assert LatencyModel.from_config(cfg).mode == "measured"


def test_make_client_caches_into_the_run_folder_and_a_shared_cache(server, nav_prompt, tmp_path):
    shared = tmp_path / "shared.sqlite"
    cfg = MllmConfig(backend="openai", model="scripted-vlm", base_url=server.url, cache=str(shared),
                     timeout_s=CLIENT_TIMEOUT)
    server.push(Reply.json(GOOD))
    c1 = make_client(cfg, tmp_path / "runA")
    c1.complete(nav_prompt)
    c2 = make_client(cfg, tmp_path / "runB")
    c2.complete(nav_prompt)  # hit in the shared cache
    assert len(server.chat_requests) == 1
    for run in ("runA", "runB"):  # each run folder can replay alone
        rc = ReplayClient.from_path(tmp_path / run)
        assert json.loads(rc.complete(nav_prompt)) == GOOD
    with pytest.raises(MllmConfigError, match="offline"):
        make_client(MllmConfig(backend="offline"))


# ---- Gemini through google-genai against the loopback server -------------------------------------------
def test_gemini_request_building_over_loopback(monkeypatch, nav_prompt, pngs):
    pytest.importorskip("google.genai")
    from talk2escape.navigation.mllm.gemini_client import GeminiClient

    monkeypatch.delenv("GEMINI_API_KEY", raising=False)
    monkeypatch.delenv("GOOGLE_API_KEY", raising=False)
    with pytest.raises(MllmConfigError, match="GEMINI_API_KEY"):
        GeminiClient("gemini-test")
    monkeypatch.setenv("GEMINI_API_KEY", "gemini-test-key-0123456789")
    with ScriptedServer([Reply.json(GOOD), Reply.error(503, "unavailable")]) as srv:
        client = GeminiClient("gemini-test", base_url=srv.root, temperature=0.2, max_tokens=512,
                              timeout_s=CLIENT_TIMEOUT)
        result = ask_validated(client, nav_prompt, parse_nav_answer, max_reasks=0)
        assert result.ok and result.answer.view == 90
        req = srv.requests[0]
        assert req.path.endswith("/models/gemini-test:generateContent")
        assert req.headers.get("x-goog-api-key") == "gemini-test-key-0123456789"
        body = req.body
        assert body["systemInstruction"]["parts"][0]["text"] == nav_prompt.system
        gen = body["generationConfig"]
        assert gen["temperature"] == pytest.approx(0.2) and gen["maxOutputTokens"] == 512
        assert gen["responseMimeType"] == "application/json"
        parts = body["contents"][0]["parts"]
        # the SDK sends URL-safe base64 without padding
        images = [base64.urlsafe_b64decode(p["inlineData"]["data"] + "=" * (-len(p["inlineData"]["data"]) % 4))
                  for p in parts if "inlineData" in p]
        assert images == [pngs[h] for h in (0, 90, 180, 270)]
        assert all(p["inlineData"].get("mimeType", p["inlineData"].get("mime_type")) == "image/png"
                   for p in parts if "inlineData" in p)
        texts = [p.get("text", "") for p in parts]
        assert any(t.startswith("## Navigation Assistance") for t in texts)
        failed = ask_validated(client, nav_prompt, parse_nav_answer, max_reasks=0)
        assert failed.fallback and "503" in failed.errors[0]
