"""Rerun recordings read back with Rerun's own reader: an episode's recording holds its stored
values exactly; a trial's recording is the evaluation's trial (the same loop, gate and outcome);
a report names the policy that ran its trials, or says why it cannot."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rerun")
pytest.importorskip("mujoco")

from rerun.chunk import RrdReader  # noqa: E402

from xbg.cli.main import main  # noqa: E402
from xbg.dataset import Dataset  # noqa: E402
from xbg.dataset.writer import EpisodeWriter, create_dataset  # noqa: E402
from xbg.evaluate.rerun_view import log_episode, record_trial, report_trial, write_rrd  # noqa: E402
from xbg.evaluate.rollout import EvalConfig, eval_seed, run_trial  # noqa: E402
from xbg.evaluate.sim_adapter import OraclePolicy, SimAdapter  # noqa: E402
from xbg.runtime.gate_config import GateConfig  # noqa: E402
from xbg.runtime.policy_spec import PolicySpec  # noqa: E402
from xbg.spec.errors import CheckpointError, DataError  # noqa: E402
from xbg.spec.robot import ICUB_SIM  # noqa: E402

from evaluate_tiny_checkpoint import tiny_checkpoint  # noqa: E402

N_FRAMES, SIZE = 12, 16


def read_back(path: Path) -> dict[str, dict[str, list[Any]]]:
    """entity path -> column name -> values over all of the entity's rows, in time order."""
    columns: dict[str, dict[str, list[Any]]] = defaultdict(lambda: defaultdict(list))
    for chunk in RrdReader(path).stream():
        for name, values in chunk.to_record_batch().to_pydict().items():
            columns[str(chunk.entity_path)][name] += values
    return columns


@pytest.fixture
def dataset(tmp_path: Path) -> Dataset:
    """One episode of 12 frames: a camera gap after frame 5 (segment 1), relabelled at frame 8."""
    root = create_dataset(tmp_path / "ds", ICUB_SIM, image_size=SIZE)
    rng = np.random.default_rng(0)
    k = np.arange(N_FRAMES)
    with EpisodeWriter(root, "ep0", spec=ICUB_SIM, meta={"behaviour": "handwave", "source": "test"}) as writer:
        writer.append_many({
            "timestamp_s": 5.0 + k / 30.0,
            "rgb": rng.integers(0, 256, (N_FRAMES, SIZE, SIZE, 3), dtype=np.uint8),
            "depth_mm": rng.integers(0, 6000, (N_FRAMES, SIZE, SIZE), dtype=np.uint16),
            "joint_pos_rad": rng.standard_normal((N_FRAMES, ICUB_SIM.n_joints)).astype(np.float32),
            "motor_current": rng.standard_normal((N_FRAMES, ICUB_SIM.n_currents)).astype(np.float32),
            "walk_goal": rng.uniform(-1, 1, (N_FRAMES, ICUB_SIM.n_walk)).astype(np.float32),
            "behaviour_id": np.where(k < 8, 0, 3).astype(np.int16),
            "segment": (k > 5).astype(np.int32),
        })  # fmt: skip
    return Dataset(root)


def test_an_episode_recording_holds_every_stored_frame_and_value(dataset: Dataset, tmp_path: Path) -> None:
    (episode,) = dataset.episodes
    out = tmp_path / "ep0.rrd"
    assert write_rrd(out, "ep0", lambda rec: log_episode(rec, episode, ICUB_SIM)) == N_FRAMES
    assert not list(tmp_path.glob(".ep0.rrd.tmp-*"))  # the temp file was renamed in place
    got = read_back(out)
    times = [t.total_seconds() for t in got["/camera/rgb"]["time"]]
    np.testing.assert_allclose(times, np.arange(N_FRAMES) / 30.0, atol=1e-9)  # from the first frame, in s
    rgb = episode.load("rgb")
    assert len(got["/camera/depth"]["DepthImage:buffer"]) == N_FRAMES
    assert bytes(got["/camera/rgb"]["Image:buffer"][3][0]) == rgb[3].tobytes()
    joints = episode.load("joint_pos_rad")
    for j, name in enumerate(ICUB_SIM.joint_names):
        values = [v[0] for v in got[f"/joints/{name}/measured"]["Scalars:scalars"]]
        np.testing.assert_array_equal(values, joints[:, j].astype(np.float64))
    walk = [v[0] for v in got[f"/walk/{ICUB_SIM.walk_names[0]}/goal"]["Scalars:scalars"]]
    np.testing.assert_array_equal(walk, episode.load("walk_goal")[:, 0].astype(np.float64))
    events = [t[0] for t in got["/events"]["TextLog:text"]]
    assert events[0].startswith("episode ep0: test, behaviour handwave")
    assert "label: handwave" in events and "label: walk" in events
    assert any(e.startswith("segment 1 starts") for e in events)


