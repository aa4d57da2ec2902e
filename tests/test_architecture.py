"""The package's import rules (docs/architecture.md), checked on the source: layers below, jobs above,
arrows one way. Reads every module's imports with ``ast`` (no import runs), so a rule broken anywhere,
even inside a function, fails here."""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "talk2escape"
LAYERS = ("robot", "sim", "control", "perception", "navigation", "dialogue")
BASE = ("config",) + LAYERS  # everything below the jobs
JOBS = ("mission", "campaign", "tuning", "console", "validation")
TOP = ("cli", "bench")
MAX_LINES = 700

# (importer, imported): the arrows that must not exist
FORBIDDEN = {
    "robot": {"control", "perception", "navigation", "dialogue", "sim"},
    "control": {"sim"},
    "perception": {"sim"},
    "navigation": {"sim", "dialogue"},
}


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    """The talk2escape modules ``path`` imports (absolute and relative), as dotted names."""
    tree = ast.parse(path.read_text(), filename=str(path))
    me = _module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "talk2escape")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "talk2escape":
                continue
            found.add(mod)
            for a in node.names:  # `from talk2escape.sim import robot` imports a module
                if (ROOT.parent / Path(*(mod + "." + a.name).split("."))).with_suffix(".py").exists():
                    found.add(mod + "." + a.name)
    return found


MODULES = {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}
GRAPH = {name: _imports(path) for name, path in MODULES.items()}


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _violations(rule) -> list[str]:
    return sorted(f"{a} imports {b}" for a, targets in GRAPH.items() for b in targets if rule(_part(a), _part(b)))


def test_layers_import_only_downward():
    bad = _violations(lambda a, b: b in FORBIDDEN.get(a, ()))
    assert not bad, "layer rule broken:\n" + "\n".join(bad)


def test_nothing_below_the_jobs_imports_a_job():
    bad = _violations(lambda a, b: a in BASE and b in JOBS + TOP)
    assert not bad, "a layer imports a job:\n" + "\n".join(bad)


def test_jobs_do_not_import_the_command_line_or_benchmarks():
    bad = _violations(lambda a, b: a in JOBS and b in TOP)
    assert not bad, "a job imports cli/ or bench/:\n" + "\n".join(bad)


def test_every_folder_is_a_layer_or_a_job():
    folders = {p.name for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert folders <= set(LAYERS + JOBS + TOP), f"unplaced packages: {sorted(folders - set(LAYERS + JOBS + TOP))}"


def _resolve(target: str) -> str | None:
    """The module a dotted import lands in (a package's __init__ or the module itself)."""
    while target and target not in MODULES:
        target = target.rpartition(".")[0]
    return target or None


def test_no_import_cycle_between_modules():
    edges = defaultdict(set)
    for a, targets in GRAPH.items():
        for t in targets:
            b = _resolve(t)
            # a package's __init__ re-exporting its own modules is not a cycle a reader has to follow
            if b and b != a and not a.startswith(b + ".") and not b.startswith(a + "."):
                edges[a].add(b)
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges[node]):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = 2

    for node in sorted(MODULES):
        if node not in state:
            visit(node)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_no_module_is_too_long_to_read():
    long = {str(p.relative_to(ROOT.parent)): n for p in MODULES.values() if (n := p.read_text().count("\n")) > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines (split them by what their parts do): {long}"
