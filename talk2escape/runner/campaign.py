"""Campaigns: many episodes into one folder, resumable, with aggregate metrics.

    DIR/config.yaml            the campaign's configuration (every episode runs with it)
    DIR/ep<ID>/...             one run folder per episode (see runner/recorder.py)
    DIR/summary.json           per-episode metrics and the means (SR, OSR, SPL, NE, TL, nDTW, Count, Rate)

An episode counts as done once its ``metrics.json`` exists; re-running the same command skips done
episodes and re-runs any that died half-way, so a campaign killed mid-way loses at most one episode.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Callable, Sequence

from talk2escape.config import RunConfig
from talk2escape.navigation.episodes import Episode
from talk2escape.navigation.metrics import aggregate


def run_campaign(cfg: RunConfig, episodes: Sequence[Episode], out: Path,
                 progress: Callable[[str], None] | None = None) -> dict:
    from talk2escape.runner.episode import EpisodeRunner

    progress = progress or (lambda m: None)
    out.mkdir(parents=True, exist_ok=True)
    saved = out / "config.yaml"
    if saved.exists():
        previous = RunConfig.load(saved)
        if previous != cfg:
            raise ValueError(f"{saved}: this campaign folder was started with another configuration; "
                             "use a new --out or the same configuration to resume")
    cfg.save(out)
    rows = []
    for i, ep in enumerate(episodes):
        run_dir = out / f"ep{ep.episode_id}"
        done = run_dir / "metrics.json"
        if done.exists():
            progress(f"[{i + 1}/{len(episodes)}] episode {ep.episode_id}: done before, skipped")
        else:
            if run_dir.exists():  # died half-way: start that episode again from scratch
                shutil.rmtree(run_dir)
            progress(f"[{i + 1}/{len(episodes)}] episode {ep.episode_id}: running")
            EpisodeRunner(cfg, ep, run_dir, progress=lambda m, e=ep.episode_id: progress(f"  ep{e} {m}")).run()
        rows.append(json.loads(done.read_text()))
    summary = {"episodes": [r["episode_id"] for r in rows], "mean": aggregate(rows),
               "falls": sum(bool(r.get("fell")) for r in rows),  # episodes ended by a fall (not recovered)
               "falls_total": sum(int(r.get("falls", int(bool(r.get("fell"))))) for r in rows),
               "recoveries": sum(int(r.get("recoveries", 0)) for r in rows), "per_episode": rows}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
