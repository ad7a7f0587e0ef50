"""A closed-loop replay beside its recording: exact for the recording's own operator, which runs
through the same loop and safety gate as a network (it moves within the gate's limits)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")

from xbg.dataset import Dataset  # noqa: E402
from xbg.evaluate.experiment import network_policy  # noqa: E402
from xbg.evaluate.sim_adapter import OraclePolicy, SimAdapter  # noqa: E402
from xbg.evaluate.trace import replay, summarise, trace_table, write_trace  # noqa: E402
from xbg.runtime.gate_config import GateConfig  # noqa: E402
from xbg.runtime.policy_spec import PolicySpec  # noqa: E402
from xbg.sim.env import rest_pose_rad  # noqa: E402
from xbg.sim.generate import GenerateConfig, generate  # noqa: E402
from xbg.spec.robot import ICUB_SIM  # noqa: E402

from evaluate_tiny_checkpoint import tiny_checkpoint  # noqa: E402
from evaluate_torch_threads import one_torch_thread  # noqa: E402, F401


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Dataset:
    import mujoco

    try:
        mujoco.GLContext(16, 16).free()
    except Exception as exc:  # the error type depends on the GL backend
        pytest.skip(f"no OpenGL context: {exc}")
    root = tmp_path_factory.mktemp("trace") / "ds"
    generate(GenerateConfig(out=root, behaviours=("handwave",), episodes=1, seed=0, image_size=32, progress=False))
    return Dataset(root)


@pytest.mark.gl
def test_the_recording_operator_replays_its_recording_exactly(recorded: Dataset) -> None:
    """The scene rebuilt from the episode's metadata is the recorded one, pixel for pixel, the
    sensor's noise and holes included (the default generation's RealSense depth)."""
    (episode,) = recorded.episodes
    assert episode.meta["simulator"]["depth_model"] == "realsense"
    sim = SimAdapter(ICUB_SIM, image_size=32, depth_model="realsense")
    trace = replay(OraclePolicy(ICUB_SIM, sim), sim, episode, gate=GateConfig())
    assert len(trace.time_s) == episode.n_frames
    # Stored as float32: equal to the last bit of the recording's precision.
    np.testing.assert_array_equal(trace.measured_rad.astype(np.float32), trace.recorded_rad.astype(np.float32))
    assert trace.rgb_diff.max() == 0 and trace.depth_diff_mm.max() == 0
    summary = summarise(trace, ICUB_SIM)
    assert summary["outcome"] == "success" and summary["joints_apart"] == {}
    assert summary["view_apart_s"] is None and summary["walk_apart_s"] is None
    # The operator moves within the gate's limits: the gate never had to cap or clip it.
    assert trace.interventions.get("step_cap", 0) == 0 and trace.interventions.get("joint_limit", 0) == 0
    assert np.isfinite(trace.proposal).all()  # the operator proposes on every tick


@pytest.mark.gl
def test_a_policy_trace_records_proposals_once_they_are_due(recorded: Dataset, tmp_path: Path) -> None:
    (episode,) = recorded.episodes
    spec = PolicySpec(checkpoint=tiny_checkpoint(tmp_path / "ckpt", rest_rad=rest_pose_rad()))
    trace = replay(network_policy(spec, "cpu", "icub_sim"), SimAdapter(ICUB_SIM, image_size=32), episode, gate=spec.gate)
    warm_up = 45 + 30  # 16 steps 3 frames apart, then the first output is due 1 s later
    # (the recorded operator holds still as long: TIMING.first_command_s)
    assert np.isnan(trace.proposal[:warm_up]).all() and np.isfinite(trace.proposal[warm_up:]).all()
    header, table = trace_table(trace, ICUB_SIM)
    assert table.shape == (episode.n_frames, len(header)) == (episode.n_frames, 3 + 3 * ICUB_SIM.n_joints + 3 * ICUB_SIM.n_walk)
    path = write_trace(trace, ICUB_SIM, tmp_path)
    rows = path.read_text().splitlines()
    assert rows[0].split(",") == header and len(rows) == episode.n_frames + 1
    # An untrained net's proposals take the robot off its recording: the summary says when.
    summary = summarise(trace, ICUB_SIM, joint_tol_rad=0.01)
    assert summary["joints_apart"] and min(v["first_apart_s"] for v in summary["joints_apart"].values()) >= warm_up / 30


def test_a_recording_without_a_scene_is_refused(tmp_path: Path) -> None:
    """Real-robot episodes have no scene to rebuild: a clear error, not a KeyError."""
    from types import SimpleNamespace

    from xbg.spec.errors import DataError

    episode = SimpleNamespace(meta={"behaviour": "handwave"}, episode_id="real-0001", path=tmp_path)
    with pytest.raises(DataError, match=r"real-0001 has no \['seed', 'appearance'\]"):
        replay(OraclePolicy(ICUB_SIM, None), None, episode, gate=GateConfig())  # type: ignore[arg-type]
