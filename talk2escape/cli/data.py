"""``t2e data``: procedural houses and R2R-CE-format episodes.

    t2e data build --preset r2r-like --scenes 3 --episodes 20 --out data/r2r
    t2e data build --preset rxr-like --scenes 52 --first-seed 3000 --episodes 260 --split rxr_val_unseen \
        --out talk2escape/assets/episodes/rxr_val_unseen   # the shipped RxR-like split
    t2e data show 7 --out map.png                 # episode 7 of the default dataset
    t2e data show 3 --data data/r2r/val_unseen.json.gz --out map.png
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from talk2escape.cli.common import ConfigOpt, SetOpt, build_config, print_json

app = typer.Typer(no_args_is_help=True)

PRESETS = ("r2r-like", "rxr-like", "default")


@app.command()
def build(
    preset: str = typer.Option("r2r-like", help="r2r-like (6-14 m, 2-4 sentences), rxr-like (10-25 m, "
                                                "fine-grained: a landmark, doorway or turn every ~2 m), or "
                                                "default (the shipped 16-episode set)."),
    scenes: int = typer.Option(3, min=1, help="Number of houses (seeds first-seed .. first-seed+N-1)."),
    episodes: int = typer.Option(20, min=1, help="Episodes in total, spread evenly over the houses."),
    out: Path = typer.Option(..., help="Output folder."),
    first_seed: int = typer.Option(0, min=0, help="Seed of the first house."),
    split: str = typer.Option("val_unseen", help="File name stem: <out>/<split>.json.gz."),
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
) -> None:
    """Generate episodes (+ *_gt.json.gz and config.yaml) in the R2R-CE JSON format."""
    if preset not in PRESETS:
        typer.echo(f"--preset {preset!r}: expected one of {', '.join(PRESETS)}", err=True)
        raise typer.Exit(2)
    cfg = build_config(config, set_)
    from talk2escape.navigation.episodes import gt_path_for, load_episodes
    from talk2escape.sim.worlds.dataset import build_dataset, build_default, instruction_stats

    if preset == "default":
        path = build_default(out)
    else:
        path = build_dataset(out, preset, list(range(first_seed, first_seed + scenes)), episodes, split=split,
                             config=cfg)
    eps = load_episodes(path)
    kinds: dict[str, int] = {}
    for e in eps:
        kinds[e.info.get("kind", "?")] = kinds.get(e.info.get("kind", "?"), 0) + 1
    dists = [e.geodesic_distance or 0.0 for e in eps]
    stats = instruction_stats(eps)
    print_json({
        "episodes": str(path), "gt": str(gt_path_for(path)), "config": str(Path(out) / "config.yaml"),
        "count": len(eps), "scenes": sorted({e.scene_id for e in eps}), "kinds": kinds,
        "geodesic_distance": {"min": round(min(dists), 2), "mean": round(sum(dists) / len(dists), 2),
                              "max": round(max(dists), 2)},
        "instruction_words": {"min": stats["words_min"], "mean": stats["words_mean"], "max": stats["words_max"]},
        "path_length_mean": stats["path_length_mean"], "words_per_metre": stats["words_per_metre"],
    })


@app.command()
def show(
    episode_id: str = typer.Argument(..., help="Episode id (see the file's episode_id fields)."),
    out: Path = typer.Option(Path("map.png"), help="PNG file to write."),
    data: Optional[Path] = typer.Option(None, help="Episode file (.json/.json.gz); default: the shipped set."),
    scale: float = typer.Option(60.0, min=10.0, max=400.0, help="Pixels per metre."),
) -> None:
    """Draw a top-down map of an episode: walls, labelled landmarks, start, goal and reference path."""
    import cv2

    from talk2escape.config import RunConfig
    from talk2escape.navigation.episodes import (
        EpisodeFormatError,
        UnknownSceneError,
        find_episode,
        gt_path_for,
        load_episodes,
        load_gt,
        reference_locations,
    )
    from talk2escape.sim.worlds import world_for_scene
    from talk2escape.sim.worlds.dataset import default_dataset
    from talk2escape.sim.worlds.topdown import draw_map

    path = data or default_dataset()
    try:
        eps = load_episodes(path)
        ep = find_episode(eps, episode_id)
    except (EpisodeFormatError, KeyError) as exc:
        typer.echo(f"{path}: {exc.args[0] if isinstance(exc, KeyError) else exc}", err=True)
        raise typer.Exit(2) from None
    try:
        world = world_for_scene(ep.scene_id)
    except UnknownSceneError as exc:
        typer.echo(f"episode {episode_id}: {exc}", err=True)
        raise typer.Exit(2) from None
    layout = getattr(world, "layout", None)
    if layout is None:
        typer.echo(f"episode {episode_id}: world {ep.scene_id!r} has no floor plan to draw", err=True)
        raise typer.Exit(2)
    gt = None
    gt_file = gt_path_for(path)
    if gt_file.exists():
        try:
            gt = load_gt(gt_file)
        except EpisodeFormatError as exc:
            typer.echo(str(exc), err=True)
            raise typer.Exit(2) from None
    locs = reference_locations(ep, gt) if gt else None
    img = draw_map(layout, ep, locs, scale=scale)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), img):
        typer.echo(f"{out}: could not write the image (use a .png name)", err=True)
        raise typer.Exit(2)
    cfg_written = None
    if not (out.parent / "config.yaml").exists():  # never overwrite a run folder's configuration
        cfg = RunConfig()
        cfg = cfg.model_copy(update={"world": ep.world_config()})
        cfg_written = str(cfg.save(out.parent))
    print_json({"map": str(out), "episode_id": ep.episode_id, "scene_id": ep.scene_id,
                "instruction": ep.text, "info": ep.info, "config": cfg_written})
