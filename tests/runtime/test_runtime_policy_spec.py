"""A policy is a file: written -> read gives the same policy and the same outputs; anything that
changed since, or that is not a policy, is refused by name."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from rt_helpers import SPEC, tiny_model, tiny_stats
from test_runtime_runner import _frames
from xbg.model.checkpoint import save_checkpoint
from xbg.runtime.gate_config import GateConfig
from xbg.runtime.policy_spec import PolicySpec, build_runner, load_policy
from xbg.runtime.runner import PolicyRunner
from xbg.runtime.walking_split import SplitRunner
from xbg.spec.errors import CheckpointError


def _checkpoint(path: Path, seed: int = 0) -> Path:
    return save_checkpoint(path, tiny_model(seed=seed, variant="depth"), stats=tiny_stats(), spec=SPEC, epoch=0,
                           train_episodes=["a"], val_episodes=["b"], summary={})  # fmt: skip


def _pair(tmp_path: Path) -> PolicySpec:
    return PolicySpec(checkpoint=_checkpoint(tmp_path / "run" / "epoch_0"),
                      walking_checkpoint=_checkpoint(tmp_path / "run_walking" / "epoch_0", seed=1),
                      walk_start_agree=0.2, schedule="now",
                      gate=GateConfig(walk_deadband_on="value", protections=GateConfig().protections - {"walk_slew"}))  # fmt: skip


def test_written_then_read_is_the_same_policy_with_the_same_outputs(tmp_path: Path) -> None:
    spec = _pair(tmp_path)
    sha = spec.write(tmp_path / "policy.json")
    loaded = load_policy(tmp_path)  # a directory holding policy.json
    assert loaded.spec == spec and loaded.sha256 == sha and loaded.path == tmp_path / "policy.json"
    a, b = build_runner(spec), build_runner(loaded.spec)
    assert isinstance(a, SplitRunner) and a.walk_start_agree == 0.2 and a.joints.config.schedule == "now"
    outputs = [(a.push(f), b.push(f)) for f in _frames(50)]
    assert sum(x is not None for x, _ in outputs) > 0
    for x, y in outputs:
        assert (x is None and y is None) or np.array_equal(x, y)  # type: ignore[arg-type]
    alone = build_runner(PolicySpec(checkpoint=spec.checkpoint))
    assert isinstance(alone, PolicyRunner) and alone.config.schedule == "due"


def test_a_moved_directory_still_loads_its_policy(tmp_path: Path) -> None:
    _pair(tmp_path / "out").write(tmp_path / "out" / "policy.json")
    shutil.move(tmp_path / "out", tmp_path / "elsewhere")
    loaded = load_policy(tmp_path / "elsewhere" / "policy.json")
    assert loaded.spec.checkpoint == (tmp_path / "elsewhere" / "run" / "epoch_0").resolve()


def test_a_checkpoint_changed_since_is_refused_naming_it(tmp_path: Path) -> None:
    spec = _pair(tmp_path)
    spec.write(tmp_path / "policy.json")
    _checkpoint(tmp_path / "run_walking" / "epoch_0", seed=5)  # retrained in place
    with pytest.raises(CheckpointError, match=r"walking_checkpoint .*run_walking/epoch_0.*changed since"):
        load_policy(tmp_path / "policy.json")
    shutil.rmtree(tmp_path / "run")
    with pytest.raises(CheckpointError, match=r"checkpoint: .*no such checkpoint directory"):
        load_policy(tmp_path / "policy.json")


@pytest.mark.parametrize(("edit", "message"), [
    (lambda o: {**o, "format": "xbg-policy-0"}, "format 'xbg-policy-0'"),
    (lambda o: {**o, "chunk_mix": "mean"}, "fields"),
    (lambda o: {k: v for k, v in o.items() if k != "gate"}, "fields"),
    (lambda o: {**o, "schedule": "due-0.5"}, "schedule must be"),
    (lambda o: {**o, "walk_start_agree": 1.5}, r"\(0, 1\]"),
    (lambda o: {**o, "gate": {**o["gate"], "walk_start_s": 0.4}}, "unknown gate settings.*walk_start_s"),
    (lambda o: {**o, "gate": {**o["gate"], "protections": ["finite", "magic"]}}, "unknown protections"),
    (lambda o: {**o, "checkpoint": "run/epoch_0"}, "checkpoint must be"),
    (lambda o: [o], "format"),
])  # fmt: skip
def test_what_is_not_a_valid_policy_is_refused_naming_the_file(tmp_path: Path, edit: object, message: str) -> None:
    _pair(tmp_path).write(tmp_path / "policy.json")
    obj = json.loads((tmp_path / "policy.json").read_text())
    (tmp_path / "bad.json").write_text(json.dumps(edit(obj)))  # type: ignore[operator]
    with pytest.raises(CheckpointError, match=message) as info:
        load_policy(tmp_path / "bad.json")
    assert str(tmp_path / "bad.json") in str(info.value)


def test_unreadable_or_non_json_files_are_refused(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="cannot read"):
        load_policy(tmp_path / "missing.json")
    (tmp_path / "policy.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="not JSON"):
        load_policy(tmp_path / "policy.json")
    with pytest.raises(ValueError, match="needs a walking checkpoint"):
        PolicySpec(checkpoint=tmp_path, walk_start_agree=0.2)


def test_an_ensemble_policy_round_trips_and_runs_the_mean_of_its_networks(tmp_path: Path) -> None:
    from xbg.runtime.ensemble import EnsembleRunner

    members = [_checkpoint(tmp_path / f"run_{s}" / "epoch_0", seed=s) for s in (0, 1)]
    spec = PolicySpec(checkpoint=members[0], ensemble_checkpoints=(members[1],))
    sha = spec.write(tmp_path / "policy.json")
    loaded = load_policy(tmp_path / "policy.json")
    assert loaded.spec == spec and loaded.sha256 == sha
    assert loaded.spec.label == "mean of run_0/epoch_0 + run_1/epoch_0"
    runner, alone = build_runner(loaded.spec), [build_runner(PolicySpec(checkpoint=m)) for m in members]
    assert isinstance(runner, EnsembleRunner)
    outputs = 0
    for frame in _frames(80):
        got, each = runner.push(frame), [a.push(frame) for a in alone]
        if got is not None:
            outputs += 1
            np.testing.assert_array_equal(got, np.mean(each, axis=0))
    assert outputs > 0
    one = _pair(tmp_path / "pair")  # a policy of one network keeps its file's fields as before
    assert "ensemble_checkpoints" not in one.to_json()
    _checkpoint(members[1], seed=5)  # a member retrained in place
    with pytest.raises(CheckpointError, match=r"ensemble_checkpoints\[0\] .*run_1/epoch_0.*changed since"):
        load_policy(tmp_path / "policy.json")
    obj = json.loads((tmp_path / "policy.json").read_text())
    (tmp_path / "empty.json").write_text(json.dumps({**obj, "ensemble_checkpoints": []}))
    with pytest.raises(CheckpointError, match="non-empty list"):
        load_policy(tmp_path / "empty.json")
    with pytest.raises(ValueError, match="not with ensemble_checkpoints"):
        PolicySpec(checkpoint=members[0], ensemble_checkpoints=(members[1],), depth_int8=(((0.0, 1.0),), None))
