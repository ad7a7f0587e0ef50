"""The command line's one error boundary: what a user can cause ends in one line on stderr and
a documented exit code, never a traceback; ``--debug`` shows the traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from xbg.cli import inspect_cmd
from xbg.cli import main as cli
from xbg.model.checkpoint import save_checkpoint
from xbg.spec.errors import CheckpointError

ROOT = Path(__file__).resolve().parents[2]


def _raising(exc: BaseException) -> object:
    def run(args: object) -> int:
        raise exc

    return run


@pytest.mark.parametrize(("exc", "code", "line"), [
    (CheckpointError("ck/model.safetensors: sha256 does not match the manifest (corrupted)"), 2,
     "xbg inspect: ck/model.safetensors: sha256 does not match the manifest (corrupted)"),
    (FileNotFoundError(2, "No such file or directory", "/nowhere/logs"), 1,
     "xbg inspect: /nowhere/logs: No such file or directory"),
    (OSError(28, "No space left on device"), 1, "xbg inspect: No space left on device"),
    (KeyboardInterrupt(), 130, "xbg inspect: interrupted"),
])  # fmt: skip
def test_user_errors_are_one_line_and_a_documented_exit_code(exc: BaseException, code: int, line: str,
                                                              monkeypatch: pytest.MonkeyPatch,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(inspect_cmd, "run", _raising(exc))  # what ``add_parser`` registers as ``func``
    assert cli.main(["inspect", "x"]) == code and code in cli.EXIT_CODES
    assert capsys.readouterr().err == line + "\n"


def test_debug_shows_the_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(inspect_cmd, "run", _raising(CheckpointError("bad")))
    with pytest.raises(CheckpointError, match="bad"):
        cli.main(["--debug", "inspect", "x"])


def test_a_missing_log_folder_is_one_line_in_a_real_process(tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "xbg.cli.main", "ingest", str(tmp_path / "nowhere"), str(tmp_path / "ds")],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)  # fmt: skip
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines() == [f"xbg ingest: {tmp_path / 'nowhere'}: No such file or directory"]


def test_a_reader_that_goes_away_ends_the_command_quietly(tmp_path: Path) -> None:
    """``xbg ... | head``: the pipe closes early; exit 141, nothing on stderr."""
    code = ("import sys, xbg.cli.main as m, xbg.cli.inspect_cmd as c\n"
            "def run(args):\n    while True:\n        print('x' * 1000)\n"
            "c.run = run\nsys.exit(m.main(['inspect', 'x']))\n")  # fmt: skip
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    assert child.stdout is not None
    child.stdout.read(10)
    child.stdout.close()
    _, err = child.communicate(timeout=60)
    assert child.returncode == 141 and err.decode() == ""


def test_eval_refuses_a_corrupt_candidate_before_any_trial(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Every candidate is loaded before the first trial: a corrupt ``epoch_1`` is one line, at once."""
    import numpy as np

    from xbg.dataset.stats import NormStats
    from xbg.model.config import model_preset
    from xbg.model.xbg_net import XBGNet
    from xbg.spec.robot import ICUB_SIM

    model = XBGNet(model_preset("small", variant="depth", image_size=32, hidden=8, depth_channels=(2,) * 7))
    n = ICUB_SIM.state_dim
    stats = NormStats(names=ICUB_SIM.state_names, mean=np.zeros(n), std=np.ones(n), n_frames=1, episodes=("a",))
    for epoch in (0, 1):
        save_checkpoint(tmp_path / "run" / f"epoch_{epoch}", model, stats=stats, spec=ICUB_SIM, epoch=epoch,
                        train_episodes=["a"], val_episodes=["b"], summary={})  # fmt: skip
    weights = tmp_path / "run" / "epoch_1" / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:-8])
    assert cli.main(["eval", "--checkpoint", str(tmp_path / "run"), "--trials", "1", "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"xbg eval: {weights}") and not (tmp_path / "e").exists()


@pytest.mark.parametrize("value", [None, ""])
def test_rendering_is_headless_unless_a_backend_is_chosen(value: str | None, tmp_path: Path) -> None:
    """Building the parser imports mujoco, which picks its GL backend then: ``main`` must have
    set EGL before, where MUJOCO_GL is unset or empty (GLFW needs a display)."""
    import os

    pytest.importorskip("mujoco")
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"} | ({} if value is None else {"MUJOCO_GL": value})
    code = ("import sys, xbg.cli.main as m\n"
            f"m.main(['inspect', {str(tmp_path / 'none')!r}])\n"
            "import mujoco\nprint(mujoco.GLContext.__module__)\n")  # fmt: skip
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT, env=env)
    assert done.stdout.strip().splitlines()[-1] == "mujoco.egl", done.stderr
