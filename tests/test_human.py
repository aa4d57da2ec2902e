import io
import os
import threading
import time

import pytest

from talk2escape.dialogue.human import HumanChannel, ask_human
from talk2escape.dialogue.triggers import make_trigger


@pytest.fixture
def pipe():
    r, w = os.pipe()
    rf = os.fdopen(r, "r")
    wf = os.fdopen(w, "w")
    yield rf, wf
    for f in (rf, wf):
        try:
            f.close()
        except OSError:
            pass


def test_answer_through_a_pipe(pipe):
    rf, wf = pipe
    wf.write("turn left at the door\n")
    wf.flush()
    out = io.StringIO()
    ans = HumanChannel(rf, out, timeout_s=2.0).ask("Which way?", image_paths=["/tmp/v0.png", "/tmp/v90.png"])
    assert ans.status == "answered" and ans.text == "turn left at the door"
    assert 0.0 <= ans.latency_s < 1.5
    text = out.getvalue()
    assert "Robot asks: Which way?" in text and "/tmp/v90.png" in text


def test_answer_arriving_later_is_waited_for_and_latency_measured(pipe):
    rf, wf = pipe

    def later():
        time.sleep(0.3)
        wf.write("go right\n")
        wf.flush()

    threading.Thread(target=later).start()
    ans = HumanChannel(rf, io.StringIO(), timeout_s=3.0).ask("Which way?")
    assert ans.text == "go right"
    assert 0.25 <= ans.latency_s < 2.5


def test_timeout_returns_none_and_says_so(pipe):
    rf, _wf = pipe  # writer stays open: no data, no EOF
    out = io.StringIO()
    t0 = time.monotonic()
    ans = HumanChannel(rf, out).ask("Which way?", timeout_s=0.2)
    assert ans.text is None and ans.status == "timeout" and not ans.answered
    assert 0.15 <= time.monotonic() - t0 < 1.5
    assert ans.latency_s >= 0.15
    assert "no answer within 0.2 s" in out.getvalue()


def test_eof_returns_none_and_says_so(pipe):
    rf, wf = pipe
    wf.close()
    out = io.StringIO()
    ans = HumanChannel(rf, out, timeout_s=5.0).ask("Which way?")
    assert ans.text is None and ans.status == "eof"
    assert "input closed" in out.getvalue()


def test_last_line_without_newline_before_eof_still_counts(pipe):
    rf, wf = pipe
    wf.write("behind you")
    wf.close()
    assert HumanChannel(rf, io.StringIO()).ask("?").text == "behind you"


def test_empty_line_is_no_hint(pipe):
    rf, wf = pipe
    wf.write("\n")
    wf.flush()
    ans = HumanChannel(rf, io.StringIO()).ask("?", timeout_s=1.0)
    assert ans.text is None and ans.status == "empty"


def test_lines_read_ahead_are_kept_for_the_next_question(pipe):
    rf, wf = pipe
    wf.write("n\ny\nturn right about 45 degrees\n")
    wf.flush()
    ch = HumanChannel(rf, io.StringIO(), timeout_s=1.0, intervene_timeout_s=1.0)
    assert ch.poll_intervene(0)[0] is False
    assert ch.poll_intervene(1)[0] is True
    assert ch.ask("Which way?").text == "turn right about 45 degrees"


def test_intervene_poll_defaults_to_no_on_timeout_and_drives_the_human_trigger(pipe):
    rf, wf = pipe
    out = io.StringIO()
    ch = HumanChannel(rf, out, intervene_timeout_s=0.1)
    trig = make_trigger("human", human_poll=ch.poll_intervene)
    d = trig.decide(7, [], [])
    assert d.fire is False and d.kind == "human" and d.latency_s >= 0.05
    assert "[step 7] Intervene?" in out.getvalue() and "[y/N]" in out.getvalue()
    wf.write("Yes\n")
    wf.flush()
    d = trig.decide(8, [], [])
    assert d.fire is True and "human supervisor" in d.reason


def test_streams_without_a_descriptor_use_readline():
    ans = ask_human("Which way?", stdin=io.StringIO("left\n"), stdout=io.StringIO())
    assert ans.text == "left" and ans.status == "answered"
    ans = ask_human("Which way?", stdin=io.StringIO(""), stdout=io.StringIO())
    assert ans.text is None and ans.status == "eof"
