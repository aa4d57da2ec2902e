"""t2e report: table values are the episode means, CIs contain them, unpaired episode sets are refused."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from talk2escape.cli.main import app
from talk2escape.config import RunConfig
from talk2escape.campaign.report import ReportError, bootstrap_ci, build_report, write_report

BASE = {"ne": 0.0, "osr": 0.0, "sr": 0.0, "spl": 0.0, "tl": 5.0, "ndtw": 0.5, "sdtw": 0.0, "count": 0, "rate": 0.0}


def _campaign(folder, trigger, rows, oracle="euclidean"):
    cfg = RunConfig().with_overrides({"dialogue.trigger": trigger, "navigation.agent": "mapgpt",
                                      "dialogue.oracle": oracle})
    cfg.save(folder)
    for eid, values in rows.items():
        d = folder / f"ep{eid}"
        d.mkdir(parents=True)
        (d / "metrics.json").write_text(json.dumps({**BASE, **values, "episode_id": eid, "status": "ok"}))
    return folder


@pytest.fixture
def two(tmp_path):
    none = _campaign(tmp_path / "none", "none", {1: {"sr": 0, "spl": 0.0, "ne": 4.0},
                                                 2: {"sr": 1, "spl": 0.8, "ne": 1.0},
                                                 3: {"sr": 0, "spl": 0.0, "ne": 6.0}})
    dev = _campaign(tmp_path / "dev", "deviation", {1: {"sr": 1, "spl": 0.5, "ne": 0.5, "count": 2, "rate": 0.2},
                                                    2: {"sr": 1, "spl": 0.7, "ne": 1.5, "count": 1, "rate": 0.1},
                                                    3: {"sr": 0, "spl": 0.0, "ne": 5.0, "count": 3, "rate": 0.3}})
    return none, dev


def test_means_cis_and_paired_differences(two, tmp_path):
    rep = build_report(list(two))
    (g,) = rep["groups"]
    none, dev = g["conditions"]
    assert none["trigger"] == "none" and dev["trigger"] == "deviation"
    assert dev["metrics"]["sr"]["mean"] == pytest.approx(2 / 3)
    assert dev["metrics"]["spl"]["mean"] == pytest.approx(0.4)
    assert none["metrics"]["ne"]["mean"] == pytest.approx(11 / 3)
    assert dev["metrics"]["rate"]["mean"] == pytest.approx(0.2)
    for c in (none, dev):
        for s in c["metrics"].values():
            assert s["ci95"][0] <= s["mean"] <= s["ci95"][1]
    p = dev["paired_vs_no_dialogue"]["sr"]
    assert p["mean"] == pytest.approx(1 / 3) and p["ci95"][0] <= p["mean"] <= p["ci95"][1]
    assert dev["paired_sr_change"] == {"1": 1.0, "2": 0.0, "3": 0.0}

    out = tmp_path / "report"
    result = CliRunner().invoke(app, ["report", *map(str, two), "--out", str(out)])
    assert result.exit_code == 0, result.output
    for f in ("report.md", "table1.csv", "table3_0.csv", "report.json", "fig_triggers.png", "fig_paired_sr.png"):
        assert (out / f).stat().st_size > 0
    rows = list(csv.reader(open(out / "table1.csv")))
    assert rows[0][2:4] == ["NE", "OSR"] and rows[2][4].startswith("0.667 [")


def test_bootstrap_ci_of_a_constant_is_the_constant():
    assert bootstrap_ci(np.full(5, 0.3)) == pytest.approx((0.3, 0.3))


def test_mismatched_episode_sets_are_refused(two, tmp_path):
    none, _ = two
    other = _campaign(tmp_path / "rep", "repeat", {1: {"sr": 1}, 2: {"sr": 0}, 4: {"sr": 1}})
    with pytest.raises(ReportError, match=r"missing in .*rep: \['3'\]; missing in .*none: \['4'\]"):
        build_report([none, other])
    result = CliRunner().invoke(app, ["report", str(none), str(other), "--out", str(tmp_path / "r")])
    assert result.exit_code == 2 and "episode sets differ" in result.output


def test_the_no_dialogue_campaign_is_the_baseline_of_every_oracle(two, tmp_path):
    none, dev = two
    geo = _campaign(tmp_path / "geo", "deviation", {1: {"sr": 1}, 2: {"sr": 1}, 3: {"sr": 1}}, oracle="geodesic")
    rep = build_report([none, dev, geo])
    by_oracle = {g["oracle"]: g for g in rep["groups"]}
    assert set(by_oracle) == {"euclidean", "geodesic"}
    base, cond = by_oracle["geodesic"]["conditions"]
    assert base["trigger"] == "none" and base["folder"] == str(none)
    assert cond["paired_vs_no_dialogue"]["sr"]["mean"] == pytest.approx(2 / 3)


def _condition(folder, overrides, srs, scene="t2e/house_s0100"):
    cfg = RunConfig().with_overrides({"dialogue.oracle": "geodesic", **overrides})
    cfg.save(folder)
    for eid, sr in srs.items():
        d = folder / f"ep{eid}"
        d.mkdir(parents=True)
        (d / "metrics.json").write_text(json.dumps({**BASE, "sr": sr, "spl": 0.5 * sr, "episode_id": eid,
                                                    "scene_id": scene, "status": "ok"}))
    return folder


def test_the_paper_tables_and_the_periodic_k_figure(tmp_path):
    from talk2escape.navigation.episodes import load_episodes, shipped_split_path

    first = load_episodes(shipped_split_path("val_unseen"))[:4]  # the split is read off the episodes
    ids = [e.episode_id for e in first]

    def srs(*values):
        return dict(zip(ids, values))

    folders = []
    for agent in ("navgpt", "gta"):
        folders.append(_condition(tmp_path / f"{agent}_none", {"navigation.agent": agent, "dialogue.trigger": "none"},
                                  srs(0, 0, 1, 0), first[0].scene_id))
        folders.append(_condition(tmp_path / f"{agent}_dev", {"navigation.agent": agent,
                                                              "dialogue.trigger": "deviation"},
                                  srs(1, 0, 1, 1), first[0].scene_id))
        for k, values in ((1, (1, 0, 1, 0)), (5, (1, 1, 1, 1))):
            folders.append(_condition(tmp_path / f"{agent}_p{k}", {"navigation.agent": agent,
                                                                   "dialogue.trigger": "periodic",
                                                                   "dialogue.periodic_every": k},
                                      srs(*values), first[0].scene_id))
    folders.append(_condition(tmp_path / "navgpt_cot", {"navigation.agent": "navgpt", "dialogue.trigger": "none",
                                                         "navigation.reasoning": "cot"}, srs(0, 1, 1, 0),
                              first[0].scene_id))
    # the episodes' houses decide the split: the same ids in another house are no shipped split's
    for f in folders:
        for m in f.glob("ep*/metrics.json"):
            d = json.loads(m.read_text())
            d["scene_id"] = next(e.scene_id for e in first if e.episode_id == d["episode_id"])
            m.write_text(json.dumps(d))
    from talk2escape.campaign.paper import paper_tables

    out = tmp_path / "report"
    write_report(folders, out, sections=(paper_tables,))
    page = (out / "report.md").read_text()
    assert "Table 1: R2R-CE (val_unseen)" in page and "T2E (deviation) + GTA" in page
    assert "Table 2: passive Chain-of-Thought against dialogue" in page and "NavGPT + CoT" in page
    assert "Table 3: triggers on the GTA-style agent" in page and "periodic k=5" in page
    assert (out / "fig_periodic_k.png").stat().st_size > 1000
    tex = (out / "paper.tex").read_text()
    assert r"\begin{tabular}" in tex and "R2R-CE" in tex
    # SR 50 % for GTA at k=1 and 100 % at k=5, as the rows were written
    row = [line for line in page.splitlines() if line.startswith("| GTA |")][-1]  # the periodic-k table's
    assert "50.0 [" in row and "100.0 [" in row


def test_the_periodic_k_figure_gives_a_single_episode_an_honest_interval():
    """A bootstrap over one episode has no width; the figure's SR interval is Wilson's score interval."""
    from talk2escape.campaign.paper import wilson_interval

    lo, hi = wilson_interval(0, 1)
    assert lo == 0.0 and abs(hi - 0.7935) < 1e-3
    lo, hi = wilson_interval(1, 1)
    assert abs(lo - 0.2065) < 1e-3 and hi == 1.0
    lo, hi = wilson_interval(5, 10)
    assert abs(lo - 0.2366) < 1e-3 and abs(hi - 0.7634) < 1e-3


def test_deployment_campaigns_make_the_deploy_side_table_and_stay_out_of_the_simulated_ones(tmp_path):
    """A deployment campaign's folder (t2e validate --campaign without --calibrated: a deployment.json naming the
    bridge's reality) is a group of its own: its rows go to the deploy-side table, not to Table 1 or 3."""
    from talk2escape.campaign.paper import deploy_table, table1, table3

    sims, deployed = [], []
    for trigger, srs in (("none", (0, 1)), ("deviation", (1, 1))):
        sims.append(_condition(tmp_path / f"sim_{trigger}", {"navigation.agent": "gta", "dialogue.trigger": trigger},
                               dict(zip(("1", "2"), srs))))
        d = _condition(tmp_path / f"dep_{trigger}", {"navigation.agent": "gta", "dialogue.trigger": trigger},
                       dict(zip(("1", "2"), srs[::-1])))
        (d / "deployment.json").write_text(json.dumps({"reality": "random_2_robot.yaml", "max_steps": 12}))
        deployed.append(d)
    rep = build_report(sims + deployed)
    assert sorted(g["where"] for g in rep["groups"]) == ["deployed: random_2_robot.yaml", "simulation"]
    rows = deploy_table(rep)
    assert [r[0] for r in rows[1:]] == ["GTA", "T2E (deviation) + GTA"]
    assert all(r[1] == "random_2_robot.yaml" and r[3] == "2" for r in rows[1:])
    assert sum(len(r) - 1 for r in table1(rep).values()) and all(
        "deployed" not in cell for r in sum(table1(rep).values(), []) for cell in r)
    assert table3(rep)[1] == ["episodes", "2", "2"]
    # the deployed GTA without dialogue: SR (1 + 0) / 2 in the table's per cent
    assert rows[1][6].startswith("50.0 [")
    assert deploy_table(build_report(sims)) is None
