"""Weight averaging: the exact mean, refused mismatches, a loadable checkpoint, the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from xbg.cli.main import main
from xbg.dataset.stats import NormStats
from xbg.model.averaging import average_checkpoints, average_state
from xbg.model.checkpoint import load_checkpoint, save_checkpoint
from xbg.model.config import model_preset
from xbg.model.xbg_net import XBGNet
from xbg.spec.errors import CheckpointError
from xbg.spec.robot import ERGOCUB


def _stats(scale: float = 1.0) -> NormStats:
    n = ERGOCUB.state_dim
    return NormStats(names=ERGOCUB.state_names, mean=np.zeros(n), std=np.full(n, scale), n_frames=10, episodes=("ep0",))


def _save(path: Path, seed: int, *, stats: NormStats | None = None) -> tuple[XBGNet, Path]:
    torch.manual_seed(seed)
    model = XBGNet(model_preset("small", variant="depth"))
    saved = save_checkpoint(path, model, stats=stats or _stats(), spec=ERGOCUB, epoch=seed, train_episodes=["ep0"],
                            val_episodes=["ep1"], summary={"val_loss": 0.1 * seed})  # fmt: skip
    return model, saved


def test_the_mean_is_exact_and_keeps_dtypes() -> None:
    states = [{"w": torch.full((2, 3), float(v)), "h": torch.tensor([1.0, 2.0], dtype=torch.bfloat16) * v,
               "n": torch.tensor(7)} for v in (1, 2, 6)]  # fmt: skip
    mean = average_state(states)
    assert torch.equal(mean["w"], torch.full((2, 3), 3.0))
    assert mean["h"].dtype == torch.bfloat16 and torch.equal(mean["h"], torch.tensor([3.0, 6.0], dtype=torch.bfloat16))
    assert mean["n"].dtype == torch.int64 and int(mean["n"]) == 7
    assert torch.equal(average_state(states[:1])["w"], states[0]["w"])


@pytest.mark.parametrize(("other", "match"), [
    ({"w": torch.zeros(2, 3)}, "tensors differ"),
    ({"w": torch.zeros(3, 2), "n": torch.tensor(7)}, r"'w' is torch.float32\(3, 2\)"),
    ({"w": torch.zeros(2, 3), "n": torch.tensor(8)}, "non-float tensor 'n'"),
])  # fmt: skip
def test_states_that_do_not_match_are_refused_by_name(other: dict[str, torch.Tensor], match: str) -> None:
    first = {"w": torch.ones(2, 3), "n": torch.tensor(7)}
    with pytest.raises(CheckpointError, match=match) as info:
        average_state([first, other], names=["epoch_3", "epoch_4"])
    assert "epoch_4" in str(info.value)
    with pytest.raises(ValueError, match="nothing"):
        average_state([])


def test_averaged_checkpoint_is_the_network_with_the_mean_weights(tmp_path: Path) -> None:
    (a, pa), (b, pb) = _save(tmp_path / "epoch_1", 1), _save(tmp_path / "epoch_2", 2)
    out = average_checkpoints([pa, pb], tmp_path / "average")
    loaded = load_checkpoint(out, expected_spec=ERGOCUB)
    expected = XBGNet(a.config)
    expected.load_state_dict({k: (a.state_dict()[k] + b.state_dict()[k]) / 2 if v.is_floating_point() else v
                              for k, v in a.state_dict().items()})  # fmt: skip
    expected.eval()
    depth, state = torch.rand(2, 4, 1, 96, 96), torch.randn(2, 4, 32)
    with torch.no_grad():
        got, want = loaded.model(None, depth, state), expected(None, depth, state)
    assert torch.allclose(got, want, atol=1e-6)
    with torch.no_grad():
        assert not torch.allclose(got, a.eval()(None, depth, state), atol=1e-3)  # not just one of them
    info = json.loads((out / "checkpoint.json").read_text())
    assert info["epoch"] == 2 and info["summary"]["averaged"] == ["epoch_1", "epoch_2"]
    assert info["summary"]["val_loss"] == pytest.approx(0.2)  # the newest one's metadata


def test_checkpoints_of_different_runs_are_refused(tmp_path: Path) -> None:
    _, pa = _save(tmp_path / "a", 1)
    _, pb = _save(tmp_path / "b", 2, stats=_stats(2.0))
    with pytest.raises(CheckpointError, match="'stats' differs"):
        average_checkpoints([pa, pb], tmp_path / "average")
    assert not (tmp_path / "average").exists()


def test_cli_writes_the_average(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _, pa = _save(tmp_path / "epoch_1", 1)
    _, pb = _save(tmp_path / "epoch_2", 2)
    assert main(["model", "average", str(pa), str(pb), "--out", str(tmp_path / "avg")]) == 0
    assert load_checkpoint(tmp_path / "avg").info["summary"]["averaged"] == ["epoch_1", "epoch_2"]
    assert main(["model", "average", str(pa), "--out", str(tmp_path / "one")]) == 2
    assert main(["model", "average", str(pa), str(tmp_path / "missing"), "--out", str(tmp_path / "x")]) == 1
    assert "missing" in capsys.readouterr().err
