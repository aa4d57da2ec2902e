"""What a person reads at the end of an episode: did it arrive, how far from the goal, what it asked and
what it was told, whether it fell, and where its outputs are and how to open them."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path


def exchanges(run_dir: str | Path) -> list[dict]:
    """The questions the robot asked and the answers it got, in order (from the run's transcript)."""
    path = Path(run_dir) / "transcript.jsonl"
    if not path.exists():
        return []
    found = []
    for line in path.read_text().splitlines():
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue  # a run killed mid-write leaves a torn last line
        ex = record.get("exchange")
        if ex:
            found.append({"step": record.get("step"), "trigger": (record.get("trigger") or {}).get("kind"),
                          "question": ex.get("question", ""), "answer": ex.get("hint", "")})
    return found


def _wrap(label: str, text: str, width: int = 100) -> str:
    return textwrap.fill(text, width=width, initial_indent=f"  {label:<9}", subsequent_indent=" " * 11)


def episode_summary(metrics: dict, run_dir: str | Path | None = None) -> str:
    """A short block of text for the terminal (``t2e run`` prints it last)."""
    run_dir = Path(run_dir or metrics["run_dir"])
    ok = bool(metrics.get("sr"))
    verdict = "REACHED THE GOAL" if ok else "DID NOT REACH THE GOAL"
    lines = [f"episode {metrics['episode_id']}: {verdict}",
             f"  distance to goal {metrics['ne']:.2f} m   steps {metrics['steps']}   questions {metrics['count']}   "
             f"falls {metrics.get('falls', 0)}   path length {metrics.get('tl', 0.0):.1f} m   "
             f"sim time {metrics.get('sim_time_s', 0.0):.0f} s"]
    asked = exchanges(run_dir)
    for ex in asked[:3]:
        lines.append(f"  step {ex['step']} ({ex['trigger']} trigger)")
        lines.append(_wrap("asked", ex["question"]))
        lines.append(_wrap("answer", ex["answer"]))
    if len(asked) > 3:
        lines.append(f"  ... {len(asked) - 3} more in {run_dir / 'transcript.jsonl'}")
    if not asked:
        lines.append("  no question was asked")
    lines += [f"  outputs   {run_dir}/",
              f"    map.png       the paths on the floor plan: open {run_dir / 'map.png'}",
              f"    console       t2e console {run_dir}   (step through views, questions and answers in a browser)",
              f"    Foxglove      open {run_dir / 'log.mcap'} in Foxglove Studio (poses, camera views, dialogue)",
              f"    metrics.json  SR, NE, SPL, nDTW, Count; transcript.jsonl: every prompt and answer"]
    return "\n".join(lines)
