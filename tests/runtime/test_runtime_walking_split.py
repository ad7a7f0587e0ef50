"""An ensemble of runners: the mean of its members' outputs, on the members' own schedule."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rt_helpers import SPEC, tiny_model, tiny_stats
from test_runtime_runner import _frames
from xbg.model.xbg_net import XBGNet
from xbg.runtime.ensemble import EnsembleRunner
from xbg.runtime.runner import PolicyRunner, RunnerConfig
from xbg.spec.errors import CheckpointError


def _members(config: RunnerConfig | None = None) -> list[PolicyRunner]:
    stats = tiny_stats()
    # Member 1 z-scores with other statistics: the mean must be taken in physical units.
    other = replace(stats, mean=stats.mean + 0.1, std=stats.std * 2)
    return [PolicyRunner(tiny_model(seed=0), stats, SPEC, config=config),
            PolicyRunner(tiny_model(seed=1), other, SPEC, config=config)]  # fmt: skip


def test_ensemble_outputs_the_mean_of_its_members_in_physical_units() -> None:
    ensemble, alone = EnsembleRunner(_members()), _members()
    outputs = 0
    for frame in _frames(90):
        got = ensemble.push(frame)
        each = [m.push(frame) for m in alone]
        if each[0] is None:
            assert got is None and each[1] is None
            continue
        outputs += 1
        assert got is not None and not np.allclose(each[0], each[1])
        np.testing.assert_allclose(got, (each[0] + each[1]) / 2, rtol=0, atol=1e-12)
    assert outputs > 0  # the due schedule emitted within 90 frames
    latest = ensemble.latest_output
    assert latest is not None
    np.testing.assert_allclose(latest, (alone[0].latest_output + alone[1].latest_output) / 2, atol=1e-12)
    ensemble.reset()
    assert ensemble.push(_frames(1)[0]) is None and all(m.cached_frames == 1 for m in ensemble.members)


def test_members_with_another_window_or_schedule_are_refused() -> None:
    a = _members()[0]
    b = PolicyRunner(tiny_model(seed=1), tiny_stats(), SPEC, config=RunnerConfig(schedule="now"))
    with pytest.raises(CheckpointError, match="member 1"):
        EnsembleRunner([a, b])
    chunk = XBGNet(replace(tiny_model(seed=1).config, chunk_steps=2)).eval()  # its outputs come due sooner
    with pytest.raises(CheckpointError, match="chunk"):
        EnsembleRunner([a, PolicyRunner(chunk, tiny_stats(), SPEC)])
    with pytest.raises(ValueError):
        EnsembleRunner([])


def test_the_robot_loop_drives_and_records_an_ensemble(tmp_path: Path) -> None:
    from rt_fakes import FakeRobot
    from rt_helpers import TINY_IMAGE
    from xbg.dataset import Dataset
    from xbg.runtime.clock import FakeClock
    from xbg.runtime.gate import SafetyGate
    from xbg.runtime.loop import LoopConfig, run_loop
    from xbg.runtime.recorder import SessionRecorder

    clock = FakeClock(0.0)
    ensemble = EnsembleRunner(_members())
    recorder = SessionRecorder(tmp_path / "ds", "ep", spec=SPEC, image_size=TINY_IMAGE)
    modes: list[str] = []
    report = run_loop(FakeRobot(clock), ensemble, SafetyGate(SPEC), clock=clock, config=LoopConfig(max_ticks=90),
                      recorder=recorder, status=lambda s: None, on_command=lambda c: modes.append(c.mode))  # fmt: skip
    recorder.close()
    # As one runner: warm-up until frame 45, its output due 30 frames later.
    assert report.ticks == 90 and modes[75:] == ["ACTIVE"] * 15
    assert Dataset(tmp_path / "ds").episode("ep").n_frames == 90


def test_ensemble_belief_is_the_members_mean_and_none_unless_all_have_one() -> None:
    from xbg.spec.behaviours import BEHAVIOURS

    def reader(seed: int) -> PolicyRunner:
        return PolicyRunner(tiny_model(seed=seed, behaviour_classes=len(BEHAVIOURS)), tiny_stats(), SPEC)

    both, alone = EnsembleRunner([reader(0), reader(1)]), [reader(0), reader(1)]
    mixed = EnsembleRunner([reader(0), _members()[0]])
    for frame in _frames(3):
        both.push(frame), mixed.push(frame), [m.push(frame) for m in alone]
    each = [m.latest_belief for m in alone]
    assert each[0] is not None and each[1] is not None and not np.allclose(each[0], each[1])
    np.testing.assert_allclose(both.latest_belief, (each[0] + each[1]) / 2, atol=1e-12)
    assert mixed.latest_belief is None


def test_a_walking_member_sends_the_walking_values_and_the_members_the_joints() -> None:
    joints, walking = _members()
    split, alone = EnsembleRunner([joints], walking_members=[walking]), _members()
    n_walk = SPEC.n_walk
    outputs = 0
    for frame in _frames(90):
        got = split.push(frame)
        each = [m.push(frame) for m in alone]
        if each[0] is None:
            assert got is None
            continue
        outputs += 1
        assert not np.allclose(each[0][-n_walk:], each[1][-n_walk:])  # the two networks walk differently
        np.testing.assert_array_equal(got[:-n_walk], each[0][:-n_walk])
        np.testing.assert_array_equal(got[-n_walk:], each[1][-n_walk:])
    assert outputs > 0
    latest, want = split.latest_output, alone[1].latest_output
    assert latest is not None and want is not None
    np.testing.assert_array_equal(latest[-n_walk:], want[-n_walk:])
    # A walking member with another schedule would emit on other ticks: refused like a member.
    other = PolicyRunner(tiny_model(seed=1), tiny_stats(), SPEC, config=RunnerConfig(schedule="now"))
    with pytest.raises(CheckpointError, match="member 1"):
        EnsembleRunner([joints], walking_members=[other])


def test_walk_start_agree_starts_a_walk_only_when_the_joint_members_ask_for_one() -> None:
    # Every other frame stands (no walking goal sent): there the joint member must ask too.
    frames = [f if i % 2 else replace(f, walk_goal=np.zeros(SPEC.n_walk)) for i, f in enumerate(_frames(120))]
    alone = _members()
    each = [(f, [m.push(f) for m in alone]) for f in frames]
    each = [(f, outs) for f, outs in each if outs[0] is not None]
    n_walk = SPEC.n_walk
    asked = [float(np.max(np.abs(outs[0][-n_walk:]))) for _, outs in each]
    threshold = float(np.median(asked))  # both cases occur, standing and walking alike
    joints, walking = _members()
    split = EnsembleRunner([joints], walking_members=[walking], walk_start_agree=threshold)
    cases = set()
    for frame in frames:
        got = split.push(frame)
        if got is None:
            continue
        own, theirs = next(outs for f, outs in each if f is frame)
        standing, agreed = not np.any(frame.walk_goal), np.max(np.abs(own[-n_walk:])) >= threshold
        cases.add((standing, bool(agreed)))
        np.testing.assert_array_equal(got[:-n_walk], own[:-n_walk])
        want = own if standing and not agreed else theirs
        np.testing.assert_array_equal(got[-n_walk:], want[-n_walk:])
    assert cases == {(True, True), (True, False), (False, True), (False, False)}
    with pytest.raises(ValueError, match="walking members"):
        EnsembleRunner([joints], walk_start_agree=0.2)
    with pytest.raises(ValueError, match=r"\(0, 1\]"):
        EnsembleRunner([joints], walking_members=[walking], walk_start_agree=0.0)