def test_a_recorded_sessions_proposals_and_commands_are_in_its_recording(tmp_path: Path) -> None:
    """An ``xbg run --record`` episode also stores what each tick proposed and sent."""
    from xbg.runtime.recorder import command_fields

    root = create_dataset(tmp_path / "ds", ICUB_SIM, image_size=SIZE)
    rng = np.random.default_rng(1)
    n, k = 6, np.arange(6)
    with EpisodeWriter(root, "run", spec=ICUB_SIM, extra_fields=command_fields(ICUB_SIM)) as writer:
        writer.append_many({
            "timestamp_s": k / 30.0, "rgb": np.zeros((n, SIZE, SIZE, 3), np.uint8),
            "depth_mm": np.zeros((n, SIZE, SIZE), np.uint16),
            "joint_pos_rad": np.zeros((n, ICUB_SIM.n_joints), np.float32),
            "motor_current": np.zeros((n, ICUB_SIM.n_currents), np.float32),
            "walk_goal": np.zeros((n, ICUB_SIM.n_walk), np.float32),
            "proposed": k >= 2, "proposal": rng.standard_normal((n, ICUB_SIM.target_dim)).astype(np.float32),
            "sent_joint_ref_rad": rng.standard_normal((n, ICUB_SIM.n_joints)).astype(np.float32),
            "sent_walk_goal": rng.uniform(-1, 1, (n, ICUB_SIM.n_walk)).astype(np.float32),
            "gate_mode": np.int8([1, 1, 2, 2, 2, 1]),
        })  # fmt: skip
    episode = Dataset(root).episode("run")
    write_rrd(tmp_path / "run.rrd", "run", lambda rec: log_episode(rec, episode, ICUB_SIM))
    got = read_back(tmp_path / "run.rrd")
    name = ICUB_SIM.joint_names[4]
    proposed = [v[0] for v in got[f"/joints/{name}/proposed"]["Scalars:scalars"]]
    np.testing.assert_array_equal(proposed, episode.load("proposal")[2:, 4].astype(np.float64))  # warm-up left out
    sent = [v[0] for v in got[f"/joints/{name}/sent"]["Scalars:scalars"]]
    np.testing.assert_array_equal(sent, episode.load("sent_joint_ref_rad")[:, 4].astype(np.float64))
    assert [v[0] for v in got["/gate/mode"]["Scalars:scalars"]] == [1, 1, 2, 2, 2, 1]


