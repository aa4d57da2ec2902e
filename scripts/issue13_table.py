"""Issue 13's campaign table: per condition SR, OSR, NE, SPL, Count per episode and falls, paired against the
no-dialogue condition of the same agent on the episodes both have finished (partial campaigns included).

    python scripts/issue13_table.py NONE_GRID DEVIATION_GRID [...]   (grid or campaign folders)
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import yaml


def conditions(folder: Path):
    grid = folder / "grid.json"
    if grid.exists():
        for c in json.loads(grid.read_text())["conditions"]:
            yield folder / c["name"]
    elif (folder / "config.yaml").exists():
        yield folder
    else:  # a grid still running (grid.json comes at the end)
        yield from sorted(p.parent for p in folder.glob("*/config.yaml"))


def load(folder: Path) -> tuple[dict, dict]:
    cfg = yaml.safe_load((folder / "config.yaml").read_text())
    rows = {}
    for m in sorted(folder.glob("ep*/metrics.json")):
        d = json.loads(m.read_text())
        if d.get("status") == "ok":
            rows[str(d["episode_id"])] = d
    return cfg, rows


def main(folders: list[str]) -> None:
    conds = []
    for f in folders:
        for c in conditions(Path(f)):
            cfg, rows = load(c)
            d = cfg["dialogue"]
            conds.append((cfg["navigation"]["agent"], d["trigger"], d["oracle"] if d["trigger"] != "none" else "-", rows, c))
    print("| agent | trigger | oracle | episodes | SR | OSR | NE (m) | SPL | Count/ep | episodes with a fall (falls, unrecovered) | ΔSR vs none, paired (n) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for agent, trig, oracle, rows, c in sorted(conds, key=lambda t: (t[0], t[1] != "none", t[2])):
        if not rows:
            print(f"| {agent} | {trig} | {oracle} | 0 | | | | | | | |")
            continue
        n = len(rows)
        mean = lambda k: sum(float(r[k]) for r in rows.values()) / n
        falls = sum(int(r.get("falls", 0)) for r in rows.values())
        fell_eps = sum(1 for r in rows.values() if int(r.get("falls", 0)) > 0)
        unrec = sum(1 for r in rows.values() if r.get("fell"))
        paired = ""
        base = next((b for a, t, _, b, _ in conds if a == agent and t == "none"), None)
        if trig != "none" and base:
            ids = sorted(set(base) & set(rows), key=lambda i: int(i) if i.isdigit() else i)
            if ids:
                dsr = sum(float(rows[i]["sr"]) - float(base[i]["sr"]) for i in ids) / len(ids)
                paired = f"{100 * dsr:+.1f} pts ({len(ids)})"
        print(f"| {agent} | {trig} | {oracle} | {n} ({','.join(sorted(rows, key=lambda i: int(i) if i.isdigit() else i))}) | "
              f"{mean('sr'):.3f} | {mean('osr'):.3f} | {mean('ne'):.2f} | {mean('spl'):.3f} | {mean('count'):.2f} | "
              f"{fell_eps} ({falls}, {unrec}) | {paired} |")


if __name__ == "__main__":
    main(sys.argv[1:])
