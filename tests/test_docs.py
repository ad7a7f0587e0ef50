"""Docs stay true: every repository path the README names exists, every command answers --help."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from xbg.cli.main import COMMANDS, build_parser

ROOT = Path(__file__).resolve().parents[1]


def test_paths_named_in_readme_exist() -> None:
    text = (ROOT / "README.md").read_text()
    named = set(re.findall(r"`((?:src|benchmarks|configs|docs|tests)/[\w./-]+)`", text))
    missing = sorted(p for p in named if not (ROOT / p.rstrip("/")).exists())
    assert not missing, f"README names paths that do not exist: {missing}"


def test_readme_starts_with_the_two_setup_commands() -> None:
    text = (ROOT / "README.md").read_text()
    first_block = text.split("```")[1]
    assert "make demo" in first_block and "make test" in first_block


def test_readme_keeps_every_section_of_the_data_path() -> None:
    """A section rewrite once dropped everything up to the next heading it matched."""
    headings = re.findall(r"^## (.+)$", (ROOT / "README.md").read_text(), flags=re.M)
    expected = ["Quick start", "The data path", "Real robot logs", "The episode dataset", "Training windows",
                "The network and training", "The simulator", "Closed-loop evaluation", "The 30 Hz runtime",
                "Measured performance", "Differences from the reference code", "Development"]
    assert [h for h in headings if h in expected] == expected, headings


def _subcommands() -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return sorted(sub.choices)  # type: ignore[union-attr]


@pytest.mark.parametrize("command", _subcommands())
def test_every_command_answers_help(command: str) -> None:
    out = subprocess.run([sys.executable, "-m", "xbg.cli.main", command, "--help"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "usage:" in out.stdout


def test_every_command_module_is_registered() -> None:
    modules = {p.stem for p in (ROOT / "src/xbg/cli").glob("*.py")} - {"__init__", "main"}
    registered = {m.__name__.rsplit(".", 1)[1] for m in COMMANDS}
    assert modules == registered
