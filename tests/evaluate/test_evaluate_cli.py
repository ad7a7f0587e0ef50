"""The command line of policies: ``xbg policy`` writes and shows one, ``xbg eval`` takes exactly
one thing to evaluate, and neither ``xbg eval --policy`` nor ``xbg run`` takes settings that
the policy file already holds."""

from __future__ import annotations

from pathlib import Path

import pytest

from xbg.cli.main import main
from xbg.runtime.policy_spec import load_policy

from evaluate_tiny_checkpoint import tiny_checkpoint


def test_xbg_policy_writes_a_file_that_eval_and_run_read(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ck, walking = tiny_checkpoint(tmp_path / "run" / "epoch_0"), tiny_checkpoint(tmp_path / "w" / "epoch_0", seed=1)
    out = tmp_path / "policy.json"
    argv = ["policy", "--checkpoint", str(ck), "--walking-checkpoint", str(walking), "--walk-start-agree", "0.2",
            "--schedule", "now", "--walk-deadband-on", "value", "--out", str(out)]
    assert main(argv) == 0
    loaded = load_policy(out)
    assert capsys.readouterr().out.strip() == f"policy {out}: sha256 {loaded.sha256}"
    spec = loaded.spec
    assert (spec.checkpoint, spec.walking_checkpoint) == (ck.resolve(), walking.resolve())
    assert (spec.walk_start_agree, spec.schedule, spec.gate.walk_deadband_on) == (0.2, "now", "value")
    assert main(["policy", "--show", str(out)]) == 0
    assert f"sha256 {loaded.sha256}; every checkpoint verified" in capsys.readouterr().out


def test_xbg_policy_with_several_checkpoints_writes_their_ensemble(tmp_path: Path) -> None:
    members = [tiny_checkpoint(tmp_path / f"run_{s}" / "epoch_0", seed=s) for s in (0, 1, 2)]
    out = tmp_path / "policy.json"
    assert main(["policy", "--checkpoint", *map(str, members), "--out", str(out)]) == 0
    spec = load_policy(out).spec
    assert (spec.checkpoint, spec.ensemble_checkpoints) == (members[0].resolve(), tuple(m.resolve() for m in members[1:]))


@pytest.mark.parametrize(("argv", "message"), [
    (["eval"], "exactly one of --policy FILE, --checkpoint DIR, --baseline NAME, --policy-server HOST:PORT or --ablation"),
    (["eval", "--baseline", "frozen", "--checkpoint", "x"], "(got --checkpoint and --baseline)"),
    (["eval", "--policy", "p.json", "--schedule", "now"], "the policy file holds its schedule and gate settings"),
    (["eval", "--policy", "p.json", "--walk-deadband-on", "value"], "the policy file holds its schedule"),
    (["eval", "--ablation"], "needs at least one of --rgb, --depth, --rgbd"),
    (["policy", "--out", "p.json"], "needs --checkpoint DIR and --out FILE"),
    (["policy", "--checkpoint", "nowhere", "--out", "p.json"], "nowhere: no such checkpoint directory"),
    (["policy", "--checkpoint", "nowhere", "--walk-start-agree", "0.2", "--out", "p.json"], "needs a walking checkpoint"),
])  # fmt: skip
def test_mistakes_get_one_line_and_exit_2(argv: list[str], message: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert message in capsys.readouterr().out


def test_run_refuses_a_policy_it_cannot_verify(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "policy.json").write_text('{"format": "xbg-policy-1"}')
    assert main(["run", "--policy", str(tmp_path), "--duration-s", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("xbg run: refusing to start: ") and str(tmp_path / "policy.json") in err
    with pytest.raises(SystemExit):  # a checkpoint alone is not something xbg run deploys
        main(["run", "--checkpoint", str(tmp_path)])
