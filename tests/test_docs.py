"""Docs stay true: every path and document they name exists, every safety code the code cites is
catalogued, results are dated by commit, the README stays short, every command answers --help."""

from __future__ import annotations

import re
import subprocess
import sys
from functools import cache
from pathlib import Path

import pytest

from xbg.cli.main import COMMANDS, build_parser

ROOT = Path(__file__).resolve().parents[1]
THIS = Path(__file__).resolve()
README_MAX_LINES = 220
SCANNED = ("README.md", "CHANGELOG.md", "docs", "src", "tests", "benchmarks")
TEXT_SUFFIXES = {".md", ".py", ".yaml", ".yml", ".toml", ".txt", ".cfg"}

# Documents that exist only outside this repository (research notes, design sketches): the
# repository must not send its readers to them. Split so that this file does not name them.
OUTSIDE_DOCS = [
    "reliability" + ".md", "xbg-" + "reference", "behaviour-" + "analysis", "feasibility" + ".md",
    "anchors" + ".md", "anchors" + "-2026", "style-" + "anchors", "lerobot-v3" + ".md", "xbg-paper" + ".tex",
    "architecture" + ".md", "../" + "shared", "shared/" + "reference", "shared/" + "design",
]
WORK_PERIOD = re.compile(r"\bsessions?[\s-]+\d", re.IGNORECASE)
MACHINE_NARRATION = re.compile(r"\bthis machine\b|\bdownloaded here\b|\bthis session\b", re.IGNORECASE)
CODE = re.compile(r"\b(R|FI)-(\d{2})\b")
SCENARIO_LABEL = re.compile(r"""scenario\(["'](R|FI)-?(\d{2})["']\)""")


@cache
def _repo_files() -> tuple[Path, ...]:
    """Tracked and untracked-but-not-ignored files (build outputs such as *.egg-info left out)."""
    try:
        out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True,
                             text=True, check=True).stdout  # fmt: skip
        files = [ROOT / line for line in out.splitlines() if line]
    except (OSError, subprocess.CalledProcessError):
        skip = {".git", ".venv", "__pycache__", ".pytest_cache", ".hypothesis"}
        files = [p for p in ROOT.rglob("*") if not skip & set(p.relative_to(ROOT).parts) and ".egg-info" not in str(p)]
    return tuple(sorted(p for p in files if p.is_file()))


def _scanned(suffixes: set[str] = TEXT_SUFFIXES) -> list[Path]:
    def under(p: Path) -> bool:
        rel = p.relative_to(ROOT)
        return rel.parts[0] in SCANNED or str(rel) in SCANNED

    return [p for p in _repo_files() if under(p) and p.suffix in suffixes and p != THIS]


def _docs() -> list[Path]:
    return [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").rglob("*.md"))]


def _hits(pattern: re.Pattern[str], files: list[Path]) -> list[str]:
    hits = []
    for path in files:
        for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if pattern.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()[:100]}")
    return hits


def test_no_work_period_numbers() -> None:
    """Results are dated by date and commit, not by a running count of work periods."""
    hits = _hits(WORK_PERIOD, _scanned())
    assert not hits, "date these by date and commit instead:\n" + "\n".join(hits)


def test_no_narration_from_a_development_machine() -> None:
    hits = _hits(MACHINE_NARRATION, _docs())
    assert not hits, "say which machine (e.g. 'a 2-core AMD EPYC'):\n" + "\n".join(hits)


def test_no_reference_to_documents_outside_the_repository() -> None:
    pattern = re.compile("|".join(re.escape(name) for name in OUTSIDE_DOCS), re.IGNORECASE)
    hits = _hits(pattern, _scanned())
    assert not hits, "these name documents that are not in the repository:\n" + "\n".join(hits)


def _exists(name: str, base: Path) -> bool:
    name = name.split("#", 1)[0].rstrip("/")
    if not name:
        return True
    candidates = [base / name, ROOT / name]
    if "/" not in name:  # a bare file name: anywhere in the repository
        return any(p.name == name for p in _repo_files()) or any(c.exists() for c in candidates)
    return any(c.exists() for c in candidates)


def test_markdown_links_resolve() -> None:
    link = re.compile(r"\]\(([^)\s]+)\)")
    missing = []
    for path in _docs():
        for target in link.findall(path.read_text()):
            if re.match(r"[a-z]+:", target):  # https:, mailto:
                continue
            if not _exists(target, path.parent):
                missing.append(f"{path.relative_to(ROOT)} -> {target}")
    assert not missing, f"links to files that do not exist: {missing}"


