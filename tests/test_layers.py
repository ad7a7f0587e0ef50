"""The import contract: which package of ``xbg`` may import which.

Every module under ``src/xbg`` is parsed with ``ast``; every import counts, at module level,
inside functions or under ``TYPE_CHECKING`` alike (``import xbg.x``, ``from xbg.x import``,
``from xbg import x`` and relative imports), since each is a dependency of meaning. An edge
outside ``ALLOWED`` fails the test naming the file, the line and the edge.

    python tests/test_layers.py   # prints the package -> package edges the code has today
"""

from __future__ import annotations

import ast
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
ROOT = "xbg"  # ``xbg/__init__.py``: the version only; any package may import it

ALLOWED: dict[str, frozenset[str]] = {
    "spec": frozenset(),
    "dataset": frozenset({"spec"}),
    "ingest": frozenset({"spec", "dataset"}),
    "windows": frozenset({"spec", "dataset"}),
    "model": frozenset({"spec", "dataset"}),
    "sim": frozenset({"spec", "dataset", "ingest"}),
    "lerobot": frozenset({"spec", "dataset", "ingest"}),
    "remote": frozenset({"spec"}),
    "train": frozenset({"spec", "dataset", "windows", "model"}),
    "runtime": frozenset({"spec", "dataset", "windows", "model", "sim"}),
    "evaluate": frozenset({"spec", "dataset", "runtime", "sim", "remote"}),
    "demo": frozenset({"spec", "dataset", "model", "sim", "train", "runtime", "evaluate"}),
    "cli": frozenset({"spec", "dataset", "ingest", "lerobot", "remote", "windows", "model", "sim", "train", "runtime", "evaluate", "demo"}),
}
"""Package -> the packages it may import: the edges the code has, no more. Beyond the design's
layering (spec <- dataset <- {ingest, sim, windows}; ingest <- lerobot (a LeRobot import reports
as an ingest does); spec <- model; {windows, model, dataset}
<- train; {model, spec, dataset} <- runtime; {runtime, sim, ...} <- evaluate; cli and demo on
top) it holds three sideways edges, none closing a cycle: model -> dataset (normalisation
statistics and atomic file writes), sim -> ingest (``sim.blf_export`` writes robot-logger
recordings with ingest's writer) and runtime -> windows (the runner's ``WindowConfig``)."""

ONLY_FROM: dict[tuple[str, str], frozenset[str]] = {
    ("runtime", "sim"): frozenset({"xbg/runtime/sim_backend.py"}),
}
"""Edges allowed from these modules only (paths relative to ``src``)."""


@dataclass(frozen=True, kw_only=True)
class Edge:
    path: str  # relative to src, e.g. "xbg/sim/env.py"
    line: int
    source: str  # the importing package
    target: str  # the imported package (ROOT for ``xbg`` itself)
    imported: str  # the module as imported, e.g. "xbg.runtime.loop"


def package_of(path: str) -> str:
    """``xbg/sim/env.py`` -> "sim"; ``xbg/demo.py`` -> "demo"; ``xbg/__init__.py`` -> ROOT."""
    parts = Path(path).with_suffix("").parts
    if len(parts) == 2:
        return ROOT if parts[1] == "__init__" else parts[1]
    return parts[1]


def imports(path: str, text: str) -> list[Edge]:
    """Every import of an ``xbg`` package other than the module's own in ``text``, the
    source of the module at ``path`` (relative to src)."""
    parts = list(Path(path).with_suffix("").parts)
    package_parts = parts[:-1]  # the package a relative import starts from
    source = package_of(path)
    found: list[Edge] = []
    for node in ast.walk(ast.parse(text, filename=path)):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package_parts[: len(package_parts) - (node.level - 1)]
                base = ".".join([*up, *([node.module] if node.module else [])])
            # ``from xbg import sim`` imports the package xbg.sim
            names = [f"{base}.{alias.name}" for alias in node.names] if base == ROOT else [base]
        for name in names:
            dotted = name.split(".")
            if dotted[0] != ROOT:
                continue
            # ``xbg`` itself or one of its dunder names (``from xbg import __version__``)
            target = ROOT if len(dotted) == 1 or dotted[1].startswith("__") else dotted[1]
            if target != source:
                found.append(Edge(path=path, line=node.lineno, source=source, target=target, imported=name))
    return found