def test_the_view_command_writes_an_episode_and_refuses_an_unclear_request(dataset: Dataset, tmp_path: Path,
                                                                          capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    out = tmp_path / "v.rrd"
    assert main(["view", str(dataset.root), "--episode", "ep0", "--out", str(out)]) == 0
    assert len(read_back(out)["/camera/rgb"]["time"]) == N_FRAMES
    assert main(["view", str(dataset.root)]) == 2
    assert main(["view", str(dataset.root), "--episode", "ep0", "--trial", "0"]) == 2
    assert "exactly one of --episode" in capsys.readouterr().out
    assert main(["view", str(dataset.root), "--episode", "nope", "--out", str(tmp_path / "n.rrd")]) == 2
    assert "no episode 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "n.rrd").exists()


def test_a_recorded_trial_is_the_evaluation_trial(tmp_path: Path) -> None:
    """The scripted operator through the evaluation's loop and gate: the recording's run has the
    evaluation's outcome and response time, its frames are the ticks, and the gate's record is in it."""
    sim = SimAdapter(ICUB_SIM, image_size=SIZE, render=False)
    seed = eval_seed("handwave", 0)
    expected = run_trial(sim, OraclePolicy(ICUB_SIM, sim), behaviour="handwave", seed=seed,
                         config=EvalConfig(trials=1, thumbnails=0), gate=GateConfig())  # fmt: skip
    entry = {"success": expected.success, "reason": expected.reason}
    out = tmp_path / "trial.rrd"
    outcome = write_rrd(out, "t", lambda rec: record_trial(rec, sim, OraclePolicy(ICUB_SIM, sim), behaviour="handwave",
                                                           seed=seed, appearance="heldout", gate=GateConfig(),
                                                           expected=entry))  # fmt: skip
    assert (outcome.success, outcome.reason, outcome.response_time_s) == (
        expected.success, expected.reason, expected.response_time_s)
    got = read_back(out)
    ticks = len(got["/camera/rgb"]["time"])
    assert ticks == round(expected.duration_s * 30) + 1  # frame 0 (the reset) to the scene's last frame
    name = ICUB_SIM.joint_names[0]
    for series in ("measured", "proposed", "sent"):
        assert len(got[f"/joints/{name}/{series}"]["Scalars:scalars"]) == ticks  # the operator proposes every tick
    modes = [v[0] for v in got["/gate/mode"]["Scalars:scalars"]]
    assert modes[0] == 1 and modes[-1] == 2  # HOLD while arming, then ACTIVE
    assert len(got["/world/robot"]["time"]) == ticks
    events = [t[0] for t in got["/events"]["TextLog:text"]]
    assert "cue: the handwave scene's request is visible" in events
    assert events[-1].startswith("outcome: success") and events[-1].endswith("; as in the report")
    # A report entry this run does not match is named in the recording.
    other = write_rrd(tmp_path / "other.rrd", "o", lambda rec: record_trial(
        rec, sim, OraclePolicy(ICUB_SIM, sim), behaviour="handwave", seed=seed, appearance="heldout",
        gate=GateConfig(), expected={"success": False, "reason": "no_response"}))  # fmt: skip
    assert other.reason == expected.reason
    last = [t[0] for t in read_back(tmp_path / "other.rrd")["/events"]["TextLog:text"]][-1]
    assert last.endswith("the report has no_response: this run did not reproduce it")
    sim.close()


def report(config: dict[str, Any], **extra: Any) -> dict[str, Any]:
    base = {"gate": GateConfig().to_json(), "schedule": "now", "robot": "icub_sim",
            "evaluation": {"appearance": "heldout"}, "worker_threads": 1}  # fmt: skip
    trials = [{"behaviour": "walk", "seed": 903000004, "success": False, "reason": "lost", "appearance": "train"}]
    return {"trials": trials, "config": {**base, **config}, **extra}


def test_a_report_names_the_policy_that_ran_its_trials(tmp_path: Path) -> None:
    trial = report_trial(report({"baseline": "oracle"}), 0, source="r.json")
    assert (trial.behaviour, trial.seed, trial.appearance, trial.policy) == ("walk", 903000004, "train", "oracle")
    assert trial.expected["reason"] == "lost" and trial.gate == GateConfig()
    checkpoint = tiny_checkpoint(tmp_path / "ckpt")
    chosen = report_trial(report({"checkpoints": [str(checkpoint)]}, selection={"selected": str(checkpoint)}), 0,
                          source="r.json")  # fmt: skip
    assert isinstance(chosen.policy, PolicySpec) and chosen.policy.checkpoint == checkpoint
    assert chosen.policy.schedule == "now"
    spec = PolicySpec(checkpoint=checkpoint, schedule="due", gate=GateConfig(walk_deadband=0.3))
    from_file = report_trial(report({"policy_spec": spec.to_json()}), 0, source="r.json")
    assert from_file.policy == spec and from_file.gate == spec.gate  # the policy file's own gate


def test_a_report_that_cannot_run_its_trials_again_says_why(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="no trial 1: the report has trials 0..0"):
        report_trial(report({"baseline": "oracle"}), 1, source="r.json")
    with pytest.raises(DataError, match="a served policy"):
        report_trial(report({"policy_server": "localhost:5555"}), 0, source="r.json")
    with pytest.raises(DataError, match="not an evaluation report"):
        report_trial({"behaviours": {}}, 0, source="r.json")
    checkpoint = tiny_checkpoint(tmp_path / "ckpt")
    recorded = PolicySpec(checkpoint=checkpoint).to_json()
    tiny_checkpoint(tmp_path / "ckpt", seed=1)  # other weights under the same path since the evaluation
    with pytest.raises(CheckpointError, match="r.json: config.policy_spec: checkpoint .* changed since"):
        report_trial(report({"policy_spec": recorded}), 0, source="r.json")


@pytest.mark.gl
@pytest.mark.slow
def test_an_evaluation_links_its_failed_trials_and_view_runs_one_again(tmp_path: Path,
                                                                      capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    """``xbg eval --record-failures`` writes the failed trial's recording and links it from the
    page; ``xbg view REPORT --trial N`` runs it again from the report and reproduces it."""
    import json

    import mujoco

    try:
        mujoco.GLContext(16, 16).free()
    except Exception as exc:  # the error type depends on the GL backend
        pytest.skip(f"no OpenGL context: {exc}")
    out = tmp_path / "eval"
    assert main(["eval", "--baseline", "frozen", "--behaviours", "handwave", "--trials", "1", "--no-frames",
                 "--record-failures", "--out", str(out)]) == 0  # fmt: skip
    report = json.loads((out / "eval_report.json").read_text())
    assert report["trials"][0]["reason"] == "no_response" and report["recordings"] == {"0": "trial_0.rrd"}
    assert '<a href="trial_0.rrd">trial_0.rrd</a>' in (out / "eval_report.html").read_text()
    recorded = read_back(out / "trial_0.rrd")
    assert [t[0] for t in recorded["/events"]["TextLog:text"]][-1].endswith("; as in the report")
    capsys.readouterr()
    again = tmp_path / "again.rrd"
    assert main(["view", str(out), "--trial", "0", "--out", str(again)]) == 0
    assert "trial 0: handwave seed 900000000: no_response (as in the report)" in capsys.readouterr().out
    name = ICUB_SIM.joint_names[0]
    assert (read_back(again)[f"/joints/{name}/measured"]["Scalars:scalars"]
            == recorded[f"/joints/{name}/measured"]["Scalars:scalars"])
