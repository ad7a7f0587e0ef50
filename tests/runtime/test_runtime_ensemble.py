"""The ensemble: several networks' due outputs averaged, each network streaming as it would alone."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rt_helpers import SPEC, tiny_model, tiny_stats
from test_runtime_runner import _frames
from xbg.model.xbg_net import XBGNet
from xbg.runtime.ensemble import EnsembleRunner
from xbg.runtime.runner import PolicyRunner, RunnerConfig
from xbg.runtime.walking_split import SplitRunner
from xbg.spec.errors import CheckpointError


def _members(seeds: tuple[int, ...] = (0, 1, 2), *, shared_backbone: bool = False) -> list[PolicyRunner]:
    stats = tiny_stats()
    runners = []
    for i, seed in enumerate(seeds):
        # Each member z-scores with its own statistics: outputs are averaged in physical units.
        own = replace(stats, mean=stats.mean + 0.05 * i, std=stats.std * (1 + 0.5 * i))
        runners.append(PolicyRunner(tiny_model(seed=seed), own, SPEC))
    if shared_backbone:
        for r in runners[1:]:
            r.model.backbone.load_state_dict(runners[0].model.backbone.state_dict())
    return runners


def test_the_output_is_the_mean_of_the_members_run_alone_on_every_tick() -> None:
    ensemble, alone = EnsembleRunner(_members()), _members()
    assert not ensemble.shares_backbone
    frames = _frames(90)
    frames = frames[:60] + [frames[59]] * 2 + frames[60:]  # a repeated camera frame
    outputs = 0
    for frame in frames:
        got, each = ensemble.push(frame), [m.push(frame) for m in alone]
        if each[0] is None:
            assert got is None
            continue
        outputs += 1
        assert not np.allclose(each[0], each[1])  # the members differ, so the mean is not one of them
        np.testing.assert_array_equal(got, np.mean(each, axis=0))
    assert outputs > 0
    np.testing.assert_array_equal(ensemble.latest_output, np.mean([m.latest_output for m in alone], axis=0))
    ensemble.reset()
    assert ensemble.push(frames[0]) is None and all(m.cached_frames == 1 for m in ensemble.members)


def test_a_shared_backbone_runs_once_per_new_frame_with_the_same_outputs() -> None:
    ensemble, alone = EnsembleRunner(_members(shared_backbone=True)), _members(shared_backbone=True)
    assert ensemble.shares_backbone
    calls = []
    for member in ensemble.members:
        member.model.backbone.register_forward_hook(lambda *_: calls.append(1))
    frames = _frames(80)
    frames = frames[:50] + [frames[49]] * 3 + frames[50:]
    outputs = 0
    for frame in frames:
        got, each = ensemble.push(frame), [m.push(frame) for m in alone]
        if got is not None:
            outputs += 1
            np.testing.assert_array_equal(got, np.mean(each, axis=0))
    assert outputs > 0 and len(calls) == 80


def test_an_ensemble_under_a_walking_split_is_the_split_of_the_mean() -> None:
    walking = _members((7,))[0]
    split = SplitRunner(EnsembleRunner(_members((0, 1))), walking)
    ensemble, walking_alone = EnsembleRunner(_members((0, 1))), _members((7,))[0]
    n_walk, outputs = SPEC.n_walk, 0
    for frame in _frames(90):
        got, mean, walk = split.push(frame), ensemble.push(frame), walking_alone.push(frame)
        if got is not None:
            outputs += 1
            np.testing.assert_array_equal(got, np.concatenate([mean[:-n_walk], walk[-n_walk:]]))  # type: ignore[index]
    assert outputs > 0


def test_the_belief_is_the_members_mean() -> None:
    from xbg.spec.behaviours import BEHAVIOURS

    def reader(seed: int) -> PolicyRunner:
        return PolicyRunner(tiny_model(seed=seed, behaviour_classes=len(BEHAVIOURS)), tiny_stats(), SPEC)

    ensemble, alone = EnsembleRunner([reader(0), reader(1)]), [reader(0), reader(1)]
    for frame in _frames(3):
        ensemble.push(frame), [m.push(frame) for m in alone]
    np.testing.assert_allclose(ensemble.latest_belief, np.mean([m.latest_belief for m in alone], axis=0), atol=1e-12)
    assert EnsembleRunner(_members((0, 1))).latest_belief is None


def test_members_that_would_emit_on_other_ticks_are_refused() -> None:
    a = _members((0,))[0]
    with pytest.raises(CheckpointError, match="member 1 differs"):
        EnsembleRunner([a, PolicyRunner(tiny_model(seed=1), tiny_stats(), SPEC, config=RunnerConfig(schedule="now"))])
    chunk = XBGNet(replace(tiny_model(seed=1).config, chunk_steps=2)).eval()
    with pytest.raises(CheckpointError, match="chunk"):
        EnsembleRunner([a, PolicyRunner(chunk, tiny_stats(), SPEC)])
    with pytest.raises(ValueError, match="at least 2"):
        EnsembleRunner([a])