def test_documents_and_paths_named_anywhere_exist() -> None:
    """A `docs/...` path or a `*.md` name in the code, tests or docs is a file of the repository."""
    doc_path = re.compile(r"(?<![\w/.-])((?:docs|src|benchmarks|configs|tests)/[\w./-]*\w)")
    md_name = re.compile(r"(?<![\w/.-])([\w.-]+\.md)\b")
    missing = set()
    for path in _scanned():
        text = path.read_text(errors="replace")
        for name in doc_path.findall(text):
            if name.startswith("docs/") or path.suffix == ".md":
                if not _exists(name, path.parent):
                    missing.add(f"{path.relative_to(ROOT)}: {name}")
        for name in md_name.findall(text):
            if not _exists(name, path.parent):
                missing.add(f"{path.relative_to(ROOT)}: {name}")
    assert not missing, "named but not in the repository:\n" + "\n".join(sorted(missing))


@cache
def _catalogued() -> dict[str, int]:
    """Codes docs/safety.md defines: the first cell of a table row."""
    rows = re.findall(r"^\| ((?:R|FI)-\d{2}) \|", (ROOT / "docs/safety.md").read_text(), flags=re.M)
    return {code: rows.count(code) for code in rows}


def test_every_safety_code_the_code_cites_is_catalogued() -> None:
    cited: dict[str, str] = {}
    for path in _scanned({".py"}):
        text = path.read_text()
        for kind, number in CODE.findall(text) + SCENARIO_LABEL.findall(text):
            cited.setdefault(f"{kind}-{number}", str(path.relative_to(ROOT)))
    assert len(cited) >= 20, f"the code cites only {sorted(cited)}: has the pattern gone stale?"
    missing = {code: where for code, where in cited.items() if code not in _catalogued()}
    assert not missing, f"cited but not defined in docs/safety.md: {missing}"


def test_each_safety_code_is_defined_once() -> None:
    twice = sorted(code for code, n in _catalogued().items() if n > 1)
    assert not twice, f"defined more than once in docs/safety.md: {twice}"


def test_readme_is_short() -> None:
    n = len((ROOT / "README.md").read_text().splitlines())
    assert n <= README_MAX_LINES, f"README has {n} lines (at most {README_MAX_LINES}); move the detail to docs/"


def test_readme_starts_with_the_two_setup_commands() -> None:
    text = (ROOT / "README.md").read_text()
    first_block = text.split("```")[1]
    assert "make demo" in first_block and "make test" in first_block


def test_readme_keeps_its_sections() -> None:
    """A section rewrite once dropped everything up to the next heading it matched."""
    headings = re.findall(r"^## (.+)$", (ROOT / "README.md").read_text(), flags=re.M)
    expected = ["Quick start", "Results", "Commands", "The policy file", "The data path", "Timing", "Safety",
                "Documentation", "Development"]
    assert [h for h in headings if h in expected] == expected, headings


def test_readme_results_are_dated_by_commit() -> None:
    text = (ROOT / "README.md").read_text()
    table = text.split("## Results", 1)[1].split("\n## ", 1)[0]
    rows = [r for r in table.splitlines() if r.startswith("|") and not r.startswith("|---")][1:]
    assert rows, "no results table under ## Results"
    undated = [r for r in rows if not re.search(r"\d{4}-\d{2}-\d{2}, `[0-9a-f]{7,}`", r)]
    assert not undated, f"results without 'date, `commit`': {undated}"


def test_readme_links_every_doc() -> None:
    text = (ROOT / "README.md").read_text()
    unlinked = [p.relative_to(ROOT).as_posix() for p in sorted((ROOT / "docs").glob("*.md"))
                if p.relative_to(ROOT).as_posix() not in text]  # fmt: skip
    assert not unlinked, f"docs the README does not point to: {unlinked}"


def _subcommands() -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return sorted(sub.choices)  # type: ignore[union-attr]


def test_readme_lists_every_command() -> None:
    text = (ROOT / "README.md").read_text()
    missing = [c for c in _subcommands() if f"xbg {c}" not in text]
    assert not missing, f"commands the README does not list: {missing}"


@pytest.mark.parametrize("command", _subcommands())
def test_every_command_answers_help(command: str) -> None:
    out = subprocess.run([sys.executable, "-m", "xbg.cli.main", command, "--help"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "usage:" in out.stdout


def test_every_command_module_is_registered() -> None:
    modules = {p.stem for p in (ROOT / "src/xbg/cli").glob("*.py")} - {"__init__", "main", "arguments"}  # argument types, no command
    registered = {m.__name__.rsplit(".", 1)[1] for m in COMMANDS}
    assert modules == registered