def violations(edges: list[Edge]) -> list[str]:
    """``"PATH:LINE: SOURCE -> TARGET (imports MODULE)"`` for each edge the contract forbids."""
    bad = []
    for e in edges:
        if e.target == ROOT and e.source != ROOT:
            continue
        allowed = e.target in ALLOWED.get(e.source, frozenset())
        only = ONLY_FROM.get((e.source, e.target))
        if not allowed or (only is not None and e.path not in only):
            why = f"only {', '.join(sorted(only))} may" if allowed and only else "not allowed"
            bad.append(f"src/{e.path}:{e.line}: {e.source} -> {e.target} (imports {e.imported}; {why})")
    return bad


def measured_edges() -> list[Edge]:
    edges = []
    for file in sorted((SRC / ROOT).rglob("*.py")):
        rel = file.relative_to(SRC).as_posix()
        edges += imports(rel, file.read_text(encoding="utf-8"))
    return edges


def test_every_import_follows_the_layering() -> None:
    edges = measured_edges()
    assert len(edges) > 100  # the walk found the code
    bad = violations(edges)
    assert not bad, "forbidden imports:\n" + "\n".join(bad)


def test_every_package_has_a_place_and_the_root_imports_none() -> None:
    packages = {p.name for p in (SRC / ROOT).iterdir() if (p / "__init__.py").exists()}
    modules = {p.stem for p in (SRC / ROOT).glob("*.py") if p.stem != "__init__"}
    assert packages | modules == set(ALLOWED), "place each new package in ALLOWED"
    assert not imports("xbg/__init__.py", (SRC / ROOT / "__init__.py").read_text(encoding="utf-8"))


def test_the_allowed_graph_points_one_way() -> None:
    # Nothing imports cli or demo but the layer above, and no chain of edges returns to its start.
    assert all("cli" not in targets for targets in ALLOWED.values())
    assert [p for p, targets in ALLOWED.items() if "demo" in targets] == ["cli"]
    assert all(t in ALLOWED for targets in ALLOWED.values() for t in targets)
    order: list[str] = []  # Kahn's algorithm: every package once its imports are placed
    remaining = dict(ALLOWED)
    while remaining:
        ready = [p for p, targets in remaining.items() if targets <= set(order)]
        assert ready, f"a cycle among {sorted(remaining)}"
        order += sorted(ready)
        for p in ready:
            del remaining[p]
    assert order[0] == "spec" and order[-1] == "cli"


def test_a_forbidden_import_is_named_with_its_file_line_and_edge() -> None:
    sim_reaching_up = "import numpy as np\n\n\ndef rollout():\n    from xbg.runtime.loop import run_loop\n    return run_loop\n"
    assert violations(imports("xbg/sim/fake.py", sim_reaching_up)) == [
        "src/xbg/sim/fake.py:5: sim -> runtime (imports xbg.runtime.loop; not allowed)"
    ]
    # Relative, plain and from-the-root forms are caught too; the module's own package is not an edge.
    spec_relative = "from ..sim import env\nfrom . import robot\nimport xbg.model.config\nfrom xbg import train, __version__\n"
    assert [(e.target, e.line) for e in imports("xbg/spec/fake.py", spec_relative)] == [
        ("sim", 1), ("model", 3), ("train", 4), (ROOT, 4)
    ]  # fmt: skip
    assert len(violations(imports("xbg/spec/fake.py", spec_relative))) == 3
    # A package the contract does not place is no exception.
    assert violations(imports("xbg/cli/fake.py", "import xbg.plugins.extra\n")) == [
        "src/xbg/cli/fake.py:1: cli -> plugins (imports xbg.plugins.extra; not allowed)"
    ]
    # The runtime reaches the simulator through its sim backend only.
    backend = "from xbg.sim.env import SimEnv\n"
    assert violations(imports("xbg/runtime/sim_backend.py", backend)) == []
    assert violations(imports("xbg/runtime/loop.py", backend)) == [
        "src/xbg/runtime/loop.py:1: runtime -> sim (imports xbg.sim.env; only xbg/runtime/sim_backend.py may)"
    ]


if __name__ == "__main__":
    graph: dict[str, set[str]] = defaultdict(set)
    for edge in measured_edges():
        graph[edge.source].add(edge.target)
    for package in sorted(graph):
        print(f"{package} -> {', '.join(sorted(graph[package]))}")
